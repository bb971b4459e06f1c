"""The fast engine on the platform's loop against the scalar engine: every value of every row, and how a run ends."""

from __future__ import annotations

import numpy as np
import pytest

from rths_engine.engine import Simulation
from rths_engine.fast import COMPENSATED, RECORD
from rths_engine.fast_rig import as_fast_run, rig_topics, simulate_rig
from tests.support import scenario

pytestmark = pytest.mark.usefixtures('rig_kernel_compiled')  # compiled once, not by two workers at once

SHORT = 'run.t_stop=0.3'


def platform(name: str, servo: str, safety: bool, *extra: str):
    return scenario(name, 'run.rig=stewart', f'stewart.servo={servo}', f'safety.enabled={str(safety).lower()}', *extra)


def scalar(params):
    """The scalar engine's rows (flattened), its run and what it recorded per topic."""
    sim = Simulation(params)
    rows = sim.run()
    assert tuple(sim.topics) == tuple(name for name, _ in rig_topics(params))
    return np.array([[v for part in row for v in part] for row in rows]), sim


@pytest.mark.parametrize('safety', [False, True], ids=['unsupervised', 'supervised'])
@pytest.mark.parametrize(('name', 'servo'), [('no_npc', 'lag'), ('npc', 'lag'), ('npc', 'cascade'),
                                             ('high_damping', 'cascade')])
def test_the_fast_engine_equals_the_scalar_engine_on_the_platform(name, servo, safety):
    """Through heel strike: every value of every topic bit for bit (the supervisor's warnings count among them)."""
    params = platform(name, servo, safety, SHORT)
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert sim.divergence is None and sim.safety_stop is None and sim.refusal is None
    assert fast.divergence is None and fast.safety_stop is None and fast.refusal is None
    assert fast.rows.shape == expected.shape == (3001, 58)
    assert np.array_equal(fast.rows, expected)
    assert np.ptp(fast.topic('ip/actual'), axis=0).max() > 1e-3  # the platform moved: a run, not a rest


@pytest.mark.parametrize('n', [2, 5])
def test_the_fast_engine_equals_the_scalar_engine_at_an_exchange_period(n):
    params = platform('npc', 'cascade', True, 'run.t_stop=0.2', f'run.exchange_every={n}')
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert (fast.divergence is None) == (sim.divergence is None)
    if sim.divergence is not None:
        assert fast.divergence == sim.divergence.sample
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)


def test_the_supervised_run_without_npc_holds_at_the_same_sample():
    """The study's supervised lag run: held near 2.84 s on a leg's speed, the same rows up to there."""
    params = platform('no_npc', 'lag', True)
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    stop, want = fast.safety_stop, sim.safety_stop
    assert want is not None and want.level == 'hold' and want.limit.startswith('leg_speed.') and 2.8 < want.t < 2.9
    assert stop is not None
    assert (stop.level, stop.limit, stop.value, stop.bound, stop.sample, stop.t) == (
        want.level, want.limit, want.value, want.bound, want.sample, want.t)
    assert str(stop) == str(want)
    assert fast.divergence is None and fast.refusal is None
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)


def test_a_diverging_platform_run_diverges_at_the_same_sample():
    """Legs' servos damped at ζ = 0.05 let the loop without NPC grow until the beam leaves the bound (at 1.84 s)."""
    params = platform('no_npc', 'lag', False, 'stewart.zeta=0.05', 'run.t_stop=2.0')
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert sim.divergence is not None and sim.divergence.body == 'beam' and 1.5 < sim.divergence.sample * 1e-4 < 2.0
    assert fast.divergence == sim.divergence.sample
    assert fast.safety_stop is None and fast.refusal is None
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)


def test_a_command_beyond_a_legs_stroke_is_refused_at_the_same_exchange():
    """A stroke of ±28 mm: leg 4 is commanded past it near 2.87 s, the platform holds, the rows before it stand."""
    params = platform('no_npc', 'lag', False, 'stewart.stroke=0.028')
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert sim.refusal is not None and fast.refusal is not None
    assert type(fast.refusal) is type(sim.refusal) and str(fast.refusal) == str(sim.refusal)
    assert fast.divergence is None and fast.safety_stop is None
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)


def correction(tmp_path, exchanges: int) -> str:
    """An ILC correction u(j) per exchange (x, y, φ) of a few tenths of a millimetre, zero at j = 0."""
    from rths_comp.ilc import save_correction

    t = np.arange(exchanges) * 1e-4
    u = np.stack([2e-4 * np.sin(2 * np.pi * t), 4e-4 * np.sin(4 * np.pi * t), 1e-3 * t], axis=1)
    u[0] = 0.0
    path = tmp_path / 'u.npy'
    save_correction(path, u)
    return str(path)


@pytest.mark.parametrize(('method', 'name', 'servo', 'safety', 'extra'), [
    ('inverse', 'npc', 'lag', True, ()),
    ('inverse', 'no_npc', 'cascade', False, ('compensation.model.delay=0.002', 'compensation.bandwidth=200')),
    ('lead', 'npc', 'cascade', True, ('compensation.lead.order=2',)),
    ('lead', 'no_npc', 'lag', False, ('run.exchange_every=2',)),
    ('ats', 'npc', 'lag', False, ('compensation.ats.warmup=0.1', 'stewart.f_n=12', 'stewart.zeta=0.5')),
    ('ats', 'npc', 'cascade', True, ('compensation.ats.warmup=0.05',)),
    ('ilc', 'npc', 'lag', True, ()),
])
def test_the_fast_engine_equals_the_scalar_engine_with_a_compensator_on_the_platform(method, name, servo, safety,
                                                                                    extra, tmp_path):
    """Every method on the planar command, ip/compensated among the rows: every value bit for bit, and it acts."""
    more = (f'compensation.ilc.correction={correction(tmp_path, 3001)}',) if method == 'ilc' else ()
    params = platform(name, servo, safety, SHORT, f'compensation.method={method}', *extra, *more)
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert sim.divergence is None and sim.safety_stop is None and sim.refusal is None
    assert fast.divergence is None and fast.safety_stop is None and fast.refusal is None
    assert fast.rows.shape == expected.shape == (params.run.exchanges, 61)
    assert np.array_equal(fast.rows, expected)
    c, q_ip = fast.topic('ip/compensated'), fast.topic('ip/command')
    assert np.array_equal(c[0], q_ip[0]) and np.abs(c - q_ip).max() > 1e-5  # c(0) = q_IP(0), then c is not q_IP
    legs = fast.topic('rig/legs_1_3/commanded')
    assert np.array_equal(legs, sim_topic(sim, expected, 'rig/legs_1_3/commanded'))
    run = as_fast_run(fast)
    assert run.names == RECORD + COMPENSATED and np.array_equal(run.block('c_x'), c)


def sim_topic(sim, rows, name: str) -> np.ndarray:
    """One topic's values out of the scalar engine's flattened rows."""
    at = 0
    for topic, width in rig_topics(sim.params):
        if topic == name:
            return rows[:, at:at + width]
        at += width
    raise KeyError(name)


def test_a_compensated_command_past_a_legs_speed_bound_is_held_at_the_same_sample():
    """A lead of 1 s drives a leg past its speed bound: the supervisor holds it where the scalar engine does."""
    params = platform('npc', 'lag', True, 'run.t_stop=0.6', 'compensation.method=lead', 'compensation.lead.time=1.0')
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    stop, want = fast.safety_stop, sim.safety_stop
    assert want is not None and want.limit.startswith('leg_speed.') and want.sample < 6000
    assert stop is not None and str(stop) == str(want)
    assert (stop.level, stop.limit, stop.value, stop.bound, stop.sample) == (
        want.level, want.limit, want.value, want.bound, want.sample)
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)


def test_what_the_fast_engine_does_not_run_it_refuses_by_name():
    """The Cartesian kernel never stands in for the rig's loop; a udp backend, a noisy sensor need the scalar engine."""
    from rths_engine.errors import FastEngineError
    from rths_engine.fast import simulate
    from rths_engine.fast_rig import simulate_loop

    params = platform('npc', 'lag', False, 'run.t_stop=0.01')
    with pytest.raises(FastEngineError, match=r"run\.rig = 'stewart'"):
        simulate(params)
    assert np.array_equal(simulate_loop(params).block('q_ip_actual_x'), simulate_rig(params).topic('ip/actual'))
    with pytest.raises(FastEngineError, match=r'udp://127\.0\.0\.1:9'):
        simulate_rig(platform('npc', 'lag', False, 'run.t_stop=0.01', 'stewart.backend=udp://127.0.0.1:9'))
    with pytest.raises(FastEngineError, match='ideal sensor'):
        simulate_rig(platform('npc', 'lag', False, 'run.t_stop=0.01', 'stewart.sensor_noise_force=0.1'))


@pytest.mark.parametrize(('servo', 'extra'), [('lag', ('stewart.f_n=12', 'stewart.zeta=0.5')),
                                              ('cascade', ('compensation.method=ats', 'compensation.ats.warmup=0.1'))])
def test_the_legs_setpoint_delay_equals_the_scalar_engine(servo, extra):
    """stewart.delay: the servo gets each setpoint 5 ms late, in both engines alike; and it is not the undelayed run."""
    params = platform('npc', servo, True, SHORT, 'stewart.delay=50', *extra)
    expected, sim = scalar(params)
    fast = simulate_rig(params)
    assert sim.divergence is None and sim.safety_stop is None and fast.safety_stop is None
    assert fast.rows.shape == expected.shape
    assert np.array_equal(fast.rows, expected)
    undelayed = simulate_rig(platform('npc', servo, True, SHORT, *extra))
    assert np.abs(undelayed.topic('ip/actual') - fast.topic('ip/actual')).max() > 1e-4
