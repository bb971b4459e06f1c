"""A pool's workers end with the command that started them, even one killed by SIGKILL (rths_common.parent)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PARENT = textwrap.dedent('''
    import multiprocessing, os, subprocess, sys, time
    from concurrent.futures import ProcessPoolExecutor
    from rths_common.parent import end_with_parent

    def apart():
        os.setpgid(0, 0)
        end_with_parent(group=True)

    def busy(seconds):  # a worker at work (a run), with a process of its own in its group (its sweep's worker)
        child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
        print(os.getpid(), child.pid, flush=True)
        time.sleep(seconds)

    def pid():
        return os.getpid()

    if __name__ == '__main__':
        spawn = multiprocessing.get_context('spawn')
        idle = ProcessPoolExecutor(1, mp_context=spawn, initializer=end_with_parent)
        print(idle.submit(pid).result(), flush=True)  # then idle, waiting on its queue
        grouped = ProcessPoolExecutor(1, mp_context=spawn, initializer=apart)
        grouped.submit(busy, 600)
        time.sleep(600)
''')


def alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def test_idle_and_busy_workers_and_their_group_end_when_their_parent_is_killed(tmp_path: Path) -> None:
    script = tmp_path / 'parent.py'
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        idle = int(parent.stdout.readline())
        busy, grandchild = (int(p) for p in parent.stdout.readline().split())
        workers = (idle, busy, grandchild)
        assert all(alive(p) for p in workers)
        time.sleep(1.0)
        assert all(alive(p) for p in workers)  # the parent is there: nothing ends
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 60  # a look every 0.5 s: slow only beside CPU-bound processes
        while any(alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in workers if alive(p)]
    finally:
        parent.kill()
        parent.wait(timeout=30)
        for p in (locals().get('workers') or ()):
            if alive(p):
                os.kill(p, signal.SIGKILL)


@pytest.mark.parametrize('group', [False, True])
def test_a_watched_process_goes_on_while_its_parent_lives(group: bool) -> None:
    code = ('import os, time\nfrom rths_common.parent import end_with_parent\n'
            f'{"os.setpgid(0, 0)" if group else ""}\nend_with_parent(group={group})\ntime.sleep(2.0)\nprint("done")')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0 and done.stdout == 'done\n', done.stderr


STUCK = textwrap.dedent('''
    import multiprocessing, os, subprocess, sys, time
    from concurrent.futures import ProcessPoolExecutor
    from rths_common.parent import end_children

    def apart():
        os.setpgid(0, 0)

    def stuck_on_its_way_out():  # its work done, a process of its own still running: its exit would wait for it
        child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
        print(child.pid, flush=True)
        import atexit
        atexit.register(child.wait)
        return os.getpid()

    def quick():
        return os.getpid()

    if __name__ == '__main__':
        spawn = multiprocessing.get_context('spawn')
        stuck = ProcessPoolExecutor(1, mp_context=spawn, initializer=apart)
        ending = ProcessPoolExecutor(1, mp_context=spawn)
        print(stuck.submit(stuck_on_its_way_out).result(), ending.submit(quick).result(), flush=True)
        stuck.shutdown(wait=False)
        ending.shutdown(wait=False)
        print(end_children(3.0), flush=True)
''')


def test_a_worker_stuck_on_its_way_out_is_killed_with_its_group_and_the_command_exits(tmp_path: Path) -> None:
    """`end_children`: the worker whose exit waits on its own process is killed with it, one that ends is left."""
    script = tmp_path / 'stuck.py'
    script.write_text(STUCK)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False)
    grandchild_line, pids, killed = done.stdout.splitlines()
    stuck, _ = (int(p) for p in pids.split())
    assert done.returncode == 0, done.stderr
    assert killed == f"['SpawnProcess-1 (pid {stuck})']"  # the one that ended is not named
    grandchild = int(grandchild_line)
    deadline = time.monotonic() + 30
    while alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive(grandchild)  # its group with it
