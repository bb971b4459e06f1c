"""The fast engine on the Stewart platform's loop (``run.rig = stewart``, sim backend): `simulate_rig`.

`rths_engine.kernel_rig` runs the loop; this module builds its constants and its start from the
blocks' own classes (the driver, the sim backend's virtual rig, the supervisor's limits), as
`StewartRig` builds them, and gives the run as `Simulation` gives it: one row per exchange with
the value of every topic but /clock, and how it ended (a divergence, the supervisor's stop, a
refusal). With a compensator (``compensation.method``, docs/MODEL.md §14) the kernel runs
`rths_comp.compensation`'s functions on the planar command, as the driver's `Compensator` does;
ILC's correction is read as `rths_engine.fast.simulate` reads it. The ramps into and out of the
loop (docs/SAFETY.md) move the legs outside it and are not run: the loop's values do not depend
on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt
from numba.core.dispatcher import Dispatcher

from rths_common.errors import DivergedError, RthsError, SafetyStopError
from rths_common.params import Parameters
from rths_common.planar import through_pose_codec
from rths_common.step import loop_of
from rths_common.topics import CLOCK, CONTACT_HEEL, CONTACT_TOE, IP_COMPENSATED
from rths_engine.compiled import compiled
from rths_engine.engine import ROW_TOPICS
from rths_engine.errors import FastEngineError
from rths_engine.fast import COMPENSATED, RECORD, FastRun, constants, feedforward_of, simulate
from rths_engine.kernel_rig import (
    ACCOUNT_AT,
    COMPLETED,
    DIVERGED,
    OUT_SIZE,
    REFUSED_STROKE,
    STOPPED,
    RigConstants,
    RigModels,
    RigRun,
    RigStart,
    run_rig_kernel,
)
from rths_num.interface import interface_pose
from rths_safety.account import ACCOUNT_SLOTS, FIRST_WARNING, FIRST_WARNING_AT, PEAK, PEAK_AT
from rths_safety.supervisor import LegLimits, Level, Supervisor, Verdict
from rths_stewart.backends.sim import SimBackend
from rths_stewart.errors import ForwardKinematicsError
from rths_stewart.kinematics import stroke_error
from rths_stewart.legs import CascadeLegs, LagLegs, cascade_gains, legs_lag_constants
from rths_stewart.rig import FRESH_EVERY, Driver

Array = npt.NDArray[np.float64]
NO_LEGS = ((0.0,) * 6, (0.0,) * 6)
NO_CASCADE = ((0.0,) * 5,) * 6


def rig_topics(params: Parameters) -> tuple[tuple[str, int], ...]:
    """Each topic of a row and its number of values, in the contract's order (/clock has none)."""
    return tuple((t.name, 2 if t.name in (CONTACT_HEEL.name, CONTACT_TOE.name) else 3)
                 for block in loop_of(params) for t in block.gives if t.msgtype != CLOCK)


@cache
def rig_kernel() -> Dispatcher:
    """`run_rig_kernel` compiled, its physics functions with it; on disk under the digest of all of them.

    Its callees stay functions of their own (LLVM inlines what pays): the tree numba's own inlining
    would make of the rig's loop takes minutes to compile.
    """
    return compiled(run_rig_kernel, cache=True, inline=False)


def _floats(values: object) -> tuple[float, ...]:
    return tuple(float(v) for v in values)  # type: ignore[attr-defined]


def rig_setup(params: Parameters) -> tuple[RigRun, RigModels, RigConstants, RigStart, Supervisor]:
    """The kernel's constants and start, from the blocks' classes as `StewartRig` builds them (no ramps)."""
    model = constants(params)[1]  # the Cartesian models' constants: the rig's loop shares num's, exp's, npc's, comp's
    exc_k, disc_k, spec_k, npc_k, comp_k = model[0], model[1], model[2], model[4], model[5]
    r, p, num = params.run, params.stewart, params.num
    q_0 = through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r))  # q_IP(0) as the rig reads it
    driver = Driver(params, q_0)
    kinematics, mount, chain = driver.kinematics, driver.mount, driver.chain
    limits = LegLimits.of_rig(p, kinematics.geometry.home_lengths)
    supervisor = Supervisor(params.safety, params.realtime, q_0, limits)
    setpoints = driver.solution.lengths
    backend = SimBackend(params)
    driver.take_tare(backend.configure(setpoints))
    m = backend.activate()
    twin = backend.twin
    if not twin.ideal_sensor:
        raise FastEngineError('the fast engine runs the rig with an ideal sensor only (stewart.sensor_* all 0): '
                              'its noise is Python\'s random.gauss; run the scalar engine (rths sim)')
    platform, exp = twin.platform, twin.exp
    legs = platform.legs
    cascade = isinstance(legs, CascadeLegs)
    lag_legs = (legs.lengths, legs.rates) if isinstance(legs, LagLegs) else NO_LEGS
    a, b = kinematics.joints
    _, rig_warns, rig_holds, rig_hards = supervisor.rig_limits()
    _, command_warns, command_holds, command_hards = supervisor.command_limits()
    run: RigRun = (r.dt, r.dt_exchange, r.state_bound, r.exchange_every, r.steps, r.exchange_ns, params.npc.enabled,
                   params.safety.enabled, cascade, FRESH_EVERY, params.compensation.method != 'none', p.delay)
    rig: RigConstants = (a, b, kinematics.tol, kinematics.iterations, kinematics.cond_max, kinematics.lows,
                         kinematics.highs, mount.world_of_base[0], mount.d_ip, mount.offset_t, mount.base_of_world[0],
                         mount.offset, chain.d_s_ip, chain.weight, driver.tare.offset, legs_lag_constants(p),
                         cascade_gains(p), _floats(limits.home), q_0, (rig_warns, rig_holds, rig_hards),
                         (command_warns, command_holds, command_hards))
    beam, heel, toe, ts, ds = exp.beam, exp.heel, exp.toe, platform.solution, driver.solution
    start: RigStart = (
        (num.x_0, num.y_0, num.phi_0, 0.0, 0.0, 0.0), (beam.x, beam.y, beam.phi, beam.vx, beam.vy, beam.vphi),
        (heel.in_contact, heel.sticking, heel.x_0, toe.in_contact, toe.sticking, toe.x_0), exp.accelerations,
        twin.f_ip, exp.f_heel, exp.f_toe, twin.loads, _floats(platform.setpoints), lag_legs,
        legs.state if isinstance(legs, CascadeLegs) else NO_CASCADE,
        (ts.pose, ts.jacobian, ts.inverse, ts.condition, ts.iterations), platform.jac, platform.last_twist,
        (ds.pose, ds.jacobian, ds.inverse, ds.condition, ds.iterations), driver.before, _floats(setpoints),
        _floats(m.legs), _floats(m.sensor), m.t_ns)
    return run, (exc_k, disc_k, spec_k, npc_k, comp_k), rig, start, supervisor



@dataclass(frozen=True)
class FastRigRun:
    """A platform run's rows at the exchange instants and how it ended, as `Simulation` gives them."""

    signals: Array
    """Shape (values per row, exchanges): each value of `topics`, in their order, contiguous."""
    topics: tuple[tuple[str, int], ...]
    """Each topic of a row and its number of values."""
    divergence: int | None
    """The first sample whose state is beyond the bound (the run stopped before it), or None."""
    safety_stop: SafetyStopError | None
    """The supervisor's hold or abort: its sample is the run's last."""
    refusal: RthsError | None
    """A leg commanded beyond its stroke, or a kinematics fault: the exchanges before it are the run."""
    exchange_every: int
    dt: float
    out: Array | None = None
    """The kernel's ``out`` (`rths_engine.kernel_rig.OUT_SIZE`): the legs' servo state where the run ended and,
    supervised, the supervisor's account (`rths_engine.rig_account` gives them to the scalar engine's blocks)."""
    stopped_by: Verdict | None = None
    """The supervisor's verdict that stopped the run (`safety_stop`'s)."""

    @property
    def rows(self) -> Array:
        """One row per exchange instant, every value of `topics` flat (as `Simulation`'s rows, flattened)."""
        rows: Array = self.signals.T
        return rows

    def topic(self, name: str) -> Array:
        """One topic's values, shape (exchanges, its number of values)."""
        at = 0
        for topic, width in self.topics:
            if topic == name:
                block: Array = self.signals[at:at + width].T
                return block
            at += width
        raise KeyError(f'{name!r} is not a topic of the rig\'s loop (those are {[t for t, _ in self.topics]})')


def as_fast_run(run: FastRigRun) -> FastRun:
    """The rig's run as the Cartesian loop's record (`rths_engine.fast.RECORD`: the rig gives each of its topics).

    A compensated run's record has `COMPENSATED` after it, as the Cartesian loop's.
    """
    compensated = any(name == IP_COMPENSATED.name for name, _ in run.topics)
    topics = (*ROW_TOPICS, IP_COMPENSATED.name) if compensated else ROW_TOPICS
    signals = np.array([signal for name in topics for signal in run.topic(name).T], dtype=np.float64)
    stop = run.safety_stop or run.refusal
    return FastRun(np.ascontiguousarray(signals), run.divergence, run.exchange_every, run.dt,
                   RECORD + COMPENSATED if compensated else RECORD, None if stop is None else str(stop))


def simulate_loop(params: Parameters) -> FastRun:
    """A run on the fast engine of the loop the parameters name: the rig's (``run.rig=stewart``) or the Cartesian."""
    return as_fast_run(simulate_rig(params)) if params.run.rig == 'stewart' else simulate(params)


def simulate_rig(params: Parameters) -> FastRigRun:
    """One run of the rig's loop with the fast engine (``run.rig = stewart``, ``stewart.backend = sim``)."""
    if params.run.rig != 'stewart' or params.stewart.backend != 'sim':
        raise FastEngineError(f'the fast engine runs the rig on its sim backend only (run.rig = {params.run.rig!r}, '
                              f'stewart.backend = {params.stewart.backend!r})')
    topics = rig_topics(params)
    width = sum(w for _, w in topics)
    try:
        run, models, rig, start, supervisor = rig_setup(params)
    except DivergedError:  # the beam beyond the bound at its start
        return FastRigRun(np.empty((width, 0)), topics, 0, None, None, params.run.exchange_every, params.run.dt)
    signals = np.empty((width, params.run.exchanges), dtype=np.float64)
    out = np.empty(OUT_SIZE, dtype=np.float64)
    out[:] = 0.0
    account = out[ACCOUNT_AT:].reshape(-1, ACCOUNT_SLOTS)  # each limit's slots, before its first check
    account[:, PEAK], account[:, PEAK_AT], account[:, FIRST_WARNING], account[:, FIRST_WARNING_AT] = \
        -np.inf, -1.0, np.nan, -1.0
    late = np.empty((params.stewart.delay + 1, 6), dtype=np.float64)
    late[:] = start[8]  # the setpoints the legs rest at: what the servo gets until the first is delay samples old
    written, outcome, sample, detail = rig_kernel()(run, models, rig, start, signals, out, feedforward_of(params),
                                                    late)
    stop: SafetyStopError | None = None
    refusal: RthsError | None = None
    verdict: Verdict | None = None
    if outcome == STOPPED:
        verdict = _verdict(supervisor, int(out[0]), detail, float(out[1]), sample, params.run.dt)
        stop = verdict.error()
    elif outcome == REFUSED_STROKE:
        k = rig[5][detail - 1], rig[6][detail - 1]
        err = stroke_error(detail, float(out[1]), k[0], k[1])
        q_ip = (float(out[2]), float(out[3]), float(out[4]))
        err.args = (f'{err} (the command q_IP = {q_ip} of exchange {written - 1}, t = {sample * params.run.dt:.4f} s; '
                    'the platform holds)',)
        refusal = err
    elif outcome not in (COMPLETED, DIVERGED):
        refusal = ForwardKinematicsError(f'the fast engine\'s kinematics failed at sample {sample} (outcome {outcome}, '
                                         f'{detail}); the scalar engine (rths sim) names the leg and the pose', leg=0)
    return FastRigRun(np.ascontiguousarray(signals[:, :written]), topics, sample if outcome == DIVERGED else None,
                      stop, refusal, params.run.exchange_every, params.run.dt, out, verdict)


def _verdict(supervisor: Supervisor, level: int, index: int, value: float, sample: int, dt: float) -> Verdict:
    """The supervisor's verdict of the stop the kernel found: limit ``index`` of the rig's (24 on: the command's)."""
    names, _, holds, hards = supervisor.rig_limits() if index < 24 else supervisor.command_limits()
    i = index if index < 24 else index - 24
    bound = hards[i] if level == Level.ABORT else holds[i]
    return Verdict(Level(level), names[i], value, bound, sample, sample * dt)
