"""What replay reads and says, without ROS: foreign files, truncated bags, another namespace, its closing words."""

from __future__ import annotations

import pytest

from rths_analysis.errors import BagError
from rths_bringup.replay import ReplayResult, renamed, summary_lines, timeline
from rths_bringup.runs import create_run_dir, simulate
from tests.support import scenario


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('timeline') / 'npc'
    create_run_dir(out, overwrite=False)
    assert simulate(scenario('npc', 'run.t_stop=0.3'), out, scenario='npc', storage='mcap', parameter_files=[],
                    overrides=[]).finished
    return out


def test_random_bytes_named_mcap_are_not_an_mcap_file(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(BagError, match=r'junk\.mcap: not an MCAP file'):
        timeline(junk, None)
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(BagError, match=r'empty\.mcap: an empty file \(0 bytes\)'):
        timeline(empty, None)


def test_a_truncated_bag_is_noted(short_run, tmp_path):
    messages, _, truncated = timeline(short_run, None)
    assert truncated is None and messages
    cut = tmp_path / 'cut.mcap'
    data = (short_run / 'bag' / 'bag.mcap').read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    fewer, _, truncated = timeline(cut, None)
    assert truncated and 0 < len(fewer) < len(messages)
    assert fewer == messages[:len(fewer)]  # the whole chunks before the cut, in the same order


def test_another_namespace_renames_the_bag_s_topics_only():
    assert renamed('/rths/ip/command', '/rths', '/rig2') == '/rig2/ip/command'
    assert renamed('/rths/exp/contact/heel', '/rths', 'lab/rig2') == '/lab/rig2/exp/contact/heel'
    assert renamed('/clock', '/rths', '/rig2') == '/clock'
    assert renamed('/rths/ip/command', '/rths', None) == '/rths/ip/command'


def test_the_closing_words_say_what_was_published_and_over_which_span():
    done = ReplayResult(4, {'/clock': 2, '/rths/ip/command': 2, '/rths/npc/damping': 0}, 0.0001, 0.5, None,
                        bag_s=0.2)
    assert summary_lines(done) == ['replay: published 4 messages on 2 topic(s), 0.0001 s of simulated time, in 0.50 s']
    stopped = ReplayResult(4, {'/clock': 2}, 0.05, 0.5, 'SIGINT', bag_s=0.2, truncated='cut at byte 100')
    lines = summary_lines(stopped)
    assert lines[0].endswith("stopped by SIGINT after 0.0500 s of the bag's 0.2000 s")
    assert lines[1].startswith('replay: warning: the bag ends early (cut at byte 100)')
    waited = ReplayResult(0, {}, 0.0, 3.0, None, waited_out='replay: gave up after 3 s (--wait-timeout): ...')
    assert summary_lines(waited) == ['replay: gave up after 3 s (--wait-timeout): ...', 'replay: published nothing']


def test_a_compensated_bag_replays_its_compensated_command_by_default(short_run, tmp_path):
    from rths_analysis.bag import read_raw
    from rths_common.topics import ALL_TOPICS, IP_COMPENSATED

    out = tmp_path / 'lead'
    create_run_dir(out, overwrite=False)
    assert simulate(scenario('npc', 'run.t_stop=0.05', 'compensation.method=lead'), out, scenario='npc',
                    storage='mcap', parameter_files=[], overrides=[]).finished
    messages, types, _ = timeline(out, None)
    compensated = IP_COMPENSATED.resolve()
    assert types[compensated] == IP_COMPENSATED.msgtype
    raws, held, _ = read_raw(out, [], None)
    assert set(types) == set(held)  # every topic of the bag, ip/compensated among them
    assert [m[3] for m in messages if m[2] == compensated] == [bytes(r) for r in raws[compensated]]
    order = [t.resolve() for t in ALL_TOPICS]
    first = [m[2] for m in messages if m[0] == messages[-1][0] and m[2] != '/clock']  # one sample's messages
    assert first == sorted(first, key=order.index) and compensated in first
    plain, plain_types, _ = timeline(short_run, None)  # an uncompensated bag: no such topic, and no complaint
    assert compensated not in plain_types and plain
