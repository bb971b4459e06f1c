"""The rths command on run folders: outputs, refusals, divergence and interruption (issue: the engine)."""

from __future__ import annotations

import json
import os
import pty
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from rths_common.paramfiles import load
from rths_common.topics import TOPICS
from tests.support import CONFIG, ROOT, STUDY
from tests.support.wording import divergence_in_units

pytestmark = pytest.mark.spread  # many runs, one of a whole reproduction: over both workers

RTHS = [sys.executable, '-m', 'rths_bringup']


def rths(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RTHS, *args], cwd=cwd, capture_output=True, text=True, timeout=300, check=False)


def counts(bag: Path) -> dict[str, int]:
    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def test_sim_writes_a_run_folder(tmp_path):
    out = tmp_path / 'run'
    done = rths('sim', '--scenario', 'npc', '--out', str(out), '--set', 'run.t_stop=0.1')
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ['.rths-job', 'bag', 'params.yaml', 'summary.json']
    assert json.loads((out / '.rths-job').read_text())['kind'] == 'run'
    assert (out / 'bag' / 'bag.mcap').is_file() and (out / 'bag' / 'metadata.yaml').is_file()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['scenario'] == 'npc' and summary['status'] == 'finished' and summary['finished'] is True
    assert summary['samples'] == summary['samples_expected'] == 1001
    assert summary['t_end'] == 0.1 and summary['real_time_factor'] > 0 and summary['wall_time_s'] > 0
    assert set(summary['final_state']) >= {'disc', 'beam', 't'}
    assert abs(summary['initial_state']['preloads']['f_0y'] - 10.0 * 9.81) < 1e-9
    resolved = load([out / 'params.yaml'])
    assert resolved == load([CONFIG / 'paper.yaml', CONFIG / 'scenarios' / 'npc.yaml'], ['run.t_stop=0.1'])
    assert counts(out / 'bag') == dict.fromkeys((t.resolve() for t in TOPICS), 1001)


def test_sqlite3_storage(tmp_path):
    out = tmp_path / 'run'
    assert rths('sim', '-s', 'reference', '-o', str(out), '--storage', 'sqlite3', '--set', 'run.t_stop=0.01'
                ).returncode == 0
    assert (out / 'bag' / 'bag.db3').is_file()
    assert set(counts(out / 'bag').values()) == {101}


def test_existing_folder_is_not_overwritten_silently(tmp_path):
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'precious.txt').write_text('keep me')
    refused = rths('sim', '-s', 'npc', '-o', str(out), '--set', 'run.t_stop=0.01')
    assert refused.returncode == 2 and 'is not a run of this project (it holds precious.txt)' in refused.stderr
    assert (out / 'precious.txt').read_text() == 'keep me'
    run = tmp_path / 'done'
    assert rths('sim', '-s', 'npc', '-o', str(run), '--set', 'run.t_stop=0.01').returncode == 0
    refused = rths('sim', '-s', 'npc', '-o', str(run), '--set', 'run.t_stop=0.01')
    assert refused.returncode == 2 and 'exists already, holding a run' in refused.stderr and 'pass --overwrite' in \
        refused.stderr


def test_overwrite_replaces_only_a_run_and_names_what_else_is_there(tmp_path):
    mine = tmp_path / 'documents'
    mine.mkdir()
    (mine / 'important.txt').write_text('keep me')
    (mine / 'thesis').mkdir()
    refused = rths('sim', '-s', 'npc', '-o', str(mine), '--set', 'run.t_stop=0.01', '--overwrite')
    assert refused.returncode == 2
    assert 'is not a run of this project (it holds important.txt, thesis)' in refused.stderr
    assert (mine / 'important.txt').read_text() == 'keep me'
    a_file = tmp_path / 'notes.txt'
    a_file.write_text('keep me')
    refused = rths('sim', '-s', 'npc', '-o', str(a_file), '--set', 'run.t_stop=0.01', '--overwrite')
    assert refused.returncode == 2 and 'is a file' in refused.stderr and a_file.read_text() == 'keep me'

    run = tmp_path / 'run'
    assert rths('sim', '-s', 'npc', '-o', str(run), '--set', 'run.t_stop=0.01').returncode == 0
    first = json.loads((run / 'summary.json').read_text())['wall_time_s']
    assert rths('sim', '-s', 'npc', '-o', str(run), '--set', 'run.t_stop=0.02', '--overwrite').returncode == 0
    assert json.loads((run / 'summary.json').read_text())['samples'] == 201  # replaced
    assert json.loads((run / 'summary.json').read_text())['wall_time_s'] != first
    (run / 'mine.txt').write_text('keep me')  # a run folder with something else in it is not replaced either
    refused = rths('sim', '-s', 'npc', '-o', str(run), '--set', 'run.t_stop=0.01', '--overwrite')
    assert refused.returncode == 2 and (run / 'mine.txt').exists()
    assert 'holds mine.txt beside a run: --overwrite replaces only what rths sim or rths run writes' in refused.stderr

    paper = tmp_path / 'paper'
    paper.mkdir()
    (paper / 'important.txt').write_text('keep me')
    refused = rths('paper', '--engine', 'inprocess', '--scenarios', 'npc', '--set', 'run.t_stop=0.01', '-o',
                   str(paper), '--overwrite')
    assert refused.returncode == 2 and 'is not a paper reproduction of this project (it holds important.txt)' in \
        refused.stderr
    assert sorted(p.name for p in paper.iterdir()) == ['important.txt']


def test_works_from_any_directory(tmp_path):
    rths_exe = Path(sys.executable).with_name('rths')
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != 'RTHS_CONFIG_DIR'}
    done = subprocess.run([str(rths_exe), 'sim', '-s', 'npc', '-o', 'run', '--set', 'run.t_stop=0.01'], cwd=elsewhere,
                          capture_output=True, text=True, timeout=300, check=False, env=env)
    assert done.returncode == 0, done.stderr
    assert load([elsewhere / 'run' / 'params.yaml']) == load([CONFIG / 'paper.yaml', CONFIG / 'scenarios' / 'npc.yaml'],
                                                             ['run.t_stop=0.01'])
    shown = subprocess.run([str(rths_exe), 'params', '-s', 'high_damping'], cwd=elsewhere, capture_output=True,
                           text=True, timeout=120, check=False, env=env)
    assert shown.returncode == 0, shown.stderr
    (elsewhere / 'shown.yaml').write_text(shown.stdout)
    assert load([elsewhere / 'shown.yaml']) == load([CONFIG / 'paper.yaml', CONFIG / 'scenarios' / 'high_damping.yaml'])


def test_the_study_s_configuration_is_in_the_package(tmp_path):
    source = tmp_path / 'rths_common'
    shutil.copytree(ROOT / 'src' / 'rths_common', source, ignore=shutil.ignore_patterns('build', '*.egg-info'))
    done = subprocess.run([sys.executable, '-m', 'pip', 'wheel', '--quiet', '--no-deps', '--no-build-isolation',
                           '-w', str(tmp_path / 'wheel'), str(source)], capture_output=True, text=True, timeout=300,
                          check=False)
    assert done.returncode == 0, done.stderr
    (wheel,) = (tmp_path / 'wheel').glob('*.whl')
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in ['paper.yaml', *(f'scenarios/{s}.yaml' for s in STUDY)]:
        assert f'rths_common/study_config/{name}' in names  # package data: found beside the module
        assert f'rths_common-0.1.0.data/data/share/rths_common/config/{name}' in names  # the ament share dir


def test_output_in_a_file_is_plain_unwrapped_lines(tmp_path):
    out = tmp_path / ('a-folder-with-a-long-name-' * 4) / 'npc'
    log = tmp_path / 'log.txt'
    with log.open('w') as stream:  # not a terminal, even if the terminal is narrow
        done = subprocess.run([*RTHS, 'sim', '-s', 'npc', '-o', str(out), '--set', 'run.t_stop=0.05'], cwd=ROOT,
                              stdout=stream, stderr=subprocess.STDOUT, timeout=300, check=False,
                              env={**os.environ, 'COLUMNS': '40'})
    assert done.returncode == 0
    text = log.read_text()
    assert '\x1b[' not in text and '━' not in text  # no colours, no progress bar
    (line,) = [line for line in text.splitlines() if 'finished' in line]
    assert line.startswith('npc: finished - 501/501 samples in ') and line.endswith(f'-> {out}')


def test_a_progress_bar_on_a_terminal(tmp_path):
    leader, follower = pty.openpty()
    proc = subprocess.Popen([*RTHS, 'sim', '-s', 'npc', '-o', str(tmp_path / 'run'), '--set', 'run.t_stop=0.05'],
                            cwd=ROOT, stdin=follower, stdout=follower, stderr=follower, env={**os.environ,
                                                                                          'COLUMNS': '120'})
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    assert proc.wait(timeout=120) == 0
    assert '━' in b''.join(chunks).decode(errors='replace')


def test_bad_parameters_are_refused_before_anything_runs(tmp_path):
    out = tmp_path / 'run'
    refused = rths('sim', '-s', 'npc', '-o', str(out), '--set', 'exp.m=-0.4', '--set', 'run.dt=3e-4')
    assert refused.returncode == 2
    assert 'exp.m = -0.4: must be positive' in refused.stderr
    assert 'run.t_stop = 4.0: must be a whole multiple of run.dt = 0.0003' in refused.stderr
    assert not out.exists()
    unknown = rths('sim', '-s', 'nonsense', '-o', str(out))
    assert unknown.returncode == 2 and "scenario 'nonsense'" in unknown.stderr and 'npc' in unknown.stderr


def test_divergence_stops_the_run_and_keeps_the_bag(tmp_path):
    out = tmp_path / 'signed'
    done = rths('sim', '-s', 'npc', '-o', str(out), '--set', 'npc.normalization=signed')
    assert done.returncode == 1
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'diverged' and not summary['finished']
    worded = divergence_in_units(summary['reason'])
    assert worded is not None and worded['sample'] == str(summary['samples'])
    assert 10000 < summary['samples'] < 40001
    assert set(counts(out / 'bag').values()) == {summary['samples']}  # every good sample, on every topic


def test_ctrl_c_leaves_a_valid_bag_and_exits_130_sigterm_143(tmp_path):
    for signum in (signal.SIGINT, signal.SIGTERM):
        out = tmp_path / signum.name
        proc = subprocess.Popen([*RTHS, 'sim', '-s', 'npc', '-o', str(out)], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while not (out / 'bag' / 'bag.mcap').exists() or (out / 'bag' / 'bag.mcap').stat().st_size < 2_000_000:
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        proc.send_signal(signum)
        proc.communicate(timeout=60)
        assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[signum]  # 128 + the signal
        summary = json.loads((out / 'summary.json').read_text())
        assert summary['status'] == 'interrupted' and summary['reason'] == f'stopped by {signum.name} after ' \
            f'{summary["samples"]} samples'
        assert 0 < summary['samples'] < 40001
        assert set(counts(out / 'bag').values()) == {summary['samples']}


def test_ctrl_c_on_the_rig_keeps_what_was_computed_and_ramps_home(tmp_path):
    """The rig's in-process run (the contract as declared) stops at the next exchange, writes its bag, ramps home."""
    out = tmp_path / 'rig'
    proc = subprocess.Popen([*RTHS, 'sim', '-s', 'npc', '--rig', 'stewart', '-o', str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / 'params.yaml').exists():  # written just before the run's own Ctrl-C handling starts
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.02)
    time.sleep(1.0)
    assert proc.poll() is None  # a 4 s run on the rig's twin takes several seconds
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'interrupted'
    assert summary['reason'] == f'stopped by SIGINT after {summary["samples"]} samples'
    assert 0 < summary['samples'] < 40001 and summary['exchanges'] == summary['samples']
    assert set(counts(out / 'bag').values()) == {summary['exchanges']}  # every topic, the rig's too
    assert summary['extra']['ramps']['out']['driven']['final_error_m'] < 1e-6  # the platform went home


def wait_for_line(proc: subprocess.Popen[str], start: str, lines: list[str]) -> None:
    assert proc.stderr is not None
    for line in proc.stderr:
        lines.append(line)
        if line.strip().startswith(start):
            return
    raise AssertionError(''.join(lines))


def test_a_signal_outside_a_run_exits_130_or_143(study_dir, tmp_path):
    for signum, status in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        out = tmp_path / signum.name
        proc = subprocess.Popen([*RTHS, 'plot', str(study_dir / 'npc'), str(study_dir / 'no_npc'), '-r',
                                 str(study_dir / 'reference'), '-o', str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        lines: list[str] = []
        wait_for_line(proc, str(out / 'fig5_3_disc.png'), lines)
        proc.send_signal(signum)
        _, rest = proc.communicate(timeout=60)
        assert proc.returncode == status, ''.join(lines) + rest
        assert len(list(out.glob('*.png'))) < 9


def test_paper_stops_at_a_signal_without_a_report(tmp_path):
    out = tmp_path / 'paper'
    proc = subprocess.Popen([*RTHS, 'paper', '--engine', 'inprocess', '--scenarios', 'reference,npc', '-o', str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bag = out / 'reference' / 'bag' / 'bag.mcap'
    deadline = time.monotonic() + 120
    while not bag.exists() or bag.stat().st_size < 1_000_000:
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert 'paper: stopped by SIGINT after ' in err and 'in reference; no report' in err
    assert not (out / 'npc').exists() and not (out / 'report.md').exists()
    assert json.loads((out / 'reference' / 'summary.json').read_text())['status'] == 'interrupted'


@pytest.mark.parametrize(('signum', 'said', 'status'), [
    (signal.SIGINT, 'paper: stopped by SIGINT on the platform; no report', 130),
    (signal.SIGTERM, 'terminated (SIGTERM)', 143),
])
def test_paper_stops_on_the_platform_at_a_signal_and_starts_no_other_run(tmp_path, signum, said, status):
    """The platform's runs go side by side, beside the study's: a Ctrl-C or SIGTERM to paper alone once the study's
    runs ended stops those under way, each with its bag, and no report. (A sensor with noise keeps them on the
    scalar engine, whose runs last long enough to be stopped: the compiled engine's take seconds.)"""
    out = tmp_path / 'paper'
    proc = subprocess.Popen([*RTHS, 'paper', '--engine', 'inprocess', '--scenarios', 'npc', '--set',
                             'stewart.sensor_noise_force=0.001', '-o', str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = [out / 'platform' / servo / 'npc' / 'params.yaml' for servo in ('lag', 'cascade')]
    first.append(out / 'npc' / 'summary.json')  # the study's run ended: paper waits for the platform's
    deadline = time.monotonic() + 120
    while not all(f.exists() for f in first):  # both under way, one per CPU (two here), or one after the other
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.02)
    time.sleep(1.0)
    proc.send_signal(signum)
    out_text, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert said in out_text + err
    assert not (out / 'report.md').exists()
    for servo in ('lag', 'cascade'):
        summary = json.loads((out / 'platform' / servo / 'npc' / 'summary.json').read_text())
        assert summary['status'] == 'interrupted' and set(counts(out / 'platform' / servo / 'npc' / 'bag').values()) \
            == {summary['exchanges']}


def test_rig_and_backend_are_shorthands_a_set_overrides(tmp_path):
    shown = rths('params', '--rig', 'stewart', '--backend', 'udp://127.0.0.1:7400')
    assert shown.returncode == 0, shown.stderr
    assert "      rig: 'stewart'" in shown.stdout and "      backend: 'udp://127.0.0.1:7400'" in shown.stdout
    explicit = rths('params', '--rig', 'stewart', '--set', 'run.rig=none')
    assert "      rig: 'none'" in explicit.stdout  # --set wins
    refused = rths('params', '--backend', 'tcp://nowhere')
    assert refused.returncode == 2 and 'stewart.backend' in refused.stderr


def test_a_limit_set_where_it_will_not_act_is_named_at_the_start(tmp_path):
    done = subprocess.run([*RTHS, 'sim', '-s', 'no_npc', '-o', str(tmp_path / 'a'), '--set', 'run.t_stop=0.01',
                           '--set', 'safety.force=5'], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.returncode == 0, done.stderr
    first = done.stderr.splitlines()[0]
    assert first == ('warning: safety.force = 5 will not act: the virtual chain is supervised only with '
                     "safety.chain=true (the rig's driver always is: run.rig=stewart)")
    acting = subprocess.run([*RTHS, 'sim', '-s', 'no_npc', '-o', str(tmp_path / 'b'), '--set', 'run.t_stop=0.01',
                             '--set', 'safety.force=500', '--set', 'safety.chain=true'], cwd=ROOT,
                            capture_output=True, text=True, timeout=120, check=False)
    assert acting.returncode == 0 and 'warning' not in acting.stderr, acting.stderr


@pytest.fixture
def read_only(tmp_path) -> Iterator[Path]:
    """A read-only file system of its own (a tmpfs mounted ro: as root no permission bit stops a write)."""
    folder = tmp_path / 'ro'
    folder.mkdir()
    subprocess.run(['mount', '-t', 'tmpfs', '-o', 'ro,size=1m', 'tmpfs', str(folder)], check=True)
    try:
        yield folder
    finally:
        subprocess.run(['umount', str(folder)], check=True)
        folder.rmdir()


UNWRITABLE_COMMANDS = {
    'sim': ('sim', '-s', 'npc', '--set', 'run.t_stop=0.01'),
    'run': ('run', '-s', 'npc', '--set', 'run.t_stop=0.01'),
    'paper': ('paper', '--engine', 'inprocess', '--no-platform', '--scenarios', 'npc', '--set', 'run.t_stop=0.01'),
    'sweep': ('sweep', '--grid', 'npc.g_p.x=0,800', '--set', 'run.t_stop=0.01'),
    'study': ('study', '--quick', '--set', 'run.t_stop=0.01'),
    'tune': ('tune', 'npc', '--runs', '1', '--set', 'run.t_stop=0.01'),
}


@pytest.mark.parametrize('command', UNWRITABLE_COMMANDS)
def test_an_unwritable_output_is_refused_naming_the_path_and_the_os_error(command, tmp_path, read_only):
    a_file = tmp_path / 'a_file'
    a_file.write_text('')
    cases = [(read_only / 'out', f'{read_only}: [Errno 30] Read-only file system'),
             (a_file / 'out', f'{a_file}: [Errno 20] Not a directory')]
    if command in ('sim', 'run'):
        cases.append((Path('/proc/nope'), '/proc: [Errno 2] No such file or directory'))
    for out, said in cases:
        done = rths(*UNWRITABLE_COMMANDS[command], '-o', str(out))
        assert done.returncode == 2, done.stderr
        assert f'{out}: cannot write there ({said})' in done.stderr
        assert 'Traceback' not in done.stderr
        assert not out.exists()
    assert not list(read_only.iterdir())


def test_a_stop_on_the_ramp_into_the_loop_writes_its_summary_with_the_stop_s_code(tmp_path):
    """A leg servo that rings (5 Hz, ζ 0.05) behind a start ramp of 10 ms: the supervisor holds it before t = 0."""
    out = tmp_path / 'ramp'
    done = rths('sim', '-s', 'high_damping', '--rig', 'stewart', '-o', str(out), '--set', 'run.t_stop=0.1',
                '--set', 'stewart.f_n=5', '--set', 'stewart.zeta=0.05', '--set', 'safety.ramp_time=0.01')
    assert done.returncode == 3, done.stderr  # held
    assert 'Traceback' not in done.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'held' and (summary['samples'], summary['exchanges'], summary['t_end']) == (0, 0, None)
    assert summary['reason'].startswith('safety supervisor: hold by leg_speed.')
    assert summary['reason'].endswith('(driving the ramp into the loop)')
    assert summary['extra']['safety_stop']['t'] < 0 and summary['extra']['safety_stop']['level'] == 'hold'
    refused_start = tmp_path / 'stroke'
    done = rths('sim', '-s', 'high_damping', '--rig', 'stewart', '-o', str(refused_start), '--set', 'run.t_stop=0.1',
                '--set', 'stewart.stroke=0.002')  # the first command is beyond the stroke: the rig does not start
    assert done.returncode == 1 and 'Traceback' not in done.stderr, done.stderr
    summary = json.loads((refused_start / 'summary.json').read_text())
    assert summary['status'] == 'failed' and summary['samples'] == 0
    assert summary['reason'].startswith('WorkspaceError: leg 1 would be')


def test_a_step_the_model_cannot_take_is_refused_and_one_it_may_not_resolve_is_warned_of(tmp_path):
    out = tmp_path / 'coarse'
    refused = rths('sim', '-s', 'npc', '-o', str(out), '--set', 'run.dt=4')
    assert refused.returncode == 2
    assert "run.dt = 4.0: above the stable step of forward Euler for the disc's rotation" in refused.stderr
    assert not out.exists()
    warned = tmp_path / 'n5'
    done = rths('sim', '-s', 'npc', '-o', str(warned), '--set', 'run.exchange_every=5', '--set', 'run.t_stop=0.1')
    assert done.returncode == 1
    assert done.stderr.startswith("warning: NPC's damping at its full ratio on the disc's phi")
    summary = json.loads((warned / 'summary.json').read_text())
    assert summary['status'] == 'diverged' and summary['samples'] == 422
    assert 'the step, not the physics, is the likely cause' in summary['reason']
    plain = rths('sim', '-s', 'npc', '-o', str(tmp_path / 'n2'), '--set', 'run.exchange_every=2',
                 '--set', 'run.t_stop=0.1')
    assert plain.returncode == 0 and 'warning' not in plain.stderr, plain.stderr


FINALISED = '''
import os, signal, sys
from rths_bringup import cli
signal.signal(signal.SIGTERM, cli._terminate)
sys.unraisablehook = cli._signal_ignored
class Finalised:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # the handler runs here, inside the finaliser, where Python ignores what it raises
            pass
try:
    Finalised()
    for _ in range(10 ** 7):
        pass
    print('went on')
except cli.Terminated:
    print('stopped')
'''


def test_a_signal_that_lands_in_a_finaliser_still_stops_the_command():
    """SIGTERM came in matplotlib's weakref callbacks: Python ignored the handler's exception, the plot went on."""
    done = subprocess.run([sys.executable, '-c', FINALISED], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.stdout.strip() == 'stopped', done.stdout + done.stderr
    assert 'Exception ignored' not in done.stderr
