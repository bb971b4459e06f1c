"""What a sweep runs: --grid and --perturb parsed, every cell resolved and validated before anything runs.

A key is a parameter of the schema (rths_common.params.SCHEMA), or a per-DoF parameter with its
DoF appended (``npc.g_p.y``) to vary one DoF and keep the others. Grid values are a comma list
(``100,200,400``), an inclusive range ``start:stop:step``, or ``lin(a,b,n)`` / ``log(a,b,n)`` (n
values, evenly or geometrically spaced). A Monte Carlo entry is ``normal(mean,sd)`` or
``uniform(low,high)``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rths_common import from_flat
from rths_common.errors import ParameterError
from rths_common.paramfiles import merge_overrides, parse_value, with_overrides
from rths_common.params import DOFS, SCHEMA, Parameters
from rths_study.errors import SweepSpecError

MAX_CELLS = 100_000
"""A larger product is refused (a typo in a range, most likely)."""
_CALL = re.compile(r'^\s*(\w+)\s*\((.*)\)\s*$')


@dataclass(frozen=True)
class Axis:
    """One --grid entry: a key and its values (as text, parsed as YAML like --set)."""

    key: str
    values: tuple[str, ...]


@dataclass(frozen=True)
class Distribution:
    """One --perturb entry: a key and its distribution."""

    key: str
    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, count: int) -> list[float] | list[int]:
        """``count`` draws, in order."""
        if self.kind == 'integers':
            return [int(v) for v in rng.integers(int(self.a), int(self.b), count, endpoint=True)]
        if self.kind == 'normal':
            return [float(v) for v in rng.normal(self.a, self.b, count)]
        return [float(v) for v in rng.uniform(self.a, self.b, count)]


@dataclass(frozen=True)
class Cell:
    """One run of a sweep: its overrides (key → value text) and the parameters they resolve to."""

    index: int
    overrides: tuple[tuple[str, str], ...]
    params: Parameters = field(compare=False, repr=False)

    @property
    def ident(self) -> str:
        """A stable name for the cell: the hash of its overrides (a rerun finds it again)."""
        return hashlib.sha256(json.dumps(self.overrides).encode()).hexdigest()[:16]

    @functools.cached_property
    def flat(self) -> dict[str, Any]:
        """``params.flat()``, once per cell: the sweep's process reads it for the reference key and the tables."""
        return self.params.flat()

    def resolved(self) -> dict[str, object]:
        """Each varied parameter's full resolved value (a per-DoF key as its triple)."""
        values = (self.flat[split_key(k)[0]] for k, _ in self.overrides)
        return {split_key(k)[0]: list(v) if isinstance(v, list) else v
                for (k, _), v in zip(self.overrides, values, strict=True)}


def split_key(key: str) -> tuple[str, int | None]:
    """(schema key, DoF index or None) of ``key`` or ``key.dof``."""
    if key in SCHEMA:
        return key, None
    head, _, dof = key.rpartition('.')
    if head in SCHEMA and SCHEMA[head].per_dof and dof in DOFS:
        return head, DOFS.index(dof)
    return key, None


def check_key(key: str, option: str, base: Parameters) -> list[str]:
    """Problems with a sweep key: unknown (in the schema's own words, suggestions included), or a DoF of a scalar."""
    name, _ = split_key(key)
    if name in SCHEMA:
        return []
    head, _, last = key.rpartition('.')
    if head in SCHEMA and last in DOFS:
        return [f'{option} {key}: {head} is not per DoF']
    try:
        with_overrides(base, **{key: '0'})
    except ParameterError as err:
        return [f'{option} {p}' for p in err.problems if p.startswith(f'{key}:')] or [f'{option} {err.problems[0]}']
    return [f'{option} {key}: unknown parameter']  # pragma: no cover - replace refuses an unknown key


def _numbers(text: str, option: str, what: str, count: int) -> tuple[list[float], str | None]:
    parts = [p.strip() for p in text.split(',')]
    if len(parts) != count:
        return [], f'{option} {what}: expected {count} numbers, got {text!r}'
    try:
        values = [float(p) for p in parts]
    except ValueError:
        return [], f'{option} {what}: not numbers: {text!r}'
    if not all(math.isfinite(v) for v in values):
        return [], f'{option} {what}: every number must be finite'
    return values, None


def _format(value: float) -> str:
    """A range's value as text, rounded to 12 significant digits (no 200.00000000000003 from a log spacing)."""
    rounded = float(f'{float(value):.12g}')
    return repr(int(rounded)) if rounded.is_integer() and abs(rounded) < 1e16 else repr(rounded)


def parse_grid(text: str, base: Parameters) -> tuple[Axis | None, list[str]]:
    """One --grid KEY=VALUES into an axis, or the problems with it."""
    key, sep, values = text.partition('=')
    key, values = key.strip(), values.strip()
    if not sep or not key or not values:
        return None, [f'--grid {text!r}: expected KEY=v1,v2,... or KEY=start:stop:step or KEY=lin(a,b,n)']
    problems = check_key(key, '--grid', base)
    call = _CALL.match(values)
    out: list[str]
    if call:
        kind, args = call.group(1), call.group(2)
        if kind not in ('lin', 'log'):
            return None, [*problems, f'--grid {key}={values}: unknown range {kind!r} (lin(a,b,n) or log(a,b,n))']
        numbers, problem = _numbers(args, '--grid', f'{key}={values}', 3)
        if problem:
            return None, [*problems, problem]
        a, b, n = numbers
        if not n.is_integer() or n < 1:
            return None, [*problems, f'--grid {key}={values}: n must be a whole number of values, at least 1']
        if kind == 'log' and (a <= 0 or b <= 0):
            return None, [*problems, f'--grid {key}={values}: log needs positive ends']
        space = np.geomspace(a, b, int(n)) if kind == 'log' else np.linspace(a, b, int(n))
        out = [_format(v) for v in space]
    elif ':' in values and '[' not in values:
        numbers, problem = _numbers(values.replace(':', ','), '--grid', f'{key}={values}', 3)
        if problem:
            return None, [*problems, problem]
        start, stop, step = numbers
        if step == 0 or (stop - start) / step < 0:
            return None, [*problems, f'--grid {key}={values}: the step must go from start towards stop']
        count = math.floor((stop - start) / step + 1e-9) + 1
        if count > MAX_CELLS:
            return None, [*problems, f'--grid {key}={values}: {count} values, more than {MAX_CELLS}']
        out = [_format(start + i * step) for i in range(count)]
    else:
        out = _split_list(values)
        if not out or any(not v for v in out):
            return None, [*problems, f'--grid {key}={values}: an empty value']
    return (Axis(key, tuple(out)) if not problems else None), problems


def _split_list(values: str) -> list[str]:
    """Comma-separated values; a bracketed per-DoF list ([1,2,3]) stays one value."""
    out, depth, current = [], 0, ''
    for char in values:
        depth += (char == '[') - (char == ']')
        if char == ',' and depth == 0:
            out.append(current.strip())
            current = ''
        else:
            current += char
    out.append(current.strip())
    return out


def parse_perturb(text: str, base: Parameters) -> tuple[Distribution | None, list[str]]:
    """One --perturb KEY=normal(m,s)|uniform(a,b)|integers(a,b), or the problems with it."""
    expected = 'normal(mean,sd), uniform(low,high) or integers(low,high)'
    key, sep, value = text.partition('=')
    key, value = key.strip(), value.strip()
    if not sep or not key:
        return None, [f'--perturb {text!r}: expected KEY={expected}']
    problems = check_key(key, '--perturb', base)
    name, _ = split_key(key)
    call = _CALL.match(value)
    if not call or call.group(1) not in ('normal', 'uniform', 'integers'):
        return None, [*problems, f'--perturb {key}={value}: expected {expected}']
    kind = call.group(1)
    if not problems and SCHEMA[name].kind not in ((int, float) if kind == 'integers' else (float,)):
        fits = ' (integers(low,high) draws whole numbers)' if SCHEMA[name].kind is int else ''
        problems.append(f'--perturb {key}: a {SCHEMA[name].kind.__name__} parameter cannot be perturbed by '
                        f'{kind}{fits}')
    numbers, problem = _numbers(call.group(2), '--perturb', f'{key}={value}', 2)
    if problem:
        return None, [*problems, problem]
    a, b = numbers
    if kind == 'normal' and b < 0:
        problems.append(f'--perturb {key}={value}: the standard deviation must not be negative')
    if kind == 'uniform' and not a < b:
        problems.append(f'--perturb {key}={value}: uniform(low,high) needs low < high')
    if kind == 'integers' and not (a.is_integer() and b.is_integer() and a <= b):
        problems.append(f'--perturb {key}={value}: integers(low,high) needs whole numbers, low <= high')
    return (Distribution(key, kind, a, b) if not problems else None), problems


@functools.lru_cache(maxsize=4096)
def _parsed(text: str) -> object:
    """`parse_value` of a grid's value, once per text (a value of an axis recurs in every cell of the others)."""
    return parse_value(text)


def _value(text: str) -> object:
    """`_parsed`, a list as a copy of its own (a caller changes one DoF)."""
    value = _parsed(text)
    return list(value) if isinstance(value, list) else value


def _apply(base: Parameters, overrides: tuple[tuple[str, str], ...],
           flat: dict[str, Any] | None = None) -> Parameters:
    """``base`` with the overrides, a per-DoF key changing only its DoF; ParameterError if refused.

    ``with_overrides(base, **changes)``, the base's flat parameters (``flat``: a plan's, once) and each
    value's parse shared by the cells.
    """
    flat = base.flat() if flat is None else flat
    changes: dict[str, str] = {}
    for key, value in overrides:
        name, dof = split_key(key)
        if dof is None:
            changes[name] = value
            continue
        current = _value(changes[name]) if name in changes else list(flat[name])
        current = current if isinstance(current, list) else [current] * len(DOFS)
        current[dof] = _value(value)
        changes[name] = json.dumps(current)
    return from_flat(merge_overrides(flat, ((name, _value(text)) for name, text in changes.items())))


@dataclass(frozen=True)
class Plan:
    """Every cell of a sweep, in order, and what produced them."""

    base: Parameters
    axes: tuple[Axis, ...]
    perturb: tuple[Distribution, ...]
    seed: int
    runs: int
    cells: tuple[Cell, ...]

    def describe(self) -> dict[str, object]:
        """The sweep's definition, as its folder records it (a rerun must match it)."""
        return {'grid': {a.key: list(a.values) for a in self.axes},
                'perturb': {d.key: f'{d.kind}({d.a!r},{d.b!r})' for d in self.perturb},
                'seed': self.seed, 'runs': self.runs, 'base': self.base.flat()}


def plan(base: Parameters, grids: list[str], perturbs: list[str], seed: int = 0, runs: int = 1) -> Plan:
    """Parse and validate every entry, build every cell; refuse everything wrong at once, before any run."""
    problems: list[str] = []
    axes: list[Axis] = []
    dists: list[Distribution] = []
    for text in grids:
        axis, found = parse_grid(text, base)
        problems += found
        if axis:
            axes.append(axis)
    for text in perturbs:
        dist, found = parse_perturb(text, base)
        problems += found
        if dist:
            dists.append(dist)
    keys = [a.key for a in axes] + [d.key for d in dists]
    problems += [f'{k}: given more than once' for k in sorted({k for k in keys if keys.count(k) > 1})]
    if runs < 1:
        problems.append(f'--runs {runs}: must be at least 1')
    if not dists and runs != 1:
        problems.append(f'--runs {runs}: only a Monte Carlo (--perturb) has several runs per cell')
    if problems:
        raise SweepSpecError(problems)
    size = math.prod(len(a.values) for a in axes) * runs
    if size > MAX_CELLS:
        raise SweepSpecError([f'{size} runs, more than {MAX_CELLS}'])
    rng = np.random.default_rng(seed)
    draws = {d.key: d.sample(rng, runs) for d in dists}
    cells: list[Cell] = []
    refused: dict[str, str] = {}
    base_flat = base.flat()
    for combo in itertools.product(*(a.values for a in axes)):
        for r in range(runs):
            overrides = tuple(zip((a.key for a in axes), combo, strict=True)) + tuple(
                (d.key, repr(draws[d.key][r])) for d in dists)
            try:
                cells.append(Cell(len(cells), overrides, _apply(base, overrides, base_flat)))
            except ParameterError as err:
                for problem in err.problems:
                    refused.setdefault(problem, ', '.join(f'{k}={v}' for k, v in overrides))
    if refused:
        raise SweepSpecError([f'{problem} (in the run {where})' for problem, where in refused.items()])
    return Plan(base, tuple(axes), tuple(dists), seed, runs, tuple(cells))


def derived(p: Plan, derive: Callable[[Parameters], dict[str, str]]) -> Plan:
    """``p`` with each cell's overrides extended by ``derive`` of its parameters (values that follow from them).

    The derived values join the cell's overrides, so its id and its row say them; a cell they make
    invalid is refused as `plan` refuses one.
    """
    cells: list[Cell] = []
    refused: dict[str, str] = {}
    base_flat = p.base.flat()
    for cell in p.cells:
        overrides = cell.overrides + tuple(derive(cell.params).items())
        try:
            cells.append(Cell(cell.index, overrides, _apply(p.base, overrides, base_flat)))
        except ParameterError as err:
            for problem in err.problems:
                refused.setdefault(problem, ', '.join(f'{k}={v}' for k, v in overrides))
    if refused:
        raise SweepSpecError([f'{problem} (in the run {where})' for problem, where in refused.items()])
    return dataclasses.replace(p, cells=tuple(cells))
