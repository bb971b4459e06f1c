"""Worker processes that end with the command that started them, however it ended.

A pool's workers (`concurrent.futures.ProcessPoolExecutor`) outlive a parent killed by SIGKILL, which no
handler sees: an idle one waits on its queue for ever, a busy one (a sweep's run, the compensation
section) goes on using the CPU. Each worker watches its parent instead and ends once it is gone (its
parent is then init or a subreaper). PR_SET_PDEATHSIG would not do: it fires when the *thread* that
started the worker ends, and a pool starts its workers from whichever thread submits.
"""

from __future__ import annotations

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


__all__ = ['PARENT_POLL_S', 'end_with_parent']
