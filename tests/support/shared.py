"""Expensive session data computed once for the whole test session, under pytest-xdist once for all its workers.

The pattern pytest-xdist's documentation gives: the first worker to take the lock computes the data into the
folder every worker of the session shares (``getbasetemp().parent``), the others wait on the lock and read it.
Without xdist the data goes to the session's own temporary folder, as before.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

DONE = '.done'
"""Written in a shared folder once its data is complete: a worker that failed part way leaves none."""


def under_xdist() -> bool:
    """This process is a pytest-xdist worker (gw0, gw1, ...)."""
    return 'PYTEST_XDIST_WORKER' in os.environ


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """``path`` (a lock file) held exclusively while the block runs: other workers wait here."""
    with path.open('a') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@contextlib.contextmanager
def shared_dir(tmp_path_factory: pytest.TempPathFactory, name: str, make: Callable[[Path], None]) -> Iterator[Path]:
    """A folder that ``make`` filled, made once per session (once for all xdist workers), for the session to read.

    Alone, the folder is the session's and removed when the block ends (whatever pytest keeps of the tests'
    own folders); under xdist it stays for the other workers, and goes with the session's base folder.
    """
    if not under_xdist():
        folder = tmp_path_factory.mktemp(name)
        try:
            make(folder)
            yield folder
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        return
    root = tmp_path_factory.getbasetemp().parent  # the session's base folder, every worker's parent
    folder = root / name
    with locked(root / f'{name}.lock'):
        if not (folder / DONE).exists():
            shutil.rmtree(folder, ignore_errors=True)  # what a worker that failed left
            folder.mkdir()
            make(folder)
            (folder / DONE).touch()
    yield folder


def once(tmp_path_factory: pytest.TempPathFactory, name: str, work: Callable[[], None]) -> None:
    """``work`` done by this process, but under xdist by one worker at a time (the others wait, then do theirs).

    For work that fills a cache on disk: a rig kernel compiled by one worker is loaded by the next from the cache
    instead of being compiled twice on the same CPUs at once.
    """
    if not under_xdist():
        work()
        return
    with locked(tmp_path_factory.getbasetemp().parent / f'{name}.lock'):
        work()
