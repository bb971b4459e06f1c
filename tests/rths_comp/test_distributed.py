"""A compensated run through the distributed graph equals the engine's bit for bit (docs/MODEL.md §14).

With a compensator the transfer node takes q_IP(j) before it gives, and still sends q'_IP(j+1)
ahead at N = 1; ip/compensated is one of its record-only topics, journaled into the bag.
"""

from __future__ import annotations

import numpy as np
import pytest

from rths_analysis.compare import compare_bags
from rths_common import cdr
from rths_comp.ilc import save_correction
from tests.rths_bringup.test_distributed import RTHS, finish, processes_of, rths_run, summary_of
from tests.support import messages

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(('method', 'n'), [('ats', 1), ('inverse', 2), ('ilc', 1)])
def test_a_compensated_distributed_run_equals_the_engine(method, n, tmp_path, clean_machine):
    options: tuple[str, ...] = ('--set', 'run.t_stop=0.5', '--set', f'run.exchange_every={n}', '--set',
                                f'compensation.method={method}', '--set', 'compensation.ats.warmup=0.1')
    if method == 'ilc':  # a learned correction on top of its base (lead), read by the transfer node as by the engine
        t = np.arange(5001) * 1e-4
        save_correction(tmp_path / 'u.npy', np.stack([1e-5 * np.sin(6 * t), 2e-5 * np.sin(9 * t), 1e-4 * t], axis=1))
        options += ('--set', f'compensation.ilc.correction={tmp_path / "u.npy"}')
    engine = finish([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'sim'), *options])
    assert engine.returncode == 0, engine.stderr
    done = finish(rths_run(tmp_path / 'run', 'npc', *options))
    assert done.returncode == 0, done.stderr[-2000:]
    summary = summary_of(tmp_path / 'run')
    assert summary['status'] == 'finished' and summary['samples'] == 5001
    result = compare_bags(tmp_path / 'run', tmp_path / 'sim')
    assert result.identical, result.differences
    exchanges = 5000 // n + 1
    assert result.messages == exchanges * 12  # the study's 11 topics and ip/compensated
    compensated = messages(tmp_path / 'run' / 'bag')['/rths/ip/compensated']
    assert [cdr.stamp_of(r) for r in compensated] == [j * n * 100_000 for j in range(exchanges)]
    assert compensated[1:] != messages(tmp_path / 'run' / 'bag')['/rths/ip/command'][1:]
    assert not processes_of(tmp_path / 'run')
