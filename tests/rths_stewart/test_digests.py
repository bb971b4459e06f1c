"""The platform study's runs are pinned: SHA-256 digests of every value the in-process engine gives.

The runs are those `rths paper` runs on the platform (rths_analysis.platform_study: no_npc, npc and
high_damping on the lag and cascade servos, and no_npc on the lag servo with the supervisor on,
which holds near 2.84 s on the last bit of the legs' speeds). Nothing a run computes goes through
BLAS, LAPACK or a SIMD-width-dependent reduction
(docs/ARCHITECTURE.md, "What is reproducible across machines"): the held run gives its digest
again under other OpenBLAS kernels and with numpy's widest SIMD paths off, in subprocesses.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import struct
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

from rths_analysis.platform_study import THROUGH_ACTUATOR, PlatformRun, platform_runs
from rths_common.step import Values, as_wrench
from rths_common.topics import ALL_TOPICS, WRENCH
from rths_engine.engine import DeclaredRun, run_declared
from tests.support import ROOT, scenario

pytestmark = pytest.mark.spread  # six full platform runs: over both workers

RUNS = {run.label: run for run in platform_runs(THROUGH_ACTUATOR)}
SUPERVISED = 'platform/lag/no_npc_supervised'
PLATFORM_DIGESTS = {
    'platform/lag/no_npc': '5f56ac9cf4daf56b', 'platform/lag/npc': '4916fc6dad05769c',
    'platform/lag/high_damping': '1f0731d60c6ad4ea', 'platform/cascade/no_npc': '1ebdb144e4ce9a46',
    'platform/cascade/npc': '674ff7d5bfe600b8', 'platform/cascade/high_damping': '84fa6ca14e0b07ab',
    SUPERVISED: '6992362fdae564e0',
}
"""SHA-256 (first 16 hex digits) of every value of every topic of every exchange of the study's platform runs, as
the engine computed them with the kinematics in plain floats (rths_stewart.matrix6)."""
SHORT = 'run.t_stop=0.3'
SHORT_DIGESTS = {
    'platform/lag/no_npc': 'd94c383a587da6a5', 'platform/lag/npc': 'b7ff3edd3f2b596a',
    'platform/lag/high_damping': '863fdadde0d19052', 'platform/cascade/no_npc': '454e0d27c4c53d12',
    'platform/cascade/npc': 'feaeb902cab21573', 'platform/cascade/high_damping': '99e393957e68f7b8',
}
"""The same for their first 0.3 s (`SHORT`): the quick guard of the full runs' pins."""


def declared(label: str, *overrides: str) -> DeclaredRun:
    """The platform run ``label`` as `rths paper` runs it (the rig's contract as declared), with ``overrides`` last."""
    run: PlatformRun = RUNS[label]
    return run_declared(scenario(run.scenario, *run.overrides(), *overrides))


WRENCHES = {t.name for t in ALL_TOPICS if t.msgtype == WRENCH}


def digest(values: Mapping[str, Sequence[Values]]) -> str:
    """Every double of every topic's values as its message carries them, topic by topic in name order, exchange by
    exchange (a ground reaction, given as a planar force, with the zero moment its WrenchStamped carries)."""
    h = hashlib.sha256()
    for topic in sorted(values):
        h.update(topic.encode())
        for value in values[topic]:
            carried = as_wrench(value) if topic in WRENCHES else value
            h.update(struct.pack(f'{len(carried)}d', *carried))
    return h.hexdigest()[:16]


def test_the_digests_pin_the_runs_rths_paper_runs_on_the_platform():
    assert sorted(PLATFORM_DIGESTS) == sorted(RUNS) and sorted(SHORT_DIGESTS) == sorted(set(RUNS) - {SUPERVISED})
    assert RUNS[SUPERVISED].supervised and RUNS[SUPERVISED].scenario == 'no_npc'


@pytest.mark.parametrize('label', sorted(SHORT_DIGESTS))
def test_the_platform_runs_first_part_is_the_run_it_was(label):
    run = declared(label, SHORT)
    assert digest(run.values) == SHORT_DIGESTS[label]
    assert run.divergence is None and run.safety_stop is None


def test_the_supervised_run_without_npc_is_held_where_it_was():
    run = declared(SUPERVISED)
    stop = run.safety_stop
    assert stop is not None and (stop.level, stop.limit.split('.')[0]) == ('hold', 'leg_speed'), stop
    assert 2.8 < stop.t < 2.9  # the run of the report's supervisor section
    assert digest(run.values) == PLATFORM_DIGESTS[SUPERVISED], (stop.limit, stop.sample, stop.value)


@pytest.mark.slow
@pytest.mark.parametrize('label', sorted(set(PLATFORM_DIGESTS) - {SUPERVISED}))
def test_the_platform_run_is_the_run_it_was(label):
    run = declared(label)
    assert digest(run.values) == PLATFORM_DIGESTS[label]
    assert run.safety_stop is None


def held_run() -> None:
    """In a subprocess: the supervised run's digest and stop, numpy's CPU features and OpenBLAS's kernel, as JSON."""
    import ctypes
    import glob

    import numpy as np
    from numpy._core._multiarray_umath import __cpu_features__

    run = declared(SUPERVISED)
    core = ''
    for library in glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, 'numpy.libs', '*openblas*')):
        corename = ctypes.CDLL(library).scipy_openblas_get_corename64_
        corename.restype = ctypes.c_char_p
        core = corename().decode()
    stop = run.safety_stop
    print(json.dumps({'digest': digest(run.values), 'openblas': core,
                      'numpy': sorted(name for name, on in __cpu_features__.items() if on),
                      'stop': None if stop is None else [stop.limit, stop.sample]}))


KERNELS = {'Haswell': 'avx2', 'Sandybridge': 'avx'}
"""OpenBLAS kernels to force and the CPU flag each needs."""


def cpu_flags() -> set[str]:
    for line in Path('/proc/cpuinfo').read_text().splitlines():
        if line.startswith('flags'):
            return set(line.split(':', 1)[1].split())
    return set()


def numpy_wide_simd() -> list[str]:
    """numpy's dispatched SIMD targets this CPU has (X86_V3, X86_V4, AVX512_ICL, ...): what can be turned off."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]


@pytest.mark.slow
def test_the_held_run_is_the_same_under_other_blas_kernels_and_simd_widths():
    """A subprocess per kernel this CPU can run (OPENBLAS_CORETYPE set, never unset), one with numpy's wide SIMD off.

    The settings tried, and what each subprocess found in force, are in every assertion's message.
    """
    flags = cpu_flags()
    settings = [{'OPENBLAS_CORETYPE': kernel} for kernel, flag in KERNELS.items() if flag in flags]
    assert settings, f'no OpenBLAS kernel of {sorted(KERNELS)} can be forced on this CPU (flags {sorted(flags)})'
    wide = numpy_wide_simd()
    if wide:
        settings.append({'NPY_DISABLE_CPU_FEATURES': ' '.join(wide)})
    processes = [subprocess.Popen([sys.executable, '-c', 'from tests.rths_stewart.test_digests import held_run; '
                                   'held_run()'], cwd=ROOT, env={**os.environ, **setting}, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for setting in settings]
    seen = []
    for setting, process in zip(settings, processes, strict=True):
        out, err = process.communicate(timeout=1800)
        assert process.returncode == 0, err[-3000:]
        result = json.loads(out.splitlines()[-1])
        seen.append((setting, result))
        if 'OPENBLAS_CORETYPE' in setting:
            assert result['openblas'].lower() == setting['OPENBLAS_CORETYPE'].lower(), seen
        else:
            assert not set(wide) & set(result['numpy']), seen
    print('tried:', *(f'{setting} -> {result["digest"]} (OpenBLAS {result["openblas"]})' for setting, result in seen),
          sep='\n  ')
    assert len({result['digest'] for _, result in seen}) == 1, seen
    assert seen[0][1]['digest'] == PLATFORM_DIGESTS[SUPERVISED], seen

def test_what_a_platform_run_computes_imports_neither_numpy_nor_blas():
    """rths_stewart and rths_safety are plain floats; the beam's equilibrium calls scipy's MINPACK only."""
    modules = [*sorted((ROOT / 'src' / 'rths_stewart' / 'rths_stewart').rglob('*.py')),
               *sorted((ROOT / 'src' / 'rths_safety' / 'rths_safety').rglob('*.py')),
               ROOT / 'src' / 'rths_exp' / 'rths_exp' / 'equilibrium.py']
    for path in modules:
        tree = ast.parse(path.read_text(), filename=str(path))
        names = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        names |= {f'{node.module}.{alias.name}' for node in ast.walk(tree)
                  if isinstance(node, ast.ImportFrom) and node.module for alias in node.names}
        assert not {n for n in names if n.split('.')[0] == 'numpy'}, path
        assert {n for n in names if n.split('.')[0] == 'scipy'} <= {'scipy.optimize', 'scipy.optimize.fsolve'}, path
