"""Every equation once: the fast engine compiles the physics modules' own functions and computes nothing itself."""

from __future__ import annotations

import ast
import math
import os
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from types import FunctionType

import numpy as np
import pytest

from rths_common.compiled import callees, compiled_tree, digest
from rths_engine import kernel as kernel_module
from rths_engine.fast import COLUMNS, constants, kernel, start
from tests.support import ROOT, scenario

ENGINE = ROOT / 'src' / 'rths_engine' / 'rths_engine'
PHYSICS_PACKAGES = ('rths_common', 'rths_num', 'rths_exp', 'rths_npc', 'rths_comp', 'rths_transfer')


def test_the_kernel_runs_the_physics_modules_own_functions():
    """Each function compiled into the kernel is a module-level function of a physics module: its very code."""
    tree = compiled_tree(kernel())
    assert tree.pop('rths_engine.kernel.run_kernel').py_func.__code__ is kernel_module.run_kernel.__code__
    assert {name.rsplit('.', 1)[1] for name in tree} >= {
        'excitation', 'disc_step', 'disc_preloads', 'excitation_pd', 'interface_pose', 'lever_cross', 'body_step',
        'sample_time', 'through_pose_codec', 'backward_difference', 'wrap_angle', 'lag_step', 'specimen',
        'held_pose', 'beam_points', 'coupling_forces', 'contact_force', 'sgn', 'beam_accelerations',
        'npc_feedback', 'npc_channel_step', 'lowpass_step', 'power_ratio', 'state_within'}
    for name, dispatcher in tree.items():
        module, function = name.rsplit('.', 1)
        assert module.split('.')[0] in PHYSICS_PACKAGES, name  # nothing of rths_engine but the kernel
        original = getattr(sys.modules[module], function)
        assert dispatcher.py_func.__code__ is original.__code__, name
        assert not imports(Path(sys.modules[module].__file__)) & {'numpy', 'numba'}, module


def imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split('.')[0])
    return names


@pytest.mark.parametrize('path', sorted(ENGINE.glob('*.py')), ids=lambda p: p.name)
def test_the_engines_call_no_math(path):
    """No equation hides in rths_engine: no math function is called there (compiled.py only names one for numba)."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.module != 'math', path
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            owner = node.func.value
            assert not (isinstance(owner, ast.Name) and owner.id in ('math', 'np', 'numpy')
                        and node.func.attr not in ('array', 'empty', 'ascontiguousarray')), (path, node.lineno)


class Traced(float):
    """A float the kernel may pass on but never compute with: any arithmetic or comparison on it fails."""

    def _refuse(self, *_args: object) -> None:
        raise AssertionError('the kernel computed with a model quantity')

    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = __truediv__ = __rtruediv__ = _refuse
    __floordiv__ = __rfloordiv__ = __mod__ = __rmod__ = __pow__ = __rpow__ = __neg__ = __pos__ = _refuse
    __abs__ = __lt__ = __le__ = __gt__ = __ge__ = __eq__ = __ne__ = __round__ = __trunc__ = __bool__ = _refuse
    __hash__ = float.__hash__


def traced(value: object) -> object:
    if isinstance(value, float) and not isinstance(value, bool):
        return Traced(value)
    if isinstance(value, tuple):
        return tuple(traced(v) for v in value)
    return value


def plain(value: object) -> object:
    if isinstance(value, float):
        return float(value)
    if isinstance(value, tuple):
        return tuple(plain(v) for v in value)
    return value


def giving_traced(func: FunctionType) -> Callable[..., object]:
    """``func`` on plain floats, its result `Traced`."""
    return lambda *args: traced(func(*(plain(a) for a in args)))


def tracing(func: FunctionType) -> FunctionType:
    """``func`` with its physics callees taking plain floats and giving `Traced` ones."""
    namespace = dict(func.__globals__)
    for name, callee in callees(func).items():
        namespace[name] = giving_traced(callee)
    return FunctionType(func.__code__, namespace, func.__name__)


@pytest.mark.parametrize('extra', [
    ('run.t_stop=0.002',),
    ('run.t_stop=0.003', 'run.exchange_every=3', 'transfer.delay=[0,4,2]'),
    ('run.t_stop=0.002', 'transfer.mode=ideal', 'npc.enabled=false', 'transfer.delay=[2,0,0]'),
    ('run.t_stop=0.002', 'compensation.method=ats', 'compensation.ats.warmup=0'),
    ('run.t_stop=0.002', 'compensation.method=lead', 'compensation.lead.order=3', 'run.exchange_every=2'),
    ('run.t_stop=0.002', 'compensation.method=ilc'),
])
def test_the_kernel_computes_nothing_itself(extra):
    """run_kernel in plain Python over values it cannot compute with: every value comes from a physics function.

    Its own arithmetic is integers (samples, exchanges, delay-line slots); and the compiled kernel
    gives the same doubles as this plain-Python run of the same code and functions.
    """
    params = scenario('npc', *extra)
    run, model = constants(params)
    first = start(params)
    feedforward = np.full((params.run.exchanges, 3), 1e-6)  # ILC's correction (the other methods ignore it)
    signals = {}
    for name, func, values in (('python', tracing(kernel_module.run_kernel), traced), ('compiled', kernel(), plain)):
        held = np.empty((max(params.transfer.delay) + 1, 3), dtype=object if name == 'python' else np.float64)
        held[:] = [values(v) for v in first[2]]
        signals[name] = np.empty((COLUMNS, params.run.exchanges))
        ff = np.array([[values(float(v)) for v in row] for row in feedforward], dtype=object if name == 'python'
                      else np.float64)
        written, divergence = func(values(run), values(model), values(first), signals[name], held, ff)
        assert (written, divergence) == (params.run.exchanges, -1)
    assert np.array_equal(signals['python'], signals['compiled'])


def test_a_changed_equation_or_constant_changes_the_kernels_stamp(monkeypatch):
    """The kernel's disk cache is stamped with the digest of everything compiled into it, callees included."""
    from rths_common import rates
    from rths_exp import contact

    run_kernel = kernel_module.run_kernel
    stamp = digest(run_kernel)
    assert kernel()._cache._cache_file._source_stamp == stamp  # the cache numba reads and writes
    code = contact.sgn.__code__  # sgn with its 0.0 moved: (value > 1e-300) - (value < 1e-300)
    consts = tuple(1e-300 if isinstance(c, float) and c == 0.0 else c for c in code.co_consts)
    assert consts != code.co_consts
    monkeypatch.setattr(contact, 'sgn', FunctionType(code.replace(co_consts=consts), contact.sgn.__globals__, 'sgn'))
    changed = digest(run_kernel)
    assert changed != stamp  # a callee of a callee of a callee, in another package
    monkeypatch.setattr(rates, 'TWO_PI', math.tau + 0.0)  # the same value: the same stamp
    assert digest(run_kernel) == changed
    monkeypatch.setattr(rates, 'TWO_PI', 6.3)
    assert digest(run_kernel) != changed
    done = subprocess.run([sys.executable, '-c', 'from rths_common.compiled import digest; '
                           'from rths_engine.kernel import run_kernel; print(digest(run_kernel))'],
                          capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == stamp  # stable across processes: the cache is found again


TOY = {'inner.py': 'def inner(x: float) -> float:\n    return x + {}\n',
       'outer.py': 'from rths_toy.inner import inner\n\n\ndef outer(x: float) -> float:\n    return inner(x) * 2.0\n'}
TOY_RUN = textwrap.dedent('''
    import rths_common.compiled as c
    c.PHYSICS = (*c.PHYSICS, 'rths_toy')
    from rths_toy.outer import outer
    f = c.compiled(outer, cache=True)
    print(f(1.0), sum(f.stats.cache_hits.values()))
''')


def test_a_changed_callee_is_never_run_from_a_stale_cache(tmp_path):
    """End to end, in fresh processes: the cached root reloads; a callee changed in another module recompiles."""
    package = tmp_path / 'rths_toy'
    package.mkdir()
    (package / '__init__.py').write_text('')
    (package / 'outer.py').write_text(TOY['outer.py'])

    def run(increment: str) -> list[str]:
        (package / 'inner.py').write_text(TOY['inner.py'].format(increment))
        env = {**os.environ, 'PYTHONPATH': str(tmp_path), 'PYTHONDONTWRITEBYTECODE': '1'}  # no stale .pyc either
        done = subprocess.run([sys.executable, '-c', TOY_RUN], capture_output=True, text=True, check=True,
                              timeout=300, env=env)
        return done.stdout.split()

    assert run('1.0') == ['4.0', '0']  # compiled, and cached
    assert run('1.0') == ['4.0', '1']  # loaded from the cache
    assert run('2.0') == ['6.0', '0']  # outer.py unchanged, inner changed: compiled again


RIG_PHYSICS = (*PHYSICS_PACKAGES, 'rths_stewart', 'rths_safety')


@pytest.mark.usefixtures('rig_kernel_compiled')
def test_the_rig_kernel_runs_the_physics_modules_own_functions():
    """The rig's kernel likewise: kinematics, frames, legs, the twins' and the supervisor's functions, their code."""
    from rths_engine import kernel_rig
    from rths_engine.fast_rig import rig_kernel

    tree = compiled_tree(rig_kernel())
    assert tree.pop('rths_engine.kernel_rig.run_rig_kernel').py_func.__code__ is kernel_rig.run_rig_kernel.__code__
    assert {name.rsplit('.', 1)[1] for name in tree} >= {
        'forward_kinematics', 'lengths_jacobian', 'ik_lengths', 'gauss_jordan', 'mat6_vec', 'exp_so3', 'log_so3',
        'planar_pose_of', 'planar_rate_of', 'platform_pose_of', 'sensor_wrench', 'load_at_ip', 'interpreted',
        'predicted_pose', 'legs_lag_step', 'legs_cascade_step', 'refined_twist', 'refined_forces', 'leg_loads',
        'rig_values', 'worst_limit', 'limit_level', 'hypot', 'workspace_values', 'stroke_violation', 'specimen',
        'disc_step', 'npc_channel_step', 'measurement_age', 'leg_speeds'}
    for name, dispatcher in tree.items():
        module, function = name.rsplit('.', 1)
        assert module.split('.')[0] in RIG_PHYSICS, name
        assert dispatcher.py_func.__code__ is getattr(sys.modules[module], function).__code__, name
        assert not imports(Path(sys.modules[module].__file__)) & {'numpy', 'numba'}, module


@pytest.mark.parametrize('extra', [
    ('run.t_stop=0.002', 'stewart.servo=lag', 'safety.enabled=true'),
    ('run.t_stop=0.003', 'stewart.servo=cascade', 'run.exchange_every=3', 'safety.enabled=false'),
    ('run.t_stop=0.002', 'stewart.servo=lag', 'safety.enabled=true', 'compensation.method=ats',
     'compensation.ats.warmup=0'),
    ('run.t_stop=0.003', 'stewart.servo=cascade', 'run.exchange_every=3', 'compensation.method=lead',
     'compensation.lead.order=3'),
    ('run.t_stop=0.002', 'stewart.servo=lag', 'compensation.method=ilc', 'stewart.delay=7'),
])
@pytest.mark.usefixtures('rig_kernel_compiled')
def test_the_rig_kernel_computes_nothing_itself(extra):
    """run_rig_kernel in plain Python over values it cannot compute with gives the compiled kernel's doubles."""
    from rths_engine import kernel_rig
    from rths_engine.fast_rig import rig_kernel, rig_setup

    params = scenario('npc', 'run.rig=stewart', *extra)
    run, models, rig, first, _ = rig_setup(params)
    signals, outs = {}, {}
    for name, func, values in (('python', tracing(kernel_rig.run_rig_kernel), traced), ('compiled', rig_kernel(),
                                                                                          plain)):
        signals[name] = np.empty((58 if params.compensation.method == 'none' else 61, params.run.exchanges))
        ff = np.array([[values(1e-6)] * 3] * params.run.exchanges, dtype=object if name == 'python' else np.float64)
        late = np.empty((params.stewart.delay + 1, 6), dtype=object if name == 'python' else np.float64)
        late[:] = [values(v) for v in first[8]]
        outs[name] = np.zeros(kernel_rig.OUT_SIZE)  # the servo's end and the supervisor's account too
        outs[name][kernel_rig.ACCOUNT_AT::5] = -np.inf
        outcome = func(values(run), values(models), values(rig), values(first), signals[name], outs[name], ff, late)
        assert outcome == (params.run.exchanges, kernel_rig.COMPLETED, -1, 0)
    assert np.array_equal(signals['python'], signals['compiled'])
    assert np.array_equal(outs['python'], outs['compiled'])
    assert (outs['compiled'][kernel_rig.ACCOUNT_AT::5] > 0).any() == params.safety.enabled  # peaks kept
