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


@pytest.mark.parametrize(('name', 'servo'), [('no_npc', 'lag'), ('npc', 'cascade')])
def test_the_fast_folder_is_the_scalar_engines(tmp_path, name, servo):
    """Every file byte for byte (the bag, params.yaml, the marker), the summary but for its wall time."""
    params = platform(name, servo, SHORT)
    assert fast_eligible(params)
    scalar, fast, given = both(params, tmp_path, name)
    assert given is not None and given.status == 'finished'
    files = sorted(p.relative_to(scalar) for p in scalar.rglob('*') if p.is_file())
    assert {'bag/bag.mcap', 'params.yaml', 'summary.json'} <= {f.as_posix() for f in files}
    assert files == sorted(p.relative_to(fast) for p in fast.rglob('*') if p.is_file())
    for file in files:
        if file.name != 'summary.json':
            assert (scalar / file).read_bytes() == (fast / file).read_bytes(), file
    want, got = (json.loads((folder / 'summary.json').read_text()) for folder in (scalar, fast))
    assert want['initial_state']['staleness']['count'] == 3001 and 'preloads' in want['initial_state']
    assert {k: v for k, v in got.items() if k not in TIMED} == {k: v for k, v in want.items() if k not in TIMED}


def test_a_supervised_run_is_left_to_the_scalar_engine(tmp_path):
    """The supervisor's checks, warnings and peaks are the scalar engine's account: nothing is written."""
    params = platform('no_npc', 'lag', SHORT, safety=True)
    assert not fast_eligible(params)
    create_run_dir(tmp_path / 'run', False)
    assert simulate_fast(params, tmp_path / 'run', scenario='no_npc', storage='mcap', parameter_files=[],
                         overrides=[]) is None
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == ['.rths-job']


def test_a_run_that_ends_early_is_left_to_the_scalar_engine(tmp_path):
    """A divergence's words are the scalar engine's: the fast path writes nothing (servos at ζ = 0.05: at 1.84 s)."""
    params = platform('no_npc', 'lag', 'stewart.zeta=0.05', 'run.t_stop=2.0')
    assert fast_eligible(params)
    create_run_dir(tmp_path / 'run', False)
    assert simulate_fast(params, tmp_path / 'run', scenario='no_npc', storage='mcap', parameter_files=[],
                         overrides=[]) is None
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == ['.rths-job']
