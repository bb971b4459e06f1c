"""The virtual rig: the platform's joint-space twin and the specimen's integrated together at ΔT (docs/MODEL.md §13).

A real rig has no exchange between the platform and the prosthesis: the foot moves with the
platform continuously. So at every sample the executed pose comes from FK of the legs, the
specimen twin (rths_exp, unchanged) sees that pose and its exact rate, and the legs carry the
specimen's and the adaptor's load through the statics. Only the controller's setpoints are held
over an exchange. The sensor is emulated by the inverse of the driver's wrench chain, so the
whole chain is exercised; the tare reading is taken with the specimen not yet attached.
The `sim` backend and `rig_emulator` both run this class, and `RampLegs` for the ramps outside the loop.
Its samples run compiled (`twin_samples` on `rths_stewart.twin_state`'s array, `rths_common.compiled`):
the same functions in the same order, some microseconds a sample instead of tens; a sample that
diverges or faults is run again by the objects, which raise the error that names it.
"""

from __future__ import annotations

import threading
from array import array
from collections import deque
from collections.abc import Callable, Sequence
from functools import cache
from typing import cast

from rths_common.euler import body_step
from rths_common.params import Parameters
from rths_common.planar import Wrench2
from rths_common.step import check_divergence, state_within
from rths_exp.twin import ExperimentalTwin, specimen
from rths_stewart.backends.base import AT_REST_TOLERANCE_M
from rths_stewart.frames import WrenchChain, planar_pose_of, planar_rate_of, wrench_at_platform
from rths_stewart.kinematics import Solution, forward_kinematics, lengths_jacobian
from rths_stewart.legs import (
    CascadeLegs,
    LagLegs,
    LegServo,
    cascade_gains,
    leg_servo,
    legs_cascade_step,
    legs_lag_constants,
    legs_lag_step,
)
from rths_stewart.matrix6 import Matrix6, gauss_jordan
from rths_stewart.platform import PlatformTwin, refined_forces, refined_twist, twist_start
from rths_stewart.sensor import Sensor
from rths_stewart.spatial import Pose3, Vec6
from rths_stewart.twin_state import (
    CONSTANTS_SIZE,
    READING,
    STATE_SIZE,
    TwinConstants,
    TwinState,
    constants_packed,
    constants_unpacked,
    packed,
    unpacked,
)


def leg_loads(pose: Pose3, weight: Vec6, f_ip: Wrench2, d_ip: float, jac: Matrix6, inverse: Matrix6) -> Vec6:
    """The leg forces (N, pushing positive) holding the massless plate against F_m and the adaptor's weight."""
    f = weight
    load = (f[0] - f_ip[0], f[1], f[2] - f_ip[1], f[3], f[4] + f_ip[2], f[5])  # weight − F_m in 3D, at the IP in W
    on_plate = wrench_at_platform(pose, load, d_ip)
    return refined_forces((-on_plate[0], -on_plate[1], -on_plate[2], -on_plate[3], -on_plate[4], -on_plate[5]),
                          jac, inverse)


TWIN_DONE, TWIN_STOPPED = 0, 1
"""How `twin_samples` ended: every sample; a sample beyond the bound or with a kinematics fault (the state returned
is the one before that sample: `RigTwin.step` runs it again and raises)."""


def twin_samples(setpoints: tuple[float, float, float, float, float, float], samples: int, s: TwinState,
                 k: TwinConstants, late: array[float]) -> tuple[int, TwinState]:
    """``samples`` samples of the virtual rig with ``setpoints`` (m) held; ``late`` the legs' delay line.

    ``late`` has delay + 1 rows of six, flat: the servo gets at sample m the setpoints written at m − delay
    (every row the setpoints at rest at first). Returns how it ended and the state after the last
    sample done.
    """
    dt, bound, cascade, delay, a, b, tol, iterations, cond_max, t_wb, d_ip, offset_t, weight, lag_k, cascade_k, \
        spec_k, _ = k
    length = len(late) // 6
    for _ in range(samples):
        sample, lag_legs, cascade_legs, beam, acc, contacts = s[0], s[1], s[2], s[3], s[4], s[5]
        loads, t_pose, t_jac, t_inverse, t_condition, twist = s[9], s[10], s[11], s[12], s[13], s[16]
        heel_in, heel_sticking, heel_x_0, toe_in, toe_sticking, toe_x_0 = contacts
        slot, due = 6 * (sample % length), 6 * ((sample - delay) % length)
        late[slot], late[slot + 1], late[slot + 2] = setpoints[0], setpoints[1], setpoints[2]
        late[slot + 3], late[slot + 4], late[slot + 5] = setpoints[3], setpoints[4], setpoints[5]
        now = (late[due], late[due + 1], late[due + 2], late[due + 3], late[due + 4], late[due + 5])
        if cascade:
            cascade_now = legs_cascade_step(cascade_legs, now, loads, cascade_k, dt)
            lag_now = lag_legs
            lengths = (cascade_now[0][0], cascade_now[1][0], cascade_now[2][0], cascade_now[3][0], cascade_now[4][0],
                       cascade_now[5][0])
            rates = (cascade_now[0][1], cascade_now[1][1], cascade_now[2][1], cascade_now[3][1], cascade_now[4][1],
                     cascade_now[5][1])
        else:
            cascade_now = cascade_legs
            lag_now = legs_lag_step(lag_legs[0], lag_legs[1], now, lag_k[0], lag_k[1], dt)
            lengths, rates = lag_now
        beam_now = body_step(beam[0], beam[1], beam[2], beam[3], beam[4], beam[5], acc, dt)
        if not state_within(beam_now[0], beam_now[1], beam_now[2], beam_now[3], beam_now[4], beam_now[5], bound):
            return TWIN_STOPPED, s
        fk, pose, jac, inverse, condition, fk_iterations, _, _ = forward_kinematics(
            lengths, twist_start(t_pose, twist, dt), t_jac, t_inverse, t_condition, True, 1e-5, tol, iterations,
            cond_max, a, b)
        if fk != 0:
            return TWIN_STOPPED, s
        q_now, _ = planar_pose_of(pose, t_wb, d_ip, offset_t)
        _, at_pose, short = lengths_jacobian(pose, a, b)  # the twist's J, at the resolved pose itself
        if short:
            return TWIN_STOPPED, s
        twist_now, converged = refined_twist(rates, at_pose, inverse)
        if not converged:  # J⁻¹ has grown stale: inverted anew at the pose
            inverse, condition, regular = gauss_jordan(at_pose)
            if not regular or not condition <= cond_max:
                return TWIN_STOPPED, s
            twist_now = refined_twist(rates, at_pose, inverse)[0]
        rate = planar_rate_of(pose, twist_now, d_ip)
        (f_now, acc_now, heel_in, heel_sticking, heel_x_0, heel_now, toe_in, toe_sticking, toe_x_0, toe_now) = specimen(
            q_now, rate, beam_now[0], beam_now[1], beam_now[2], beam_now[3], beam_now[4], beam_now[5], heel_in,
            heel_sticking, heel_x_0, toe_in, toe_sticking, toe_x_0, spec_k)
        loads_now = leg_loads(pose, weight, f_now, d_ip, at_pose, inverse) if cascade else loads
        s = (sample + 1, lag_now, cascade_now, beam_now, acc_now,
             (heel_in, heel_sticking, heel_x_0, toe_in, toe_sticking, toe_x_0), f_now, heel_now, toe_now, loads_now,
             pose, jac, inverse, condition, fk_iterations, at_pose, twist_now, now)
    return TWIN_DONE, s


def packed_samples(setpoints: tuple[float, float, float, float, float, float], samples: int, x: array[float],
                   constants: array[float], late: array[float]) -> int:
    """`twin_samples` on the state `packed` in ``x``, the state after it packed there again: how it ended.

    Only arrays and the setpoints cross into the compiled code and back (the state and the constants
    as tuples cost more to pass than the samples to run): ``constants`` is `constants_packed`'s.
    """
    k = constants_unpacked(constants)
    outcome, s = twin_samples(setpoints, samples, unpacked(x), k, late)
    packed(s, x, k)
    return outcome


NO_LAG = ((0.0,) * 6, (0.0,) * 6)
NO_CASCADE = ((0.0,) * 5,) * 6
"""The state of the servo a twin does not run (the other's, in `TwinState`)."""


_LOADING = threading.Lock()
"""One thread at a time loads a dispatcher (the driver preloads in a thread while its node starts)."""


@cache
def compiled_samples() -> Callable[..., int]:
    """`packed_samples` compiled with its callees, on disk under the digest of all of them (loads in a second).

    numba is imported here, on first use: a process that never steps the twin does not pay its import.
    """
    from rths_common.compiled import compiled  # noqa: PLC0415 - numba's import on first use

    with _LOADING:
        return cast(Callable[..., int], compiled(packed_samples, cache=True, inline=False))


def load_compiled() -> None:
    """Load the compiled samples now (compiled where numba's cache lacks them), on a busy machine a second or more.

    For a process that must answer its first setpoint in time (a dispatcher loads on its first call).
    """
    zeros = array('d', bytes(8 * STATE_SIZE))
    compiled_samples()((0.0,) * 6, 0, zeros, array('d', bytes(8 * CONSTANTS_SIZE)), array('d', bytes(48)))


class RigTwin:
    """Starts at rest with the legs at ``lengths`` and the beam in equilibrium under the pose they give.

    `step` holds six setpoints over ``samples`` samples; divergence of the beam is checked at every
    sample (`DivergedError`, docs/MODEL.md §10). Readings: `legs`, `sensor_reading`, `specimen`.
    Between steps the twin's state is an array (`rths_stewart.twin_state`) the compiled `twin_samples`
    advances; `platform` and `exp`, the objects it started from, are brought up to it where asked for.
    """

    __slots__ = ('_platform', '_exp', 'chain', 'sensor', 'sample', 'f_ip', '_dt', '_bound', '_cascade', '_loads',
                 '_late', '_packed', '_x', '_constants', '_line', '_packed_constants')

    def __init__(self, params: Parameters, lengths: Sequence[float]) -> None:
        p, run, g = params.stewart, params.run, params.world.g
        self._platform = platform = PlatformTwin.from_lengths(p, lengths)
        self.chain, self.sensor = WrenchChain(p, g), Sensor(p)
        self._dt, self._bound, self._cascade = run.dt, run.state_bound, p.servo == 'cascade'
        q_actual, rate, _ = platform.executed()
        self._exp = ExperimentalTwin(params.exp, params.contact, g, run.dt_exchange, q_actual)
        self.sample = 0
        self._packed = False
        """The twin's state is in `_x`, where the compiled `twin_samples` left it; else the objects are the twin."""
        self._x = array('d', bytes(8 * STATE_SIZE))
        check_divergence('beam', self._exp.beam, self._bound, 0, self._dt)
        self.f_ip: Wrench2 = self._exp.measure_moving(q_actual, rate)
        self._loads = self.leg_loads()
        platform.rest_under(self._loads)
        at_rest = tuple(platform.setpoints)
        self._late: deque[tuple[float, ...]] | None = deque([at_rest] * p.delay) if p.delay else None
        """``stewart.delay`` samples of setpoints on their way to the servo, oldest first (at first the start's)."""
        mount, kinematics = platform.mount, platform.kinematics
        a, b = kinematics.joints
        self._constants: TwinConstants = (
            run.dt, run.state_bound, self._cascade, p.delay, a, b, kinematics.tol, kinematics.iterations,
            kinematics.cond_max, mount.world_of_base[0], mount.d_ip, mount.offset_t, self.chain.weight,
            legs_lag_constants(p), cascade_gains(p), self._exp.constants, self.chain.d_s_ip)
        self._packed_constants = constants_packed(self._constants)
        self._line = array('d', bytes(48 * (p.delay + 1)))
        """The delay line of `twin_samples`: the setpoints written at sample m in row m mod (delay + 1), flat."""

    @property
    def platform(self) -> PlatformTwin:
        """The platform's twin, as the last step left it."""
        self._objects()
        return self._platform

    @property
    def exp(self) -> ExperimentalTwin:
        """The specimen's twin, as the last step left it."""
        self._objects()
        return self._exp

    @property
    def loads(self) -> Vec6:
        """The legs' loads (N) the next sample's servos carry."""
        self._objects()
        return self._loads

    @property
    def ideal_sensor(self) -> bool:
        """The sensor reads the true wrench (no offset, noise or quantum)."""
        return self.sensor.ideal

    def leg_loads(self) -> Vec6:
        """The leg forces (N, pushing positive) that hold the massless plate against the specimen and the adaptor."""
        platform = self.platform
        return leg_loads(platform.solution.pose, self.chain.weight, self.f_ip, platform.mount.d_ip, platform.jac,
                         platform.solution.inverse)

    def step(self, setpoints: Sequence[float], samples: int) -> None:
        """Hold ``setpoints`` (m) for ``samples`` samples: legs and beam advance together, sample by sample.

        With ``stewart.delay`` = n the servo gets, at each sample, the setpoints written n samples before.
        The samples run compiled; from one that diverges or faults on, the objects run them and raise.
        """
        start, x = self.sample, self._x
        if not self._packed:
            packed(self._tuples(), x, self._constants)
            self._packed = True
        held = (setpoints[0], setpoints[1], setpoints[2], setpoints[3], setpoints[4], setpoints[5])
        outcome = compiled_samples()(held, samples, x, self._packed_constants, self._line)
        self.sample, self.f_ip = int(x[0]), (x[58], x[59], x[60])
        if outcome != TWIN_DONE:  # the objects from the sample that stopped it on: it raises there
            self._objects()
            self._step_objects(setpoints, samples - (self.sample - start))

    def _step_objects(self, setpoints: Sequence[float], samples: int) -> None:
        """`step` by the objects: the sample that stopped the compiled run raises here, naming what happened."""
        platform, exp, dt, bound, late = self._platform, self._exp, self._dt, self._bound, self._late
        platform.command(setpoints)
        for _ in range(samples):
            if late is not None:
                late.append(tuple(setpoints))
                platform.command(late.popleft())
            platform.advance(self._loads, dt)
            exp.advance(dt)
            self.sample += 1
            check_divergence('beam', exp.beam, bound, self.sample, dt)
            platform.resolve(dt)
            q_actual, rate, _ = platform.executed()
            self.f_ip = exp.measure_moving(q_actual, rate)
            if self._cascade:
                self._loads = self.leg_loads()

    def _tuples(self) -> TwinState:
        """The objects' state as `twin_samples` takes it, the delay line filled from theirs."""
        platform, exp = self._platform, self._exp
        legs, solution, beam, heel, toe = platform.legs, platform.solution, exp.beam, exp.heel, exp.toe
        sample, line, delay = self.sample, self._line, self._constants[3]
        rows = {(sample - delay + i) % (delay + 1): row for i, row in enumerate(self._late or ())}
        for slot in range(delay + 1):
            line[6 * slot:6 * slot + 6] = array('d', rows.get(slot, platform.setpoints))
        return (sample, (tuple(legs.lengths), tuple(legs.rates)) if isinstance(legs, LagLegs) else NO_LAG,
                legs.state if isinstance(legs, CascadeLegs) else NO_CASCADE,
                (beam.x, beam.y, beam.phi, beam.vx, beam.vy, beam.vphi), exp.accelerations,
                (heel.in_contact, heel.sticking, heel.x_0, toe.in_contact, toe.sticking, toe.x_0), self.f_ip,
                exp.f_heel, exp.f_toe, self._loads, solution.pose, solution.jacobian, solution.inverse,
                solution.condition, solution.iterations, platform.jac, platform.last_twist,
                tuple(float(x) for x in platform.setpoints))

    def _objects(self) -> None:
        """The objects brought up to the compiled state (which they then are again, until the next step)."""
        if not self._packed:
            return
        self._packed = False
        (sample, lag_legs, cascade_legs, beam, acc, contacts, f_ip, f_heel, f_toe, loads, pose, jac, inverse,
         condition, iterations, at_pose, twist, commanded) = unpacked(self._x)
        platform, exp, line, delay = self._platform, self._exp, self._line, self._constants[3]
        legs = platform.legs
        if isinstance(legs, CascadeLegs):
            legs.state = cascade_legs
        elif isinstance(legs, LagLegs):
            legs.lengths, legs.rates = lag_legs
        platform.restore(commanded, Solution(pose, tuple(legs.lengths), jac, inverse, condition, iterations), twist,
                         at_pose)
        exp.beam.x, exp.beam.y, exp.beam.phi, exp.beam.vx, exp.beam.vy, exp.beam.vphi = beam
        exp.heel.in_contact, exp.heel.sticking, exp.heel.x_0, exp.toe.in_contact, exp.toe.sticking, exp.toe.x_0 = \
            contacts
        exp._acc, exp.f_heel, exp.f_toe = acc, f_heel, f_toe  # what its next advance integrates
        self.sample, self.f_ip, self._loads = sample, f_ip, loads
        if self._late is not None:
            slots = (6 * ((sample - delay + i) % (delay + 1)) for i in range(delay))
            self._late = deque(tuple(line[slot:slot + 6]) for slot in slots)

    def legs(self) -> tuple[float, ...]:
        """The legs' lengths now (m): what the rig's encoders read."""
        if not self._packed:
            return tuple(self._platform.legs.lengths)
        return tuple(self._x[READING + 6:READING + 12])

    def sensor_reading(self, attached: bool = True) -> Vec6:
        """The sensor's reading in S now; with ``attached`` false, of the adaptor alone (the tare's reading)."""
        if self._packed and attached:
            x = self._x
            return self.sensor.read((x[READING], x[READING + 1], x[READING + 2], x[READING + 3], x[READING + 4],
                                     x[READING + 5]))
        self._objects()
        r_wi = self._platform.mount.ip_rotation_in_world(self._platform.solution.pose)
        ideal = self.chain.sensor_of(r_wi, self.f_ip) if attached else self.chain.adaptor_in_sensor(r_wi)
        return self.sensor.read(ideal)

    def specimen(self) -> tuple[float, ...]:
        """The beam's pose (x, y, φ) and the heel's and toe's ground reactions (f_x, f_y) now."""
        if not self._packed:
            exp = self._exp
            return (*exp.beam.pose(), *exp.f_heel, *exp.f_toe)
        x = self._x
        return (x[43], x[44], x[45], x[61], x[62], x[63], x[64])


UNLOADED = (0.0,) * 6


class RampLegs:
    """The platform's legs alone, for a ramp outside the loop: the specimen is not in it, the legs unloaded.

    `step` holds six setpoints over ``samples`` samples of ΔT.
    """

    __slots__ = ('servo', '_dt')

    def __init__(self, params: Parameters, servo: LegServo) -> None:
        self.servo = servo
        self._dt = params.run.dt

    @classmethod
    def of_rig(cls, params: Parameters, twin: RigTwin | None, home: Sequence[float]) -> RampLegs:
        """The legs where the rig is: at rest at ``home`` before it has a twin, else the loop's own servo.

        After the loop they go on as the loop left them, their rates and integrators included.
        """
        if twin is None:
            return cls(params, leg_servo(params.stewart, home, UNLOADED))
        return cls(params, twin.platform.legs)

    def step(self, setpoints: Sequence[float], samples: int) -> None:
        """Hold ``setpoints`` (m) for ``samples`` samples."""
        servo, dt = self.servo, self._dt
        for _ in range(samples):
            servo.advance(setpoints, UNLOADED, dt)

    def legs(self) -> tuple[float, ...]:
        """The legs' lengths now (m)."""
        return tuple(self.servo.lengths)

    def not_at_rest_at(self, lengths: Sequence[float]) -> str | None:
        """Why a configure at ``lengths`` (m) must be refused: a leg farther than `AT_REST_TOLERANCE_M` from them."""
        off = max(abs(a - b) for a, b in zip(self.servo.lengths, lengths, strict=True))
        if off <= AT_REST_TOLERANCE_M:
            return None
        return f'a leg is {off:.3g} m from there (the legs are at {self.legs()})'
