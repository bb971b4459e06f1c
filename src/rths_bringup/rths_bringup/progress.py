"""Progress of long work on the terminal: simulated time, samples and real-time factor."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn

console = Console(stderr=True)
"""Progress and messages: on stderr, so that stdout carries only results."""
results = Console()
"""Results (tables): on stdout."""


@contextmanager
def sample_progress(label: str, samples: int, dt: float) -> Iterator[ProgressLine]:
    """A progress line for a run of ``samples`` samples of ``dt`` seconds."""
    with Progress(TextColumn('[bold]{task.description}'), BarColumn(), TaskProgressColumn(),
                  TextColumn('{task.fields[status]}'), TimeElapsedColumn(), console=console,
                  transient=False) as progress:
        task = progress.add_task(label, total=samples, status='')
        yield ProgressLine(progress, task, samples, dt)


class ProgressLine:
    """Updates one progress line."""

    def __init__(self, progress: Progress, task: object, samples: int, dt: float) -> None:
        self._progress, self._task, self._samples, self._dt = progress, task, samples, dt

    def __call__(self, done: int, total: int, wall: float, note: str = '') -> None:
        """Report ``done`` of ``total`` samples after ``wall`` seconds, or what follows the run (``note``)."""
        simulated = max(done - 1, 0) * self._dt
        rtf = simulated / wall if wall > 0 else 0.0
        status = note or f't = {simulated:6.3f} s  {done:>6}/{total} samples  {rtf:5.2f}x real time'
        self._progress.update(self._task, completed=done, status=status)  # type: ignore[arg-type]
