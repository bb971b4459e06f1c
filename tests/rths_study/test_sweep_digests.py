"""A sweep's table stays value for value what it was: results.csv's SHA-256 pinned, with and without the criteria.

The digests are those of 6f6b242's sweeps (before the measures and criteria were compiled, issue 21):
every column of every row, diverged runs, diverged references and compensated runs among them.
A change that moves one bit of one measure fails here; a deliberate change of a measure updates
the digest and says why in its commit.
"""

from __future__ import annotations

import hashlib

import pytest

from rths_study.spec import plan
from rths_study.sweep import run_sweep
from tests.support import scenario

SWEEPS = {
    'npc: diverged and stable': (('run.t_stop=0.3',), ['npc.g_p.y=0,800', 'run.exchange_every=1,5']),
    'npc: diverged references': (('run.t_stop=0.3', 'run.exchange_every=10'), ['npc.g_p.phi=0,800']),
    'npc: compensated': (('run.t_stop=0.3',), ['compensation.method=inverse,lead']),
}
DIGESTS = {
    ('npc: diverged and stable', True): 'cf58787fa283fb5973bb3206d6bac3357553589deaa8ca2238a8eaeb33d1def4',
    ('npc: diverged and stable', False): '5ca8b7960a57d2da07ac202e0b071b7fb71bccdd84152c1a64e96c976f543670',
    ('npc: diverged references', True): '7aa441a4a750c74911d441461fe2e7033ca0f9fbbe61a3620ff15240062814ee',
    ('npc: diverged references', False): '873f314b0d0738f8db23d03c664f0a5941fb3d9e3cabfc2eea3dc9ed89672bc4',
    ('npc: compensated', True): '50d9f77ed590f367fae63fce94e6a8276921b19c4bfe6bcc73346ee8989e7cbd',
    ('npc: compensated', False): '2bb1f1a07ebe5880529ec7534c84f61e9005b9b086b0666f195ea591996ce624',
}


@pytest.mark.parametrize(('name', 'criteria'), list(DIGESTS))
def test_a_sweeps_table_is_bit_for_bit_what_it_was(tmp_path, name, criteria):
    overrides, grid = SWEEPS[name]
    outcome = run_sweep(plan(scenario('npc', *overrides), grid, []), tmp_path, jobs=2, criteria=criteria)
    assert outcome.complete
    assert hashlib.sha256((tmp_path / 'results.csv').read_bytes()).hexdigest() == DIGESTS[name, criteria]
