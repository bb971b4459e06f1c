"""Validation of dotted parameters against the schema: every problem at once, with key, value and rule.

A wrong value is refused before anything runs (docs/ARCHITECTURE.md, Configuration).
"""

from __future__ import annotations

import difflib
import functools
import math
import re
import typing
from collections.abc import Mapping
from typing import Any

from rths_common.errors import ParameterError
from rths_common.params import DOFS, NS_PER_S, SCHEMA, Parameters, Spec
from rths_common.stable_step import refusals as step_refusals

BACKEND = re.compile(r'udp://[^\s:/]+:([1-9][0-9]{0,3}|[1-5][0-9]{4}|6[0-4][0-9]{3}|65[0-4][0-9]{2}|655[0-2][0-9]|6553[0-5])')
"""A Stewart-platform backend other than 'sim': a controller's datagram address."""


def _check_scalar(spec: Spec, value: object) -> tuple[Any, str | None]:
    """The value converted to the spec's type, or the reason it is refused."""
    kind = spec.kind
    if kind is bool:
        return (value, None) if isinstance(value, bool) else (value, 'must be true or false')
    if kind is str:
        if not isinstance(value, str):
            return value, 'must be a string'
        if spec.choices and value not in spec.choices:
            return value, 'must be one of ' + ', '.join(repr(c) for c in spec.choices)
        return value, None
    if isinstance(value, bool) or not isinstance(value, int | float):
        return value, f'must be a {kind.__name__}'
    if kind is int and isinstance(value, float):
        if not value.is_integer():
            return value, 'must be an integer'
        value = int(value)
    number = kind(value)
    if not math.isfinite(number):
        return value, 'must be finite'
    if spec.rule == 'positive' and not number > 0:
        return value, 'must be positive'
    if spec.rule == 'non_negative' and not number >= 0:
        return value, 'must not be negative'
    return number, None


def _check(spec: Spec, value: object) -> tuple[Any, str | None]:
    if not spec.per_dof:
        return _check_scalar(spec, value)
    if not isinstance(value, list | tuple):
        value = [value] * len(DOFS)  # a scalar sets every DoF
    if len(value) != len(DOFS):
        return value, f'must be one value or {len(DOFS)} (per DoF {", ".join(DOFS)})'
    checked = []
    for item in value:
        converted, reason = _check_scalar(spec, item)
        if reason:
            return value, f'every entry {reason}'
        checked.append(converted)
    return tuple(checked), None


def _unknown(key: str) -> str:
    near = difflib.get_close_matches(key, SCHEMA, n=3, cutoff=0.6)
    return f'{key}: unknown parameter' + (f' (did you mean {", ".join(near)}?)' if near else '')


def from_flat(values: Mapping[str, object]) -> Parameters:
    """Validate dotted keys against the schema and build `Parameters`; refuse every problem at once."""
    problems = [_unknown(key) for key in values if key not in SCHEMA]
    checked: dict[str, Any] = {}
    for key, spec in SCHEMA.items():
        if key not in values:
            problems.append(f'{key}: missing ({spec.doc})')
            continue
        converted, reason = _check(spec, values[key])
        if reason:
            problems.append(f'{key} = {values[key]!r}: {reason}')
        else:
            checked[key] = converted
    problems.extend(_cross_checks(checked))
    if problems:
        raise ParameterError(problems)
    sections: dict[str, dict[str, Any]] = {}
    for key, value in checked.items():
        section, name = key.split('.', 1)
        sections.setdefault(section, {})[name.replace('.', '_')] = value  # compensation.model.f_n: model_f_n
    hints = _section_types()
    return Parameters(**{name: hints[name](**kw) for name, kw in sections.items()})


@functools.cache
def _section_types() -> dict[str, Any]:
    """Each section's dataclass by its name in `Parameters` (resolving the annotations takes longer than a check)."""
    return typing.get_type_hints(Parameters)


def _cross_checks(v: Mapping[str, Any]) -> list[str]:
    """Rules that involve more than one key."""
    problems: list[str] = []
    backend = v.get('stewart.backend')
    if backend is not None and backend != 'sim' and not BACKEND.fullmatch(backend):
        problems.append(f'stewart.backend = {backend!r}: must be \'sim\' or udp://HOST:PORT (a port 1-65535)')
    problems += _physical_pairs(v)
    problems += _compensation_bounds(v)
    if 'run.dt' not in v or 'run.t_stop' not in v:
        return problems  # already refused on their own
    if v.keys() >= STEP_KEYS:
        problems += step_refusals(v)  # the step the model needs (rths_common.stable_step)
    dt, t_stop = v['run.dt'], v['run.t_stop']
    dt_ns = dt * NS_PER_S
    if abs(dt_ns - round(dt_ns)) > 1e-6 * dt_ns:
        problems.append(f'run.dt = {dt!r}: must be a whole number of nanoseconds (stamps are integer ns)')
    if 'stewart.move_period' in v:
        moves = v['stewart.move_period'] / dt
        if abs(moves - round(moves)) > 1e-9 * moves or round(moves) < 1:
            problems.append(f"stewart.move_period = {v['stewart.move_period']!r}: must be a whole multiple of run.dt = "
                            f'{dt!r} (a move holds its setpoints for whole samples)')
        elif v['stewart.move_period'] * NS_PER_S > 2**32 - 1:
            problems.append(f"stewart.move_period = {v['stewart.move_period']!r}: must be below 4.29 s (a move's span "
                            'is a uint32 of ns in the rig protocol)')
    steps = t_stop / dt
    if abs(steps - round(steps)) > 1e-9 * steps:
        problems.append(f'run.t_stop = {t_stop!r}: must be a whole multiple of run.dt = {dt!r} (t_stop/dt = {steps!r})')
    elif 'run.exchange_every' in v and round(steps) % v['run.exchange_every']:
        n = v['run.exchange_every']
        problems.append(f'run.exchange_every = {n!r}: must divide the {round(steps)} steps of t_stop/dt '
                        f'(the run ends on an exchange)')
    return problems


def _compensation_bounds(v: Mapping[str, Any]) -> list[str]:
    """The compensator's bounds at the exchange period (docs/MODEL.md §14): its low-pass and its window, where used."""
    problems: list[str] = []
    order = v.get('compensation.lead.order')
    if order is not None and not 1 <= order <= 3:
        problems.append(f'compensation.lead.order = {order!r}: must be 1, 2 or 3')
    low, high = v.get('compensation.ats.a0_min'), v.get('compensation.ats.a0_max')
    if low is not None and high is not None and not low < high:
        problems.append(f'compensation.ats.a0_min = {low!r}: must be below compensation.ats.a0_max = {high!r}')
    method = v.get('compensation.method')
    if 'run.dt' not in v or 'run.exchange_every' not in v or method not in ('inverse', 'ats'):
        return problems
    t_x = v['run.dt'] * v['run.exchange_every']
    f_max = 1.0 / (2.0 * math.pi * t_x)
    bandwidth = v.get('compensation.bandwidth')
    if bandwidth is not None and any(f > f_max for f in bandwidth):
        problems.append(f'compensation.bandwidth = {list(bandwidth)!r}: must not exceed 1/(2π·T_x) = {f_max:.6g} Hz '
                        f'at T_x = {t_x!r} s (forward Euler of the low-pass; the bound passes it unfiltered)')
    window = v.get('compensation.ats.window')
    if method == 'ats' and window is not None and not window > t_x:
        problems.append(f'compensation.ats.window = {window!r}: must exceed T_x = {t_x!r} s '
                        '(λ = 1 − T_x/T_w in (0, 1))')
    return problems


STEP_KEYS = frozenset({'run.dt', 'run.t_stop', 'run.exchange_every', 'run.rig', 'num.m', 'num.r', 'num.k_p', 'num.k_d',
                       'exp.m', 'exp.k_p_per', 'exp.k_d_per', 'exp.k_p_par', 'exp.k_d_par', 'exp.l_0', 'transfer.mode',
                       'transfer.f_n', 'transfer.zeta', 'npc.enabled', 'npc.t_lp', 'npc.t_d'})
"""What `rths_common.stable_step.refusals` reads: checked only where every one of them passed on its own."""


def _physical_pairs(v: Mapping[str, Any]) -> list[str]:
    """Pairs of values no plant has: static friction below sliding, an interface point off the beam, a bad start.

    The disc starting beyond the divergence bound diverges at its first sample.
    """
    problems: list[str] = []
    if 'contact.mu_st' in v and 'contact.mu_sl' in v and v['contact.mu_st'] < v['contact.mu_sl']:
        problems.append(f"contact.mu_st = {v['contact.mu_st']!r}: must not be below contact.mu_sl = "
                        f"{v['contact.mu_sl']!r} (static friction is at least the sliding friction)")
    if 'exp.a' in v and 'exp.l' in v and abs(v['exp.a']) > v['exp.l'] / 2:
        problems.append(f"exp.a = {v['exp.a']!r}: must be within ±exp.l/2 = ±{v['exp.l'] / 2!r} (the interface "
                        'point is on the beam, between its contact points)')
    if 'run.state_bound' in v:
        bound = v['run.state_bound']
        for key in ('num.x_0', 'num.y_0', 'num.phi_0'):
            if key in v and not abs(v[key]) < bound:
                problems.append(f'{key} = {v[key]!r}: must be within ±run.state_bound = ±{bound!r} (a run starting '
                                'beyond the divergence bound diverges at its first sample)')
    return problems
