"""Shared fixtures: the study's parameters and, once per session, the study's runs with their bags."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from rths_analysis.rundata import RunData, load_run
from rths_bringup.runs import create_run_dir, simulate
from rths_common.params import Parameters
from tests.support import STUDY, scenario
from tests.support.schedule import arrange, load_durations
from tests.support.shared import once, shared_dir, under_xdist
from tests.support.shm import ShmWatch


def pytest_configure(config: pytest.Config) -> None:
    """SIGINT reaches the processes the tests start, however the suite was started.

    A shell starts a background command (`./run test &` without job control) with SIGINT ignored, and a
    child inherits an ignored signal, never a handler: the tests that interrupt a run would find it deaf.
    """
    del config
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist: the longest work first, the heaviest files spread over the workers (tests/support/schedule.py)."""
    del config
    if under_xdist():
        arrange(items, load_durations())


@pytest.fixture
def paper() -> Parameters:
    return scenario(None)


def _simulate_study(root: Path) -> None:
    for name in STUDY:
        out = root / name
        create_run_dir(out, overwrite=False)
        summary = simulate(scenario(name), out, scenario=name, storage='mcap', parameter_files=[], overrides=[])
        assert summary.finished, summary.reason


@pytest.fixture(scope='session')
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The five runs of docs/MODEL.md §10, each a complete run folder written by the in-process engine.

    Some 70 MB of bags, made once for the session (under xdist once for all its workers: `shared_dir`).
    """
    with shared_dir(tmp_path_factory, 'study', _simulate_study) as root:
        yield root


@pytest.fixture(scope='session')
def study(study_dir: Path) -> dict[str, RunData]:
    """The five runs, read back from their bags."""
    return {name: load_run(study_dir / name) for name in STUDY}


@pytest.fixture
def clean_machine() -> Iterator[None]:
    """After the test: no Fast DDS shared-memory file its processes used is left (they are gone, their files with
    them); the files of other tests and runs on the shared machine are theirs to answer for."""
    with ShmWatch() as watch:
        yield
    left = watch.left()
    assert not left, f'left in /dev/shm: {left}'


def _compile_rig_kernel() -> None:
    from rths_engine.fast_rig import simulate_rig
    simulate_rig(scenario('npc', 'run.rig=stewart', 'run.t_stop=0.001'))


@pytest.fixture(scope='session')
def rig_kernel_compiled(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The rig's numba kernel compiled (2-2.5 min the first time) or loaded from its disk cache, before the tests
    that run it: under xdist by one worker at a time, so that two never compile it at once on the same CPUs."""
    once(tmp_path_factory, 'rig_kernel', _compile_rig_kernel)
