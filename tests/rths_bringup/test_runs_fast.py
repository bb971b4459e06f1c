"""A platform run's folder from the compiled rig engine against the scalar engine's: the same bytes and summary."""

from __future__ import annotations

import json

import pytest

from rths_bringup.runs import create_run_dir, simulate
from rths_bringup.runs_fast import fast_eligible, simulate_fast
from tests.support import scenario

SHORT = 'run.t_stop=0.3'
"""Through heel strike (as tests/rths_engine/test_fast_rig.py)."""
TIMED = ('wall_time_s', 'real_time_factor')
"""What differs between two runs of one engine too."""


def platform(name, servo, *extra, safety=False):
    return scenario(name, 'run.rig=stewart', f'stewart.servo={servo}', f'safety.enabled={str(safety).lower()}', *extra)


def both(params, tmp_path, name):
    """The scalar engine's run folder and the fast path's, and the fast path's summary (None: left to the scalar)."""
    scalar, fast = tmp_path / 'scalar', tmp_path / 'fast'
    for folder in (scalar, fast):
        create_run_dir(folder, False)
    given = simulate_fast(params, fast, scenario=name, storage='mcap', parameter_files=['a.yaml'], overrides=['x=1'])
    simulate(params, scalar, scenario=name, storage='mcap', parameter_files=['a.yaml'], overrides=['x=1'])
    return scalar, fast, given


def assert_same_files(scalar, fast):
    """Every file of the two folders byte for byte, the summary aside; the job marker but for its start time."""
    files = sorted(p.relative_to(scalar) for p in scalar.rglob('*') if p.is_file())
    assert {'bag/bag.mcap', 'params.yaml', 'summary.json', '.rths-job'} <= {f.as_posix() for f in files}
    assert files == sorted(p.relative_to(fast) for p in fast.rglob('*') if p.is_file())
    for file in files:
        if file.name == '.rths-job':  # created by the test for each folder, perhaps a second apart
            want, got = (json.loads((folder / file).read_text()) for folder in (scalar, fast))
            assert {k: v for k, v in got.items() if k != 'started'} == {k: v for k, v in want.items() if k != 'started'}
        elif file.name != 'summary.json':
            assert (scalar / file).read_bytes() == (fast / file).read_bytes(), file


@pytest.mark.parametrize(('name', 'servo'), [('no_npc', 'lag'), ('npc', 'cascade')])
def test_the_fast_folder_is_the_scalar_engines(tmp_path, name, servo):
    """Every file byte for byte (the bag, params.yaml, the marker), the summary but for its wall time."""
    params = platform(name, servo, SHORT)
    assert fast_eligible(params)
    scalar, fast, given = both(params, tmp_path, name)
    assert given is not None and given.status == 'finished'
    assert_same_files(scalar, fast)
    want, got = (json.loads((folder / 'summary.json').read_text()) for folder in (scalar, fast))
    assert want['initial_state']['staleness']['count'] == 3001 and 'preloads' in want['initial_state']
    assert {k: v for k, v in got.items() if k not in TIMED} == {k: v for k, v in want.items() if k not in TIMED}


SUPERVISED = {
    'quiet': ('no_npc', 'lag', ()),
    'warns': ('npc', 'cascade', ('safety.warn_ratio=0.05',)),
    'holds': ('no_npc', 'lag', ('stewart.v_leg_max=0.0066', 'safety.ramp_time=10')),
    'holds_command': ('npc', 'cascade', ('safety.workspace=[0.0003,0.0007,0.005]',)),
    'aborts': ('npc', 'cascade', ('safety.leg_ratio=1', 'stewart.v_leg_max=0.0066', 'safety.ramp_time=10')),
}
"""Supervised runs of 0.3 s: one without a warning, one that warns and finishes, one held on a measurement
(a leg's speed; the ramps slowed to stay below it), one held on a command (the workspace), one aborted (a
leg's speed at its rating: leg_ratio 1)."""


@pytest.mark.parametrize('case', list(SUPERVISED))
def test_a_supervised_folder_is_the_scalar_engines(tmp_path, case):
    """The supervisor's account (checks, warnings, peaks, the stop), the ramps and every byte: the scalar engine's."""
    name, servo, extra = SUPERVISED[case]
    params = platform(name, servo, SHORT, *extra, safety=True)
    assert fast_eligible(params)
    scalar, fast, given = both(params, tmp_path, name)
    assert given is not None
    assert_same_files(scalar, fast)
    want, got = (json.loads((folder / 'summary.json').read_text()) for folder in (scalar, fast))
    for key in sorted(set(want) | set(got)):  # field by field: a difference names its field
        if key not in TIMED:
            assert got.get(key) == want.get(key), key
    safety, stop, ramps = want['extra']['safety'], want['extra']['safety_stop'], want['extra']['ramps']
    assert safety['enabled'] and safety['checks'] > 1000 and safety['peaks']
    if case == 'quiet':
        assert want['status'] == 'finished' and safety['warnings_total'] == 0 and stop is None
    elif case == 'warns':
        assert want['status'] == 'finished' and safety['warnings_total'] > 100 and stop is None
    else:
        level, limit = {'holds': ('hold', 'leg_speed.'), 'holds_command': ('hold', 'workspace.'),
                        'aborts': ('abort', 'leg_speed.')}[case]
        assert want['status'] != 'finished' and stop['level'] == level and stop['limit'].startswith(limit)
        assert 0 < stop['sample'] < params.run.steps and safety['acted'] == [stop]
    assert (ramps['out'] is None) == (case == 'aborts')  # a hold ramps home, an abort turns the drives off


def test_a_run_that_ends_early_is_left_to_the_scalar_engine(tmp_path):
    """A divergence's words are the scalar engine's: the fast path writes nothing (servos at ζ = 0.05: at 1.84 s)."""
    params = platform('no_npc', 'lag', 'stewart.zeta=0.05', 'run.t_stop=2.0')
    assert fast_eligible(params)
    create_run_dir(tmp_path / 'run', False)
    assert simulate_fast(params, tmp_path / 'run', scenario='no_npc', storage='mcap', parameter_files=[],
                         overrides=[]) is None
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == ['.rths-job']

