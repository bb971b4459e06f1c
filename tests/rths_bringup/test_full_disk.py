"""Nothing lost to a write error (issue 25, item 2): a small file system of the test's own fills during a run.

Each test mounts a tmpfs of 3 MB (the bench runs as root here), and unmounts it however it ends.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from rths_analysis.bag import read_raw
from rths_bringup.budget import BAG_BYTES_PER_MESSAGE, estimate
from rths_bringup.summary import elsewhere
from tests.support import ROOT, messages, scenario

RTHS = [sys.executable, '-m', 'rths_bringup']
ONE_SECOND = ('-s', 'npc', '--set', 'run.t_stop=1.0')


def rths(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *args], cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)


@pytest.fixture
def small_disk(tmp_path) -> Iterator[Path]:
    """A 3 MB tmpfs: a 1 s npc run needs some 14 MB distributed (journals and bag), 5 MB in process."""
    folder = tmp_path / 'disk'
    folder.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=3m', 'tmpfs', str(folder)], check=True)
    try:
        yield folder
    finally:
        subprocess.run(['umount', str(folder)], check=True)
        folder.rmdir()
        for out in ('run', 'sim'):
            elsewhere(folder / out).unlink(missing_ok=True)


@pytest.fixture(scope='module')
def one_second(tmp_path_factory) -> Path:
    """The engine's 1 s npc run: what the runs on the full disk must hold a prefix of."""
    out = tmp_path_factory.mktemp('reference') / 'sim'
    done = rths('sim', *ONE_SECOND, '-o', str(out))
    assert done.returncode == 0, done.stderr
    return out


def assert_prefix(bag: Path, reference: Path) -> dict[str, int]:
    """Every topic of ``bag`` (read as far as it goes) holds the reference's first messages, unchanged; their count."""
    raws, _, _ = read_raw(bag, [], None)
    got, want = {topic: [bytes(r) for r in found] for topic, found in raws.items()}, messages(reference)
    assert set(got) == set(want)
    for topic, raws in got.items():
        assert raws == want[topic][:len(raws)], topic
    return {topic: len(raws) for topic, raws in got.items()}


def test_the_estimate_is_the_bag_s_size(one_second):
    """The factors of `rths_bringup.budget` against a bag the bench writes now (zstd, the default)."""
    found = estimate(scenario('npc', 'run.t_stop=1.0'), 'mcap', distributed=False)
    actual = sum(p.stat().st_size for p in (one_second / 'bag').iterdir())
    assert 0.8 < found.bag_bytes / actual < 1.25, (found.bag_bytes, actual)
    assert found.bag_bytes == 10001 * 11 * BAG_BYTES_PER_MESSAGE['mcap/zstd']


@pytest.mark.parametrize('command', ['sim', 'run'])
def test_a_run_too_big_for_its_file_system_is_refused_before_it_starts(command, small_disk):
    out = small_disk / 'run'
    done = rths(command, *ONE_SECOND, '-o', str(out))
    assert done.returncode == 2, done.stderr
    assert f'{out}: the run needs about ' in done.stderr and f'the file system of {small_disk} has ' in done.stderr
    assert 'pass --no-space-check' in done.stderr
    assert not out.exists()
    long = rths('sim', '-s', 'npc', '--set', 'run.t_stop=100000', '-o', str(out))
    assert long.returncode == 2 and 'a bag of about 418 GB as mcap/zstd' in long.stderr


def test_a_full_disk_in_process_names_the_write_error_and_keeps_what_reads_back(small_disk, one_second):
    out = small_disk / 'sim'
    done = rths('sim', *ONE_SECOND, '-o', str(out), '--no-space-check')
    assert done.returncode == 1
    assert 'Traceback' not in done.stderr + done.stdout
    assert f'cannot write {out}/bag' in done.stderr and '[Errno 28] No space left on device' in done.stderr
    summary_at = elsewhere(out)  # the disk took no summary: it says where it went
    assert f'summary.json could not be written in {out}: it is in {summary_at}' in done.stderr
    summary = json.loads(summary_at.read_text())
    assert summary['status'] == 'failed' and '[Errno 28] No space left on device' in summary['reason']
    kept = assert_prefix(out / 'bag', one_second / 'bag')
    assert f'the bag holds its first {min(kept.values())} exchanges, as far as it got' in summary['reason']


@pytest.mark.ros
def test_a_full_disk_in_a_distributed_run_names_the_write_error_and_merges_later(small_disk, one_second,
                                                                                   clean_machine):
    out = small_disk / 'run'
    done = rths('run', *ONE_SECOND, '-o', str(out), '--no-space-check')
    assert done.returncode == 1
    assert 'Traceback' not in done.stderr + done.stdout
    summary_at = elsewhere(out)
    assert f'summary.json could not be written in {out}: it is in {summary_at}' in done.stderr
    summary = json.loads(summary_at.read_text())
    assert summary['status'] == 'failed' and not summary['finished']
    assert f'cannot write {out}' in summary['reason'] and '[Errno 28] No space left on device' in summary['reason']
    assert 'not an MCAP file' not in summary['reason']
    assert f'every message recorded is in {out}/journals, and `rths merge {out}` writes the bag' in summary['reason']
    assert not (out / 'bag').exists()  # a bag cut short is no bag: the journals are the record
    journals = sorted(p.name for p in (out / 'journals').iterdir())
    assert journals == ['exp_node.journal', 'npc_node.journal', 'num_node.journal', 'transfer_node.journal']
    subprocess.run(['mount', '-o', 'remount,size=64m', str(small_disk)], check=True)  # room again
    merged = rths('merge', str(out))
    assert merged.returncode == 0, merged.stderr
    kept = assert_prefix(out / 'bag', one_second / 'bag')
    assert 1000 < min(kept.values()) < 10001
    assert not (out / 'journals').exists() and not summary_at.exists()  # the summary is back in the run folder
    after = json.loads((out / 'summary.json').read_text())
    assert after['extra']['bag_written_by'] == 'rths merge, from the journals'
    assert after['extra']['messages_per_topic'] == {topic.removeprefix('/rths/'): n for topic, n in kept.items()}
    again = rths('merge', str(out))
    assert again.returncode == 2 and 'no journals to write a bag from' in again.stderr
