"""The Fast DDS shared-memory files a test's own processes used, and whether they left any behind.

The machine is shared: other tests and runs make and leave files of their own in /dev/shm. A
participant's segment (``fastrtps_<id>``, with its ``_el`` lock) is its own, and so are the
ports of its domain (``fastrtps_port<N>``, N = 7400 + 250·domain + …); the ports Fast DDS
numbers from 7000 on are drawn by every participant of the machine, whatever its domain, one
after the other, and so belong to no test.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
import time
from pathlib import Path

from rths_bringup.shm import SHM, in_use

PORT = re.compile(r'(?:sem\.)?fastrtps_port(\d+)(?:_el|_mutex)?$')
PORT_BASE, DOMAIN_GAIN = 7400, 250
"""Fast DDS's port mapping: a domain's ports are PORT_BASE + DOMAIN_GAIN·domain + 0 … DOMAIN_GAIN − 1."""


def shm_files() -> set[str]:
    """The Fast DDS shared-memory files in /dev/shm now."""
    return {p.name for p in SHM.iterdir() if 'fastrtps' in p.name}


class ShmWatch:
    """The Fast DDS files that this process' descendants map or hold, and their domains, looked at while a test runs.

    A participant keeps its files for its whole life, far longer than the look's period. The files of the test
    process' own participants (a test that starts rclpy in-process) are not its descendants' to answer for: they
    belong to the test process, which lives on (the session's ``rths clean-shm`` sees to them).
    """

    PERIOD_S = 0.1

    def __init__(self) -> None:
        self.used: set[str] = set()
        self.domains: set[int] = set()
        self.own: set[str] = set()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def __enter__(self) -> ShmWatch:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._done.set()
        self._thread.join()
        self._look()

    def _watch(self) -> None:
        while not self._done.is_set():
            self._look()
            self._done.wait(self.PERIOD_S)

    def _look(self) -> None:
        self.own |= own_participants_files(os.getpid())
        for pid in descendants(os.getpid()):
            used = {name for name in shm_used_by(pid) if 'fastrtps' in name}
            if used:
                self.used |= used
                self.domains |= domain_of(pid)

    def ours(self, name: str) -> bool:
        """A participant's segment, or a port of a domain the test's processes used."""
        port = PORT.match(name)
        return port is None or any(0 <= int(port[1]) - PORT_BASE - DOMAIN_GAIN * d < DOMAIN_GAIN
                                   for d in self.domains)

    def left(self, wait_s: float = 10.0) -> set[str]:
        """The test's files still in /dev/shm that no live process uses, once ``wait_s`` s allowed their removal.

        A port's semaphore (``sem.<port>_mutex``) is opened only for a moment at a time: it is in use
        as long as its port is there.
        """
        deadline = time.monotonic() + wait_s
        while True:
            there = shm_files()
            left = {name for name in (self.used - self.own) & there if self.ours(name)}
            if left:
                left -= in_use()
                left = {n for n in left if not (n.startswith('sem.') and n[4:].removesuffix('_mutex') in there)}
            if not left or time.monotonic() > deadline:
                return left
            time.sleep(0.2)


def descendants(pid: int) -> list[int]:
    """The live processes below ``pid`` (children, theirs, ...)."""
    children: dict[int, list[int]] = {}
    for proc in Path('/proc').iterdir():
        if proc.name.isdigit():
            with contextlib.suppress(OSError, ValueError, IndexError):
                parent = int((proc / 'stat').read_text().rsplit(')', 1)[1].split()[1])
                children.setdefault(parent, []).append(int(proc.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def domain_of(pid: int) -> set[int]:
    """The ROS_DOMAIN_ID of a process' environment (0 where unset), or nothing once it has ended."""
    with contextlib.suppress(OSError, ValueError):
        environ = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
        values = [v.split(b'=', 1)[1] for v in environ if v.startswith(b'ROS_DOMAIN_ID=')]
        return {int(values[0]) if values and values[0] else 0}
    return set()


def own_participants_files(pid: int) -> set[str]:
    """The files of a process' own Fast DDS participants: each segment and port whose ``_el`` lock it holds open
    (a participant holds its own for its life), with that lock and the port's semaphore; not the other
    participants' segments it merely maps to read them."""
    names: set[str] = set()
    with contextlib.suppress(OSError):
        for fd in Path(f'/proc/{pid}/fd').iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(fd).removeprefix('/dev/shm/')
                if 'fastrtps' in target and target.endswith('_el'):
                    name = target.removesuffix('_el')
                    names |= {name, target, f'sem.{name}_mutex'}
    return names


def shm_used_by(pid: int) -> set[str]:
    """The /dev/shm files a process maps or holds open (none once it has ended)."""
    names: set[str] = set()
    with contextlib.suppress(OSError):
        for line in Path(f'/proc/{pid}/maps').read_text().splitlines():
            if '/dev/shm/' in line:
                names.add(line.rsplit('/dev/shm/', 1)[1].split(' ')[0])
    with contextlib.suppress(OSError):
        for fd in Path(f'/proc/{pid}/fd').iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(fd)
                if target.startswith('/dev/shm/'):
                    names.add(target.removeprefix('/dev/shm/'))
    return names
