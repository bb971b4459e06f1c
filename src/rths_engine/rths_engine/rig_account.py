"""The rig block of the scalar engine given the compiled rig engine's run: its end, its supervisor's account.

`rths_bringup.runs_fast` writes a platform run's folder from the kernel's rows, the scalar engine's
blocks built beside them for their start and their report. `take_run` gives the rig block
(`rths_stewart.rig.StewartRig`) what the kernel's exchanges left: the last setpoints and measured
legs, the legs' servo state (the ramp home after the loop starts from it, driven by the block as
the scalar engine drives it), the supervisor's checks, warnings, peaks and first warnings
(`rths_safety.account`, the kernel's `ACCOUNT_AT`), and the stop, held or aborted as the block
does. What it gives is what the scalar engine's block holds after the same run, field by field
(tests/rths_bringup/test_runs_fast.py).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.typing as npt

from rths_common.topics import RIG_LEGS_COMMANDED, RIG_LEGS_MEASURED
from rths_engine.errors import FastEngineError
from rths_engine.fast_rig import FastRigRun
from rths_engine.kernel_rig import ACCOUNT_AT, RIG_CHECKED, SERVO_AT
from rths_safety.account import ACCOUNT_SLOTS, FIRST_WARNING, FIRST_WARNING_AT, PEAK, PEAK_AT, WARNINGS
from rths_safety.supervisor import Level, Supervisor, Verdict
from rths_stewart.backends.base import Measurement
from rths_stewart.backends.sim import SimBackend
from rths_stewart.legs import CascadeLegs, LagLegs
from rths_stewart.rig import StewartRig

Array = npt.NDArray[np.float64]


def take_run(rig: StewartRig, fast: FastRigRun) -> None:
    """The rig block after ``fast``'s exchanges (it ran the first two itself): its end, its account, its stop."""
    if fast.out is None or not isinstance(rig.backend, SimBackend):
        raise FastEngineError('the compiled rig engine\'s run has no end state for the rig block (a sim backend\'s)')
    exchanges = fast.signals.shape[1]
    rig.setpoints = _last(fast, RIG_LEGS_COMMANDED[0].name, RIG_LEGS_COMMANDED[1].name)
    rig.measurement = _measured(rig, _last(fast, RIG_LEGS_MEASURED[0].name, RIG_LEGS_MEASURED[1].name))
    rig._given = exchanges  # where the ramp home of a finished run starts
    _servo(rig.backend, fast.out)
    if rig.supervisor.enabled:
        checks = 2 * exchanges - 1  # each measurement, each command but the last exchange's (its own stop's)
        if fast.stopped_by is not None and fast.stopped_by.limit in rig.supervisor.command_limits()[0]:
            checks += 1  # a command that stops was checked
        _account(rig.supervisor, fast.out, checks, fast.stopped_by, fast.exchange_every, fast.dt)
    if fast.stopped_by is not None:  # as the block's stop: a hold holds, an abort turns the drives off
        if fast.stopped_by.level >= Level.ABORT:
            rig.close()
        else:
            rig.hold()


def _last(fast: FastRigRun, first: str, second: str) -> tuple[float, ...]:
    """Six legs' values of the last exchange, from their two topics."""
    return (*(float(v) for v in fast.topic(first)[-1]), *(float(v) for v in fast.topic(second)[-1]))


def _measured(rig: StewartRig, legs: tuple[float, ...]) -> Measurement:
    """The block's measurement with the last exchange's legs: what its ramp home starts from."""
    return replace(rig.measurement, legs=legs)


def _servo(backend: SimBackend, out: Array) -> None:
    """The virtual rig's leg servos in the state the kernel's last exchange found them."""
    servo = backend.twin.platform.legs
    s = [float(v) for v in out[SERVO_AT:SERVO_AT + 30]]
    if isinstance(servo, CascadeLegs):
        servo.state = tuple((s[5 * i], s[5 * i + 1], s[5 * i + 2], s[5 * i + 3], s[5 * i + 4]) for i in range(6))
    elif isinstance(servo, LagLegs):
        servo.lengths, servo.rates = (s[0], s[1], s[2], s[3], s[4], s[5]), (s[6], s[7], s[8], s[9], s[10], s[11])
    else:
        raise FastEngineError(f'the compiled rig engine keeps a lag or a cascade servo, not a {type(servo).__name__}')


def _account(supervisor: Supervisor, out: Array, checks: int, stop: Verdict | None, n: int, dt: float) -> None:
    """The supervisor's account (`Supervisor.report`) from the kernel's: per limit, then the totals and the stop.

    The kernel keeps the rig's limits in `Supervisor.rig_limits`' order, then the command's; the
    supervisor's own list (`_all`) has the command's first and the lateness last (never checked on
    the rig's sim backend).
    """
    limits = supervisor._all()  # the limits' own records, as `Supervisor.check` keeps them
    ordered = (*limits[3:3 + RIG_CHECKED], *limits[:3])
    names = (*supervisor.rig_limits()[0], *supervisor.command_limits()[0])
    if tuple(limit.name for limit in ordered) != names:
        raise FastEngineError(f'the supervisor\'s limits are not in the kernel\'s order: {names}')
    account = out[ACCOUNT_AT:].reshape(-1, ACCOUNT_SLOTS)
    for limit, slots in zip(ordered, account, strict=True):
        at = int(slots[PEAK_AT])
        limit.peak, limit.peak_sample, limit.peak_t = ((float(slots[PEAK]), at * n, at * n * dt) if at >= 0
                                                        else (-np.inf, -1, np.nan))
        limit.warnings = int(slots[WARNINGS])
        first = int(slots[FIRST_WARNING_AT])
        limit.first_warning = (Verdict(Level.WARN, limit.name, float(slots[FIRST_WARNING]), limit.warn, first * n,
                                       first * n * dt) if first >= 0 else None)
    supervisor.checks = checks
    supervisor.warnings = sum(limit.warnings for limit in ordered)
    supervisor.worst = stop.level if stop is not None else Level.WARN if supervisor.warnings else Level.OK
    supervisor.acted = [stop] if stop is not None else []


__all__ = ['take_run']
