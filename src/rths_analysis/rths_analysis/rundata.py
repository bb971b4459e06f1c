"""A run read back from its bag, as arrays over the samples, for analysis and figures.

Any rosbag2 bag with the loop's topics reads (MCAP or sqlite3, written by this
project or not): a run folder, a rosbag2 folder, or a bare .mcap file. Samples are
aligned by their header stamps; a bag whose topics end at different samples (an
aborted run, a truncated file) is cut to the samples every topic has, and says so.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rths_analysis.bag import read_topics
from rths_analysis.elementwise import by_libm
from rths_analysis.errors import BagError
from rths_common import topics as t
from rths_common.errors import ParameterError
from rths_common.paramfiles import load
from rths_common.params import Parameters
from rths_common.topics import DEFAULT_NAMESPACE

Array = npt.NDArray[np.float64]
NEEDED = (t.IP_COMMAND, t.IP_ACTUAL, t.WRENCH_MEASURED, t.WRENCH_FEEDBACK, t.NUM_STATE, t.EXP_STATE,
          t.CONTACT_HEEL, t.CONTACT_TOE)
OPTIONAL = (t.NPC_DAMPING, t.NPC_RATIO, t.IP_COMPENSATED)


def planar_angles(q_z: Array, q_w: Array) -> Array:
    """φ = 2·atan2(q_z, q_w) per sample (docs/MODEL.md §1), by libm's atan2 as the nodes and the engines compute it.

    Not numpy's arctan2 (`rths_analysis.elementwise`): on an AMD EPYC with AVX-512 it differed from libm's in
    15 312 of 200 000 random quaternions, so a run's angles read back would depend on the machine that reads them.
    """
    return 2.0 * by_libm(math.atan2, q_z, q_w)


def planar_pose(fields: Array) -> Array:
    """(x, y, φ) rows of Pose doubles, φ = 2·atan2(q_z, q_w) (`planar_angles`)."""
    return np.column_stack([fields[:, 0], fields[:, 1], planar_angles(fields[:, 5], fields[:, 6])])


def planar_wrench(fields: Array) -> Array:
    """(f_x, f_y, m_z) rows of Wrench doubles."""
    return fields[:, [0, 1, 5]]


@dataclass
class RunData:
    """The signals of one run; every array has one row per sample."""

    name: str
    t: Array
    q_ip: Array
    q_ip_actual: Array
    f_measured: Array
    f_npc: Array
    disc: Array
    beam: Array
    heel: Array
    toe: Array
    damping: Array | None
    power_ratio: Array | None
    params: Parameters | None
    summary: dict[str, object] | None
    truncated: str | None
    window: tuple[float, float] | None = None
    """The cut (s, first and last sample kept) if only part of the run is taken (`cut`)."""
    params_note: str | None = None
    """Why a params.yaml beside the bag was not taken (it does not validate), if so."""
    compensated: Array | None = None
    """The command c the actuator got (ip/compensated, docs/MODEL.md §14), in a compensated run."""

    @property
    def dt(self) -> float:
        """Sample spacing (s): from the stamps, so T_x = N·ΔT at an exchange period N > 1 (docs/MODEL.md §12)."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    def cut(self, since: float | None = None, until: float | None = None) -> RunData:
        """The samples with since <= t <= until (s of simulated time); refused if fewer than two remain."""
        if since is None and until is None:
            return self
        keep = np.ones(len(self.t), dtype=bool)
        if since is not None:
            keep &= self.t >= since - 1e-12
        if until is not None:
            keep &= self.t <= until + 1e-12
        if np.count_nonzero(keep) < 2:
            raise BagError(f'{self.name}: fewer than two samples between {since} s and {until} s '
                           f'(the run has {self.t[0]:.4f}-{self.t[-1]:.4f} s)')
        arrays = {f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        first, last = float(self.t[keep][0]), float(self.t[keep][-1])
        return dataclasses.replace(self, **arrays, window=(first, last))

    @property
    def npc_enabled(self) -> bool:
        """Whether NPC acted in this run (from its parameters, else from a non-zero damping force)."""
        if self.params is not None:
            return self.params.npc.enabled
        return self.damping is not None and bool(np.any(self.damping != 0.0))


def run_folder(path: Path) -> tuple[Path, Path | None]:
    """The bag (a folder or a bare .mcap file) and the run folder holding params.yaml and summary.json, if any."""
    if path.is_file():
        folder = path.parent
        if (folder / 'params.yaml').is_file() or (folder / 'summary.json').is_file():
            return path, folder
        if (folder / 'metadata.yaml').is_file() and ((folder.parent / 'params.yaml').is_file()
                                                       or (folder.parent / 'summary.json').is_file()):
            return path, folder.parent
        return path, None
    if (path / 'bag').is_dir():
        return path, path
    if (path.parent / 'params.yaml').is_file() or (path.parent / 'summary.json').is_file():
        return path, path.parent
    return path, None


def _name(path: Path, run: Path | None) -> str:
    """The run folder's name, else the bag folder's, else a bare file's stem."""
    return run.name if run is not None else path.stem if path.is_file() else path.name


def _load_params(run: Path | None) -> tuple[Parameters | None, str | None]:
    """The run's parameters, or why there are none (a params.yaml this version refuses, e.g. an older one's)."""
    if run is None or not (run / 'params.yaml').is_file():
        return None, None
    path = run / 'params.yaml'
    try:
        return load([path]), None
    except ParameterError as err:
        return None, f'{path} is not read ({"; ".join(err.problems[:3])})'


def load_run(path: Path, namespace: str = DEFAULT_NAMESPACE, name: str | None = None) -> RunData:
    """A run folder (bag/, params.yaml, summary.json), a rosbag2 bag folder or a bare .mcap file."""
    path = Path(path)
    _, run = run_folder(path)
    names = {topic.name: topic.resolve(namespace) for topic in NEEDED + OPTIONAL}
    data, cut = read_topics(path, [names[topic.name] for topic in NEEDED],
                            [names[topic.name] for topic in OPTIONAL])
    lengths = {topic: len(stamps) for topic, (stamps, _) in data.items()}
    n = min(lengths.values())
    if n < 2:
        raise BagError(f'{path}: fewer than two samples on {min(lengths, key=lengths.__getitem__)}')
    reference = data[names[t.IP_COMMAND.name]][0][:n]
    for topic, (stamps, _) in data.items():
        if not np.array_equal(stamps[:n], reference):
            first = int(np.argmax(stamps[:n] != reference))
            raise BagError(f'{path}: {topic} is not aligned with {names[t.IP_COMMAND.name]} '
                           f'(sample {first}: stamp {stamps[first]} ns against {reference[first]} ns)')
    truncated = cut
    if len(set(lengths.values())) > 1:
        ends = ', '.join(f'{k}: {v}' for k, v in sorted(lengths.items()))
        truncated = ((f'{cut}; ' if cut else '') + f'topics end at different samples ({ends}); '
                     f'analysed up to sample {n - 1} (t = {reference[n - 1] * 1e-9:.4f} s), where every topic has data')
    summary = None
    if run is not None and (run / 'summary.json').is_file():
        summary = json.loads((run / 'summary.json').read_text(encoding='utf-8'))
        if truncated is None and summary.get('status') not in (None, 'finished'):
            truncated = f'the run ended {summary.get("status")}: {summary.get("reason")}'

    def values(topic: t.Topic) -> Array | None:
        entry = data.get(names[topic.name])
        return None if entry is None else entry[1][:n]

    def pose(topic: t.Topic) -> Array:
        return planar_pose(values(topic))  # type: ignore[arg-type]

    def wrench(topic: t.Topic) -> Array:
        return planar_wrench(values(topic))  # type: ignore[arg-type]

    damping, ratio, compensated = values(t.NPC_DAMPING), values(t.NPC_RATIO), values(t.IP_COMPENSATED)
    params, params_note = _load_params(run)
    return RunData(
        name=name or _name(path, run), t=reference.astype(np.float64) * 1e-9,
        q_ip=pose(t.IP_COMMAND), q_ip_actual=pose(t.IP_ACTUAL), f_measured=wrench(t.WRENCH_MEASURED),
        f_npc=wrench(t.WRENCH_FEEDBACK), disc=pose(t.NUM_STATE), beam=pose(t.EXP_STATE),
        heel=wrench(t.CONTACT_HEEL)[:, :2], toe=wrench(t.CONTACT_TOE)[:, :2],
        damping=None if damping is None else planar_wrench(damping), power_ratio=ratio,
        params=params, summary=summary, truncated=truncated, params_note=params_note,
        compensated=None if compensated is None else planar_pose(compensated))
