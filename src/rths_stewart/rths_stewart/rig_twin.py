"""The virtual rig: the platform's joint-space twin and the specimen's integrated together at ΔT (docs/MODEL.md §13).

A real rig has no exchange between the platform and the prosthesis: the foot moves with the
platform continuously. So at every sample the executed pose comes from FK of the legs, the
specimen twin (rths_exp, unchanged) sees that pose and its exact rate, and the legs carry the
specimen's and the adaptor's load through the statics. Only the controller's setpoints are held
over an exchange. The sensor is emulated by the inverse of the driver's wrench chain, so the
whole chain is exercised; the tare reading is taken with the specimen not yet attached.
The `sim` backend and `rig_emulator` both run this class, and `RampLegs` for the ramps outside the loop.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from rths_common.params import Parameters
from rths_common.planar import Wrench2
from rths_common.step import check_divergence
from rths_exp.twin import ExperimentalTwin
from rths_stewart.backends.base import AT_REST_TOLERANCE_M
from rths_stewart.frames import WrenchChain, wrench_at_platform
from rths_stewart.legs import LegServo, leg_servo
from rths_stewart.matrix6 import Matrix6
from rths_stewart.platform import PlatformTwin, refined_forces
from rths_stewart.sensor import Sensor
from rths_stewart.spatial import Pose3, Vec6


def leg_loads(pose: Pose3, weight: Vec6, f_ip: Wrench2, d_ip: float, jac: Matrix6, inverse: Matrix6) -> Vec6:
    """The leg forces (N, pushing positive) holding the massless plate against F_m and the adaptor's weight."""
    f = weight
    load = (f[0] - f_ip[0], f[1], f[2] - f_ip[1], f[3], f[4] + f_ip[2], f[5])  # weight − F_m in 3D, at the IP in W
    on_plate = wrench_at_platform(pose, load, d_ip)
    return refined_forces((-on_plate[0], -on_plate[1], -on_plate[2], -on_plate[3], -on_plate[4], -on_plate[5]),
                          jac, inverse)


class RigTwin:
    """Starts at rest with the legs at ``lengths`` and the beam in equilibrium under the pose they give.

    `step` holds six setpoints over ``samples`` samples; divergence of the beam is checked at every
    sample (`DivergedError`, docs/MODEL.md §10). Readings: `legs`, `sensor_reading`, `specimen`.
    """

    __slots__ = ('platform', 'exp', 'chain', 'sensor', 'sample', 'f_ip', '_dt', '_bound', '_cascade', '_loads', '_late')

    def __init__(self, params: Parameters, lengths: Sequence[float]) -> None:
        p, run, g = params.stewart, params.run, params.world.g
        self.platform = PlatformTwin.from_lengths(p, lengths)
        self.chain, self.sensor = WrenchChain(p, g), Sensor(p)
        self._dt, self._bound, self._cascade = run.dt, run.state_bound, p.servo == 'cascade'
        q_actual, rate, _ = self.platform.executed()
        self.exp = ExperimentalTwin(params.exp, params.contact, g, run.dt_exchange, q_actual)
        self.sample = 0
        check_divergence('beam', self.exp.beam, self._bound, 0, self._dt)
        self.f_ip: Wrench2 = self.exp.measure_moving(q_actual, rate)
        self._loads = self.leg_loads()
        self.platform.rest_under(self._loads)
        at_rest = tuple(self.platform.setpoints)
        self._late: deque[tuple[float, ...]] | None = deque([at_rest] * p.delay) if p.delay else None
        """``stewart.delay`` samples of setpoints on their way to the servo, oldest first (at first the start's)."""

    @property
    def loads(self) -> Vec6:
        """The legs' loads (N) the next sample's servos carry."""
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
        """
        platform, exp, dt, bound, late = self.platform, self.exp, self._dt, self._bound, self._late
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

    def legs(self) -> tuple[float, ...]:
        """The legs' lengths now (m): what the rig's encoders read."""
        return tuple(self.platform.legs.lengths)

    def sensor_reading(self, attached: bool = True) -> Vec6:
        """The sensor's reading in S now; with ``attached`` false, of the adaptor alone (the tare's reading)."""
        r_wi = self.platform.mount.ip_rotation_in_world(self.platform.solution.pose)
        ideal = self.chain.sensor_of(r_wi, self.f_ip) if attached else self.chain.adaptor_in_sensor(r_wi)
        return self.sensor.read(ideal)

    def specimen(self) -> tuple[float, ...]:
        """The beam's pose (x, y, φ) and the heel's and toe's ground reactions (f_x, f_y) now."""
        exp = self.exp
        return (*exp.beam.pose(), *exp.f_heel, *exp.f_toe)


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
