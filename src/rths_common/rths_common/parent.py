"""Worker processes that end with the command that started them, however it ended.

A pool's workers (`concurrent.futures.ProcessPoolExecutor`) outlive a parent killed by SIGKILL, which no
handler sees: an idle one waits on its queue for ever, a busy one (a sweep's run, the compensation
section) goes on using the CPU. Each worker watches its parent instead and ends once it is gone (its
parent is then init or a subreaper). PR_SET_PDEATHSIG would not do: it fires when the *thread* that
started the worker ends, and a pool starts its workers from whichever thread submits.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time

PARENT_POLL_S = 0.5
"""How often a worker looks whether its parent is still there (s): a getppid call, nothing the work notices."""


def end_with_parent(group: bool = False) -> None:
    """From now on this process ends (SIGKILL) soon after its parent has; with ``group`` its whole process group.

    ``group`` is for a worker that leads a group of its own with the processes it started.
    """
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        if group:
            os.killpg(os.getpgrp(), signal.SIGKILL)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name='parent watch', daemon=True).start()


def end_children(grace_s: float) -> list[str]:
    """Wait up to ``grace_s`` for this process' worker processes to end, then kill those left (with their groups).

    For a command whose pools are shut down and whose work is done: a worker stuck on its way out (its own
    pool's processes, an exit handler) would otherwise keep the command from exiting, because the
    interpreter joins every pool's processes at exit. Returns each killed worker's name and pid.
    """
    deadline = time.monotonic() + grace_s
    killed = []
    for child in multiprocessing.active_children():
        child.join(max(0.0, deadline - time.monotonic()))
        if child.is_alive() and child.pid is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                if os.getpgid(child.pid) == child.pid:  # it leads a group of its own, with what it started
                    os.killpg(child.pid, signal.SIGKILL)
                else:
                    os.kill(child.pid, signal.SIGKILL)
            child.join(1.0)
            killed.append(f'{child.name} (pid {child.pid})')
    return killed


__all__ = ['PARENT_POLL_S', 'end_children', 'end_with_parent']
