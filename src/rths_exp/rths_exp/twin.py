"""The experimental substructure's twin: couplings, beam and ground contact composed (MODEL.md §4, §5).

On a rig this is the prosthesis on its load cell: it receives the executed
interface motion q'_IP and answers with the measured interface wrench F_m.
"""

from __future__ import annotations

from rths_common.params import ContactParams, ExpParams
from rths_common.planar import Pose2, Wrench2
from rths_common.rates import BackwardDifference
from rths_exp.beam import Beam, Point
from rths_exp.contact import ContactPoint
from rths_exp.couplings import Couplings
from rths_exp.equilibrium import static_equilibrium


class ExperimentalTwin:
    """Per step: `measure` with q'_IP(t_k) gives F_m(t_k), then `advance`.

    The beam starts at its static equilibrium under the first executed pose; the
    couplings' damping uses the backward-difference rate of q'_IP (§4, §8).
    """

    __slots__ = ('initial_pose', 'beam', 'heel', 'toe', 'f_heel', 'f_toe', '_couplings', '_rate', '_acc')

    def __init__(self, p: ExpParams, contact: ContactParams, g: float, dt: float, q_actual_0: Pose2) -> None:
        self.initial_pose = static_equilibrium(q_actual_0, p, g)
        self.beam = Beam(p, g, self.initial_pose)
        self.heel, self.toe = ContactPoint(contact), ContactPoint(contact)
        self.f_heel: Point = (0.0, 0.0)
        self.f_toe: Point = (0.0, 0.0)
        self._couplings = Couplings(p)
        self._rate = BackwardDifference(dt)
        self._acc = (0.0, 0.0, 0.0)

    def measure(self, q_actual: Pose2) -> Wrench2:
        """F_m(t_k) for the executed pose at t_k; also the contact forces (`f_heel`, `f_toe`)."""
        beam = self.beam
        p_e, p_e_rate, heel, heel_v, toe, toe_v, sin_e, cos_e = beam.points()
        f_x, f_y, m_rot, f_ip = self._couplings.forces(q_actual, self._rate(q_actual), p_e, p_e_rate,
                                                       beam.phi, beam.vphi)
        self.f_heel = f_heel = self.heel.force(heel[0], heel[1], heel_v[0], heel_v[1])
        self.f_toe = f_toe = self.toe.force(toe[0], toe[1], toe_v[0], toe_v[1])
        self._acc = beam.accelerations((sin_e, cos_e), f_x, f_y, m_rot, f_heel, f_toe)
        return f_ip

    def advance(self, dt: float) -> None:
        """Step the beam from t_k to t_{k+1}."""
        self.beam.advance(self._acc, dt)
