"""The platform's joint-space twin: planar command → mount → IK → leg servos → FK → executed pose (docs/MODEL.md §13).

The top plate is massless: the legs carry the load on the platform through the statics,
f = J⁻ᵀ·w with w the wrench the legs must exert, so only the cascade servo feels it.
"""

from __future__ import annotations

from collections.abc import Sequence

from rths_common.params import StewartParams
from rths_common.planar import Pose2
from rths_stewart.frames import Mount, OutOfPlane
from rths_stewart.geometry import Geometry, geometry_from
from rths_stewart.kinematics import Kinematics, Lengths, Solution, largest
from rths_stewart.legs import LegServo, leg_servo
from rths_stewart.matrix6 import Matrix6, mat6_t_vec, mat6_vec
from rths_stewart.spatial import Pose3, Vec6, exp_so3, mat_mul


def twist_start(pose: Pose3, twist: Vec6, dt: float) -> Pose3:
    """Where the twist (ṗ, ω) carries a pose in ``dt`` (s): FK's start at the next sample."""
    p, r = pose
    return ((p[0] + dt * twist[0], p[1] + dt * twist[1], p[2] + dt * twist[2]),
            mat_mul(exp_so3((dt * twist[3], dt * twist[4], dt * twist[5])), r))


def refined_twist(rates: Sequence[float], jac: Matrix6, inverse: Matrix6) -> tuple[Vec6, bool]:
    """J·twist = L̇ by the lent J⁻¹'s answer refined against J (four refinements at most), and whether it converged.

    Converged when every residual is rounding: at most 1e−14 of the largest rate.
    """
    floor = 1e-14 * (largest(rates) + 1e-300)
    twist = mat6_vec(inverse, rates)
    for _ in range(4):
        t0, t1, t2, t3, t4, t5 = twist
        residual = (rates[0] - _dot(jac[0], t0, t1, t2, t3, t4, t5), rates[1] - _dot(jac[1], t0, t1, t2, t3, t4, t5),
                    rates[2] - _dot(jac[2], t0, t1, t2, t3, t4, t5), rates[3] - _dot(jac[3], t0, t1, t2, t3, t4, t5),
                    rates[4] - _dot(jac[4], t0, t1, t2, t3, t4, t5), rates[5] - _dot(jac[5], t0, t1, t2, t3, t4, t5))
        if largest(residual) <= floor:
            return twist, True
        fix = mat6_vec(inverse, residual)
        twist = (t0 + fix[0], t1 + fix[1], t2 + fix[2], t3 + fix[3], t4 + fix[4], t5 + fix[5])
    return twist, False


def _dot(row: Sequence[float], t0: float, t1: float, t2: float, t3: float, t4: float, t5: float) -> float:
    return row[0] * t0 + row[1] * t1 + row[2] * t2 + row[3] * t3 + row[4] * t4 + row[5] * t5


def refined_forces(wrench: Vec6, jac: Matrix6, inverse: Matrix6) -> Vec6:
    """The leg forces f with Jᵀ·f = ``wrench``: J⁻ᵀ·w refined against J to 1e−15 of |w| (four refinements at most)."""
    floor = 1e-15 * (largest(wrench) + 1e-300)
    forces = mat6_t_vec(inverse, wrench)
    for _ in range(4):
        f = forces
        residual = (wrench[0] - _column(jac, 0, f), wrench[1] - _column(jac, 1, f), wrench[2] - _column(jac, 2, f),
                    wrench[3] - _column(jac, 3, f), wrench[4] - _column(jac, 4, f), wrench[5] - _column(jac, 5, f))
        if largest(residual) <= floor:
            break
        fix = mat6_t_vec(inverse, residual)
        forces = (f[0] + fix[0], f[1] + fix[1], f[2] + fix[2], f[3] + fix[3], f[4] + fix[4], f[5] + fix[5])
    return forces


def _column(jac: Matrix6, j: int, f: Vec6) -> float:
    """Σ_i J_ij·f_i from i = 1, as builtins.sum() adds floats (from 0)."""
    return 0.0 + jac[0][j] * f[0] + jac[1][j] * f[1] + jac[2][j] * f[2] + jac[3][j] * f[3] + jac[4][j] * f[4] \
        + jac[5][j] * f[5]


def kinematics_of(p: StewartParams, geometry: Geometry | None = None) -> Kinematics:
    """The kinematics of these parameters (tolerance, iterations and condition bound included)."""
    return Kinematics(geometry or geometry_from(p), p.fk_tol, p.fk_iterations, p.cond_max)


class PlatformTwin:
    """Per sample: `command` holds the leg setpoints, `advance` steps the legs, `resolve` is the executed pose.

    It starts at rest with the legs at the lengths of the planar pose ``q_ip_0``; a geometry that
    cannot reach it (stroke, singularity) is refused (`WorkspaceError`, `SingularPoseError`).
    """

    __slots__ = ('kinematics', 'mount', 'legs', 'setpoints', 'solution', '_p', '_jac', '_twist')

    def __init__(self, p: StewartParams, q_ip_0: Pose2, loads: Sequence[float] = (0.0,) * 6) -> None:
        kinematics, mount = kinematics_of(p), Mount(p)
        self._start(p, kinematics, mount, kinematics.solve(mount.platform_pose(q_ip_0)), loads)

    @classmethod
    def from_lengths(cls, p: StewartParams, lengths: Sequence[float],
                     loads: Sequence[float] = (0.0,) * 6) -> PlatformTwin:
        """The twin at rest with its legs at ``lengths`` (m): the platform where FK from home puts it."""
        twin = cls.__new__(cls)
        kinematics = kinematics_of(p)
        pose = kinematics.forward(lengths, kinematics.geometry.home).pose
        twin._start(p, kinematics, Mount(p), kinematics.solve(pose), loads)
        return twin

    def _start(self, p: StewartParams, kinematics: Kinematics, mount: Mount, start: Solution,
               loads: Sequence[float]) -> None:
        self._p, self.kinematics, self.mount = p, kinematics, mount
        kinematics.check_stroke(start.lengths)
        self.setpoints: Lengths = start.lengths  # type: ignore[assignment]
        self._twist: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.legs: LegServo = leg_servo(p, start.lengths, loads)
        self.solution: Solution = start
        self._jac = start.jacobian

    def rest_under(self, loads: Sequence[float]) -> None:
        """The legs at rest where they are, their servos carrying ``loads`` (N) already (no start transient)."""
        self.legs = leg_servo(self._p, self.legs.lengths, loads)

    def setpoints_of(self, q_ip: Pose2) -> Lengths:
        """The leg lengths (m) that put the IP at the planar pose ``q_ip``, checked against the stroke."""
        lengths = self.kinematics.lengths(self.mount.platform_pose(q_ip))
        self.kinematics.check_stroke(lengths)
        return lengths

    def command(self, setpoints: Sequence[float]) -> None:
        """Hold these leg setpoints (m) from now on."""
        self.setpoints = tuple(setpoints)  # type: ignore[assignment]

    def advance(self, loads: Sequence[float], dt: float) -> None:
        """Step every leg from t_k to t_{k+1} with the held setpoints and the legs' loads (N) at t_k."""
        self.legs.advance(self.setpoints, loads, dt)

    def resolve(self, dt: float = 0.0) -> Solution:
        """FK of the legs' lengths from the last solution: the top plate's pose now (a fault, never a wrong pose).

        With ``dt`` (s) since the last resolve, FK starts where the last twist carries the last pose.
        J⁻¹ is kept while it is within some 1e−5 of J (so that `twist` refines it in two steps).
        """
        last = self.solution
        start = twist_start(last.pose, self._twist, dt) if dt > 0.0 else None
        self.solution = self.kinematics.forward(self.legs.lengths, last, start=start, contraction=1e-5)
        return self.solution

    def twist(self) -> Vec6:
        """The top plate's twist (ṗ, ω) in B of the legs' rates: J·twist = L̇ with J at the resolved pose itself.

        Solved by refining the lent J⁻¹'s answer against the fresh J until the residual is rounding
        (1e−14 of the rates); where three refinements do not get there, J⁻¹ has grown stale and is
        inverted anew at the pose (its condition checked again).
        """
        rates = self.legs.rates
        self._jac = jac = self.kinematics.jacobian(self.solution.pose)
        twist, converged = refined_twist(rates, jac, self.solution.inverse)
        if not converged:
            solution = self.solution
            self.solution = self.kinematics.solve(solution.pose, solution.iterations)
            twist = refined_twist(rates, jac, self.solution.inverse)[0]
        self._twist = twist
        return twist

    def executed(self) -> tuple[Pose2, Pose2, OutOfPlane]:
        """The IP's planar pose and exact planar rate at the resolved pose, and the pose's out-of-plane part."""
        pose: Pose3 = self.solution.pose
        planar, out_of_plane = self.mount.planar_pose(pose)
        return planar, self.mount.planar_rate(pose, self.twist()), out_of_plane

    def restore(self, setpoints: Lengths, solution: Solution, twist: Vec6, jac: Matrix6) -> None:
        """The twin where a compiled run of its samples left it (`rths_stewart.rig_twin.twin_samples`)."""
        self.setpoints, self.solution, self._twist, self._jac = setpoints, solution, twist, jac

    @property
    def last_twist(self) -> Vec6:
        """The twist of the last `twist`: where the next `resolve` starts FK from."""
        return self._twist

    @property
    def jac(self) -> Matrix6:
        """J at the resolved pose, as `twist` evaluated it."""
        return self._jac

    def leg_forces(self, wrench: Sequence[float]) -> Vec6:
        """The leg forces f (N) with Jᵀ·f = ``wrench`` (the legs' wrench on the plate at p, in B), J of `twist`."""
        w = (wrench[0], wrench[1], wrench[2], wrench[3], wrench[4], wrench[5])
        return refined_forces(w, self._jac, self.solution.inverse)
