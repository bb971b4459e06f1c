"""The Stewart-platform driver's model: the block 'rig' of the step contract (docs/MODEL.md §13, §12).

It stands for the transfer system and the experimental twin together. Per exchange j it turns
the rig's measurement at t_j into q'_IP (FK of the measured legs, through the inverse mount)
and F_m (the tared sensor wrench, S → IP → W), then writes the setpoints of q_IP(t_j) (mount,
IK, stroke check) and reads the rig at t_{j+1}. The hardware is behind `RigBackend`: `sim` in
process, or `udp` to a controller (rig_emulator or a real one); the driver computes the same
either way, so runs with either backend are equal sample for sample.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

from rths_common import activity
from rths_common.errors import DivergedError
from rths_common.params import Parameters
from rths_common.planar import Pose2
from rths_common.realtime import LatenessStats
from rths_common.step import RIG_GIVES, Inputs, Values, named
from rths_common.topics import IP_COMMAND, IP_COMPENSATED
from rths_comp.compensator import Compensator
from rths_safety.inert import at_start
from rths_safety.ramps import leg_ramp
from rths_safety.supervisor import LegLimits, Level, Supervisor, Verdict
from rths_stewart.backends.base import RigBackend
from rths_stewart.backends.sim import SimBackend
from rths_stewart.backends.udp import UdpBackend, parse_address
from rths_stewart.driver import FRESH_EVERY, Driver
from rths_stewart.driver_compiled import CompiledDriver, driver_of
from rths_stewart.errors import ControllerSilentError, ControllerTooSlowError, KinematicsError
from rths_stewart.measured import leg_speeds, measurement_age
from rths_stewart.protocol import Kind, terms_of
from rths_stewart.ramp_drive import drive_ramp

LIFECYCLE = (Kind.CONFIGURE, Kind.ACTIVATE, Kind.HOLD, Kind.DEACTIVATE)


def backend_of(params: Parameters) -> RigBackend:
    """The backend ``stewart.backend`` names: 'sim', or 'udp://HOST:PORT' with the reply timeout."""
    name = params.stewart.backend
    if name == 'sim':
        return SimBackend(params)
    try:
        host, port = parse_address(name)
    except ValueError as err:
        raise ValueError(f"stewart.backend = {name!r}: must be 'sim' or udp://HOST:PORT") from err
    p = params.stewart
    timeouts = {Kind.MOVE: p.move_timeout, **dict.fromkeys(LIFECYCLE, p.lifecycle_timeout)}
    return UdpBackend(host, port, p.reply_timeout, p.connect_timeout, timeouts, terms_of(params))


def too_slow(params: Parameters, backend: RigBackend) -> str | None:
    """Why a real-time loop cannot keep pace with this controller (its moves' median reply beyond T_x), or None.

    Judged on the ramp into the loop's round trips, before the controller is configured: a
    loop whose every exchange waits longer than its period for the rig is late at every exchange.
    """
    if not params.realtime.enabled or not isinstance(backend, UdpBackend):
        return None
    moves = backend.round_trips[Kind.MOVE]
    if moves.count < 3:
        return None
    median_ns, t_x_ns = moves.quantile(0.5), params.run.exchange_ns
    if median_ns <= t_x_ns:
        return None
    n = math.ceil(median_ns / params.run.dt_ns)
    return (f'the rig controller answers in {median_ns * 1e-6:.3g} ms (the median of the {moves.count} moves into '
            f'the loop), longer than the exchange period T_x = {t_x_ns * 1e-6:.3g} ms a real-time loop must '
            f'sustain: refused before configure (run.exchange_every >= {n}, or realtime.enabled=false, would run)')


class StewartRig:
    """The block 'rig': start with q_IP(0), give q'_IP, F_m, the specimen's diagnostics and the rig's, per exchange.

    With the supervisor on, the legs are first ramped from home to those of q_IP(0) through the
    backend (default: `backend_of` the parameters; `rths_stewart.ramp_drive`); the backend is
    then configured at rest there and tared, and activated (``activate=False``: the driver's lifecycle
    does it, `activate`); `end`, after the last exchange or a
    stop, ramps the legs home (not after an abort) and turns the drives off. The safety supervisor
    (docs/SAFETY.md) checks each measurement (the executed pose, the interface wrench, the legs'
    lengths, speeds and forces) and each command before it is sent: a hold holds the platform at
    its last setpoints, an abort (a hard bound, a kinematics fault, a backend's) turns the drives
    off, and either is raised (`SafetyStopError`, or the fault's own error) in the exchange's
    advance, after its samples went out. A command beyond the stroke holds and raises
    `WorkspaceError` naming the leg. With a compensator (docs/MODEL.md §14) the block takes q_IP(t_j)
    before it gives, and the planar command it sends (and checks) is the compensated c(t_j), given too.
    """

    __slots__ = ('backend', 'driver', 'measurement', 'setpoints', 'supervisor', '_verdict', '_legs_before',
                 '_exchange_ns', '_exchange_s', '_n', '_dt', '_start', '_params', 'ages', '_t_m_before',
                 '_limits', 'ramps', '_given', 'compensator', '_command', 'give', 'step', 'activated', 'legs',
                 '_objects_why')

    def __init__(self, params: Parameters, start: Inputs, backend: RigBackend | None = None, *,
                 activate: bool = True) -> None:
        q_ip_0: Pose2 = start[IP_COMMAND.name]
        self.driver, self._objects_why = driver_of(params, q_ip_0)
        geometry = self.driver.kinematics.geometry
        self._limits = LegLimits.of_rig(params.stewart, geometry.home_lengths)
        self.supervisor = Supervisor(params.safety, params.realtime, q_ip_0, self._limits)
        self._params = params
        self._verdict: Verdict | None = None
        run = params.run
        self._exchange_ns, self._exchange_s, self._n, self._dt = run.exchange_ns, run.dt_exchange, \
            run.exchange_every, run.dt
        self.ages = LatenessStats(self._exchange_ns)
        """Per exchange given, the age t_j − t_m (ns) of its measurement (`RIG_MEASUREMENT`); late: over one T_x."""
        self.backend = backend if backend is not None else backend_of(params)
        self.setpoints = self.driver.solution.lengths
        self._start = {'legs': list(self.setpoints), 'condition': self.driver.solution.condition,
                       'stroke_margin': self.driver.kinematics.stroke_margin(self.setpoints)}
        self.ramps: dict[str, dict[str, object] | None] | None = None
        """The ramps in and out as driven (None with the supervisor off: no ramp is run)."""
        if params.safety.enabled:
            ramp = leg_ramp(params, self._limits, geometry.home_lengths, self.setpoints)
            try:
                self.ramps = {'in': drive_ramp(params, self._limits, self.backend, ramp, -ramp.duration, True,
                                               progress=activity.tell), 'out': None}
                slow = too_slow(params, self.backend)
                if slow is not None:  # the legs are at rest at the start: back home before the drives go off
                    back = leg_ramp(params, self._limits, self.setpoints, geometry.home_lengths)
                    drive_ramp(params, self._limits, self.backend, back, 0.0, False, progress=activity.tell)
                    raise ControllerTooSlowError(slow)
            except Exception:
                with contextlib.suppress(Exception):  # the ramp's own fault is the one to report
                    self.backend.deactivate()
                raise
        self.driver.take_tare(self.backend.configure(self.setpoints))
        self.legs: tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None
        """The last exchange given and its legs' lengths (m), speeds (m/s) and forces (N): status for viewers."""
        self.activated = False
        """The drives were turned on (`activate`): the rig has taken its first measurement at t_0."""
        self._given = 0
        self.compensator = Compensator(params, q_ip_0) if params.compensation.method != 'none' else None
        self._command: Pose2 = q_ip_0
        """The compensated command of the exchange given last (what `step` sends where a compensator runs)."""
        self.give: Callable[..., tuple[Values, ...]] = self._give if self.compensator is None else self.give_compensated
        """``give(j)``, or ``give(j, q_ip)`` where a compensator runs (the contract's ``needs``)."""
        self.step: Callable[..., None] = self._step if self.compensator is None else self.step_compensated
        """``step(j, q_ip)``, or ``step(j)`` with the compensated command."""
        if activate:
            self.activate()

    def activate(self) -> None:
        """Drives on and the specimen attached: the measurement at t_0, from which the loop starts.

        Once per rig: a rig held at rest after it (`hold`) is ramped home (`end`) and built anew.
        """
        self.measurement = self.backend.activate()
        self.activated = True
        self._start['beam_equilibrium'] = dict(zip(('x', 'y', 'phi'), self.measurement.specimen[:3], strict=True))
        self._legs_before = self.measurement.legs
        self._t_m_before = self.measurement.t_ns

    def _give(self, j: int) -> tuple[Values, ...]:
        """The loop's values of the measurement at t_j, and the rig's diagnostics (its age among them)."""
        m = self.measurement
        k = j * self._n
        try:
            q_actual, f_measured, forces, residuals = self.driver.interpret(m)
        except KinematicsError as err:
            self._stop(self.supervisor.fault(k, k * self._dt, 'kinematics'))
            err.args = (f'{err} (the measured legs of exchange {j}, t = {k * self._dt:.4f} s; drives off)',)
            raise
        speeds = leg_speeds(m.legs, self._legs_before, self._exchange_s)
        self._legs_before = m.legs
        self.legs = (j, m.legs, speeds, forces)
        age, t_m, seen, data_age = measurement_age(j, self._exchange_ns, m.t_ns, self._t_m_before, m.age_ns)
        self.ages.add(m.age_ns)  # on the rig's clock: how old its measurement was when it answered, never negative
        self._t_m_before = m.t_ns
        self._given = j + 1
        verdict = self._verdict = self.supervisor.check(k, k * self._dt, q_ip_actual=q_actual, f_measured=f_measured,
                                                        leg_lengths=m.legs, leg_speeds=speeds, leg_forces=forces,
                                                        data_age=data_age)
        s, setpoints = m.specimen, self.setpoints
        return (q_actual, f_measured, s[0:3], (s[3], s[4]), (s[5], s[6]),  # in the order of RIG_GIVES
                tuple(setpoints[:3]), tuple(setpoints[3:]), tuple(m.legs[:3]), tuple(m.legs[3:]),
                tuple(forces[:3]), tuple(forces[3:]),
                (float(verdict.level), float(self.supervisor.warnings), float(self.driver.iterations)),
                residuals[:3], residuals[3:], (age, t_m, seen))

    def give_compensated(self, j: int, q_ip: Pose2) -> tuple[Values, ...]:
        """`give`, and c(t_j) from q_IP(t_j) after it (ATS measures with the q'_IP given), the command `step` sends."""
        values = self._give(j)
        compensator = self.compensator
        assert compensator is not None
        self._command = c = compensator.command(j, q_ip)
        if compensator.adaptive:
            compensator.measured(j, c, values[0])  # type: ignore[arg-type]  # q'_IP, a planar pose
        return (*values, c)

    def step_compensated(self, j: int) -> None:
        """`step` with the compensated command of exchange j."""
        self._step(j, self._command)

    def outputs(self, j: int, inputs: Inputs) -> dict[str, Values]:
        """`give` by topic name (`give_compensated` where a compensator runs)."""
        if self.compensator is not None:
            return named((*RIG_GIVES, IP_COMPENSATED), self.give_compensated(j, inputs[IP_COMMAND.name]))
        return named(RIG_GIVES, self._give(j))

    def ahead(self) -> dict[str, Values] | None:
        """The rig never sends ahead: q'_IP(t_j) is the rig's measurement."""
        return None

    def advance(self, j: int, inputs: Inputs) -> None:
        """`step` with the input by topic name (the compensated command where a compensator runs)."""
        self._step(j, self._command if self.compensator is not None else inputs[IP_COMMAND.name])

    def _step(self, j: int, q_ip: Pose2) -> None:
        """Stop where the supervisor says so; else write the setpoints of q_IP(t_j) and read the rig at t_{j+1}."""
        k = j * self._n
        t = k * self._dt
        if self._verdict is not None and self._verdict.stops:
            self._stop(self._verdict)
            raise self._verdict.error()
        verdict = self.supervisor.check(k, t, q_ip=q_ip)
        if verdict.stops:
            self._stop(verdict)
            raise verdict.error()
        try:
            self.setpoints = self.driver.setpoints(q_ip)
        except KinematicsError as err:
            self._hold()
            err.args = (f'{err} (the command q_IP = {q_ip} of exchange {j}, t = {t:.4f} s; the platform holds)',)
            raise
        try:
            self.backend.write(j, j * self._exchange_ns, self.setpoints)
            self.measurement = self.backend.read()
        except DivergedError:
            self._hold()  # the specimen's divergence ends the run, as in the engine
            raise
        except ControllerSilentError as err:  # no measurement within the timeout: the newest is at least that old
            verdict = self.supervisor.check(k, t, data_age=err.timeout)
            verdict = verdict if verdict.stops else self.supervisor.fault(k, t, 'backend')
            self._stop(verdict)
            raise verdict.error(f'{verdict.error()}: {err}') from err
        except Exception as err:
            verdict = self.supervisor.fault(k, t, 'backend')
            self._stop(verdict)
            raise verdict.error(f'the rig failed at exchange {j} (sample {k}, t = {t:.4f} s): {type(err).__name__}: '
                                f'{err}; the safety supervisor aborts on a backend fault (fault.backend): drives '
                                'off') from err

    def _stop(self, verdict: Verdict) -> None:
        """A hold holds the platform (`end` ramps it home); an abort turns the drives off at once."""
        if verdict.level >= Level.ABORT:
            with contextlib.suppress(Exception):  # the fault that led here is the one to report
                self.backend.deactivate()
        else:
            self._hold()

    def hold(self) -> None:
        """The platform holds its last setpoints at rest (the lifecycle's deactivate); `end` ramps it home."""
        self._hold()

    def _hold(self) -> None:
        """Hold the platform if the backend still can (`end` ramps it home); the fault raised is the one reported."""
        if self.backend.state in ('active', 'holding', 'error'):
            with contextlib.suppress(Exception):  # a controller that cannot even hold: the first fault is reported
                self.backend.hold()

    def _return_home(self, t: float) -> None:
        """The ramp from the last setpoints back to home, starting at t (s); none after an abort (drives off).

        A fault on the way is recorded with the ramp (the platform stops where it is; `end` turns the
        drives off); the run's own end or stop is what is reported.
        """
        at_start = not self.activated and self.backend.state == 'inactive'  # configured, never turned on
        if self.ramps is None or not (at_start or self.backend.state in ('active', 'holding')):
            return
        ramp = leg_ramp(self._params, self._limits, self.setpoints, self._limits.home)
        try:
            self.ramps['out'] = drive_ramp(self._params, self._limits, self.backend, ramp, t, False,
                                           self.measurement.legs if self.activated else None,
                                           progress=activity.tell)
        except Exception as err:  # noqa: BLE001 - recorded; the drives go off
            self.ramps['out'] = {'failed': f'{type(err).__name__}: {err}', 't_0': t}

    def status(self) -> dict[str, object]:
        """Now, for the driver's diagnostics: the backend's state and the supervisor's (`Supervisor.status`)."""
        return {'backend': type(self.backend).__name__, 'backend state': self.backend.state, **self.supervisor.status()}

    def report(self) -> dict[str, object]:
        """The rig's start (legs, condition number, stroke margin, the beam's equilibrium), backend, state, safety."""
        start = dict(self._start)
        beam = start.pop('beam_equilibrium', None)  # none before the drives were turned on
        ramps = None if self.ramps is None else dict(self.ramps)
        rig: dict[str, object] = {'backend': type(self.backend).__name__, 'state': self.backend.state, 'start': start}
        if isinstance(self.backend, UdpBackend):
            rig['reply_times'] = self.backend.timing()
        if self._objects_why:
            rig['driver'] = f'objects: the compiled driver could not run here ({self._objects_why}); the same values'
        return {'rig': rig,
                'beam_equilibrium': beam, 'safety': self.supervisor.report(), 'ramps': ramps,
                'staleness': self.ages.summary() if self.ages.count else None}

    def end(self) -> None:
        """After the last exchange or a stop: the ramp home from where the loop left it (none after an abort)."""
        stop = self.supervisor.stopped
        self._return_home(stop.t if stop else max(self._given - 1, 0) * self._exchange_s)
        self.backend.deactivate()

    def close(self) -> None:
        """Drives off at once, no ramp (a test's, or a fault's)."""
        self.backend.deactivate()

    @staticmethod
    def start_warnings(params: Parameters) -> list[str]:
        """The limits set where they will not act (`rths_safety.inert.at_start`): its node says them at start."""
        return at_start(params)


__all__ = ['FRESH_EVERY', 'CompiledDriver', 'Driver', 'StewartRig', 'backend_of', 'too_slow']
