"""A run's time series out of its bag: CSV files and a MATLAB .mat file (`rths export`).

The study's community works in MATLAB and Simulink. Every topic of the bag becomes one table:
the stamp in integer nanoseconds, the time in seconds, each double of the message in SI units
under its message field's name, and for a pose also φ, the planar angle about z (docs/MODEL.md
§1). The doubles are the bag's own: CSV writes them with 17 significant digits, which read back
bit for bit, and the .mat file stores them as they are. The run's parameters go alongside
(params.yaml copied, and in the .mat file as a struct).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from rths_analysis.bag import read_raw
from rths_analysis.errors import BagError
from rths_analysis.rundata import planar_angles, run_folder
from rths_common import cdr
from rths_common.topics import CLOCK, POSE, VECTOR, WRENCH

Format = Literal['csv', 'mat']
FORMATS: tuple[Format, ...] = ('csv', 'mat')
FIELDS: dict[str, tuple[str, ...]] = {
    POSE: ('position_x', 'position_y', 'position_z', 'orientation_x', 'orientation_y', 'orientation_z',
           'orientation_w'),
    WRENCH: ('force_x', 'force_y', 'force_z', 'torque_x', 'torque_y', 'torque_z'),
    VECTOR: ('x', 'y', 'z'),
}
"""The doubles of each message type, in message order, as MATLAB-safe names."""
PARAMS_FILE = 'params.yaml'


class Series:
    """One topic's table: column names and a 2-D array of doubles (the stamp in ns apart, as integers)."""

    __slots__ = ('columns', 'stamps_ns', 'topic', 'values')

    def __init__(self, topic: str, stamps_ns: npt.NDArray[np.int64], columns: tuple[str, ...],
                 values: npt.NDArray[np.float64]) -> None:
        self.topic, self.stamps_ns, self.columns, self.values = topic, stamps_ns, columns, values

    @property
    def name(self) -> str:
        """A MATLAB identifier for the topic: /rths/ip/command → ip_command (the namespace dropped)."""
        parts = [p for p in self.topic.split('/') if p]
        if len(parts) > 1:
            parts = parts[1:]
        name = '_'.join(parts).replace('-', '_')
        return name if name[:1].isalpha() else f't_{name}'


def series_of(path: Path) -> tuple[list[Series], list[str]]:
    """Every topic of a run's bag as a table, and the topics left out (types without doubles to export)."""
    raws, types, truncated = read_raw(path, (), None)
    out: list[Series] = []
    skipped: list[str] = []
    for topic in sorted(raws):
        msgtype = types[topic]
        messages = raws[topic]
        if msgtype == CLOCK:
            stamps = np.array([cdr.stamp_of(m) for m in messages], dtype=np.int64)
            out.append(Series(topic, stamps, ('t',), stamps.astype(np.float64)[:, None] * 1e-9))
            continue
        if msgtype not in FIELDS or msgtype not in cdr.DOUBLES:
            skipped.append(f'{topic} ({msgtype})')
            continue
        stamps, values = cdr.decode_many(messages, cdr.DOUBLES[msgtype])
        columns: tuple[str, ...] = ('t', *FIELDS[msgtype])
        table = np.column_stack([stamps.astype(np.float64) * 1e-9, values]) if len(stamps) else np.zeros(
            (0, len(columns)))
        if msgtype == POSE:
            phi = planar_angles(values[:, 5], values[:, 6])
            table = np.column_stack([table, phi]) if len(stamps) else np.zeros((0, len(columns) + 1))
            columns = (*columns, 'phi')
        out.append(Series(topic, stamps, columns, table))
    if truncated:
        skipped.append(f'(the bag ends early: {truncated})')
    return out, skipped


def export(path: Path, out: Path, fmt: Format) -> list[Path]:
    """Write the run's tables under ``out`` as CSV files or one .mat file; the files written."""
    series, _ = series_of(path)
    if not series:
        raise BagError(f'{path}: the bag has no topic to export')
    out.mkdir(parents=True, exist_ok=True)
    _, run = run_folder(path)
    params = run / PARAMS_FILE if run is not None and (run / PARAMS_FILE).is_file() else None
    written: list[Path] = []
    if params is not None:
        shutil.copyfile(params, out / PARAMS_FILE)
        written.append(out / PARAMS_FILE)
    if fmt == 'csv':
        for s in series:
            target = out / f'{s.name}.csv'
            _write_csv(target, s)
            written.append(target)
    else:
        target = out / 'run.mat'
        _write_mat(target, series, _parameters(params))
        written.append(target)
    return written


def _write_csv(target: Path, s: Series) -> None:
    header = ','.join(('stamp_ns', *s.columns))
    with target.open('w', encoding='utf-8') as stream:
        stream.write(header + '\n')
        for stamp, row in zip(s.stamps_ns.tolist(), s.values.tolist(), strict=True):
            stream.write(','.join((str(stamp), *(repr(float(v)) for v in row))) + '\n')


def _write_mat(target: Path, series: list[Series], params: Mapping[str, object]) -> None:
    from scipy.io import savemat  # noqa: PLC0415 - only export needs scipy.io

    content: dict[str, object] = {}
    for s in series:
        table: dict[str, object] = {'topic': s.topic, 'stamp_ns': s.stamps_ns.reshape(-1, 1)}
        for i, column in enumerate(s.columns):
            table[column] = np.ascontiguousarray(s.values[:, i]).reshape(-1, 1)
        content[s.name] = table
    if params:
        content['params'] = params
    savemat(target, content, do_compression=True, oned_as='column')


def _parameters(path: Path | None) -> dict[str, object]:
    """The run's resolved parameters as nested structs (sections of the schema), lists as row vectors."""
    if path is None:
        return {}
    from rths_common.paramfiles import load  # noqa: PLC0415 - only with a params.yaml

    out: dict[str, dict[str, object]] = {}
    for dotted, value in load([path]).flat().items():
        section, key = dotted.split('.', 1)
        out.setdefault(section, {})[key] = np.array(value, dtype=np.float64) if isinstance(value, list) else value
    return dict(out)
