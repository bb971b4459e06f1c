"""The driver's computation per exchange, free of the backend: setpoints from a command, the loop's values (§13).

`rths_stewart.rig.StewartRig` runs it (compiled: `rths_stewart.driver_compiled`); `rths_engine.fast_rig`
takes its start from it.
"""

from __future__ import annotations

from rths_common.params import Parameters
from rths_common.planar import Pose2
from rths_stewart.backends.base import Measurement
from rths_stewart.frames import Mount, Tare, WrenchChain
from rths_stewart.kinematics import Kinematics, Solution
from rths_stewart.measured import Interpreted, interpreted, predicted_pose
from rths_stewart.platform import kinematics_of
from rths_stewart.spatial import Pose3

FRESH_EVERY = 10
"""The driver's FK evaluates J anew (and checks the condition bound) at least every this many exchanges."""


class Driver:
    """The driver's computation per exchange, free of the backend.

    Setpoints from a command, the loop's values from a measurement: `bench/driver.py` times these two calls.
    """

    __slots__ = ('kinematics', 'mount', 'chain', 'tare', 'solution', '_since_fresh', '_before')

    def __init__(self, params: Parameters, q_ip_0: Pose2) -> None:
        p = params.stewart
        self.kinematics: Kinematics = kinematics_of(p)
        self.mount, self.chain, self.tare = Mount(p), WrenchChain(p, params.world.g), Tare()
        self.solution: Solution = self.kinematics.solve(self.mount.platform_pose(q_ip_0))
        self.kinematics.check_stroke(self.solution.lengths)
        self._since_fresh = 0
        self._before: Pose3 = self.solution.pose

    @property
    def before(self) -> Pose3:
        """The pose of the exchange before the last (FK's prediction extrapolates from it)."""
        return self._before

    @property
    def since_fresh(self) -> int:
        """The exchanges since FK last evaluated J (anew at `FRESH_EVERY` − 1)."""
        return self._since_fresh

    @property
    def iterations(self) -> int:
        """FK's iterations of the last solution (the rig/supervisor topic's z)."""
        return self.solution.iterations

    def restore(self, solution: Solution, before: Pose3, since_fresh: int) -> None:
        """The driver where a compiled exchange left it (`rths_stewart.driver_compiled`)."""
        self.solution, self._before, self._since_fresh = solution, before, since_fresh

    def setpoints(self, q_ip: Pose2) -> tuple[float, ...]:
        """The six leg lengths (m) of the planar command: mount, IK, the stroke checked (`WorkspaceError`)."""
        lengths = self.kinematics.lengths(self.mount.platform_pose(q_ip))
        self.kinematics.check_stroke(lengths)
        return lengths

    def take_tare(self, reading: Measurement) -> None:
        """Tare on the reading at rest with the specimen detached, the platform where FK of its legs puts it."""
        self.solution = self.kinematics.forward(reading.legs, self.solution.pose)
        self._before = self.solution.pose
        self.tare.take(self.chain, self.mount.ip_rotation_in_world(self.solution.pose), reading.sensor)

    def interpret(self, m: Measurement) -> Interpreted:
        """q'_IP, F_m, the leg forces (N) and the out-of-plane residuals of one measurement."""
        return self.transform(m, self.resolve(m))

    def resolve(self, m: Measurement) -> Solution:
        """FK of the measured legs from the last solution, lending its J⁻¹ (the chord variant).

        An exchange moves the legs by micrometres; J is evaluated anew, and the condition bound
        checked, whenever the chord converges slowly and at least every `FRESH_EVERY` exchanges.
        """
        last = self.solution
        fresh = self._since_fresh >= FRESH_EVERY - 1
        solution = self.kinematics.forward(m.legs, last.pose if fresh else last, start=self._predicted())
        self._since_fresh = 0 if fresh or solution.jacobian is not last.jacobian else self._since_fresh + 1
        self._before, self.solution = last.pose, solution
        return solution

    def _predicted(self) -> Pose3:
        """The pose one exchange on at the last exchange's motion (`predicted_pose`), FK's start."""
        return predicted_pose(self.solution.pose, self._before)

    def transform(self, m: Measurement, solution: Solution) -> Interpreted:
        """The planar pose of a resolved pose, the tared wrench chain, the leg forces (by that J⁻¹)."""
        mount, r = self.mount, m.sensor
        return interpreted(solution.pose, solution.inverse, (r[0], r[1], r[2], r[3], r[4], r[5]), self.tare.offset,
                           mount.world_of_base[0], mount.d_ip, mount.offset_t, self.chain.d_s_ip, self.chain.weight)


__all__ = ['FRESH_EVERY', 'Driver']
