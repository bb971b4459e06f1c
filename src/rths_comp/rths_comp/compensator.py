"""The compensator of a block that drives the actuator: three DoF of `rths_comp.compensation` (docs/MODEL.md §14).

The transfer block (`rths_transfer.block.TransferBlock`) and the rig's driver (`rths_stewart.rig.StewartRig`)
hold one: per exchange `command` turns the decoded q_IP(j) into c(j), and `measured` gives ATS the
executed q'_IP(j) of that exchange.
"""

from __future__ import annotations

from rths_common.euler import sample_time
from rths_common.params import Parameters
from rths_common.planar import Pose2
from rths_comp.compensation import ATS, ILC, CompConstants, CompState, comp_constants, comp_start, compensate, identify
from rths_comp.ilc import Correction, load_correction


def constants_of(params: Parameters) -> tuple[CompConstants, CompConstants, CompConstants]:
    """Each DoF's constants (x, y, φ; φ's differences wrapped) at the run's exchange period."""
    c = params.compensation
    t_x = params.run.dt_exchange
    x, y, phi = (comp_constants(c.method, c.model_f_n[i], c.model_zeta[i], c.model_delay[i], c.bandwidth[i],
                                c.lead_time[i], c.lead_order, c.ats_window, c.ats_warmup, c.ats_regularization,
                                c.ats_a0_min, c.ats_a0_max, c.ats_a1_max, c.ats_a2_max, t_x, i == 2, c.ilc_base)
                 for i in range(3))
    return x, y, phi


class Compensator:
    """c(j) from q_IP(j) per DoF; starts with every difference zero at q_IP(0), so c(0) = q_IP(0)."""

    __slots__ = ('constants', 'states', 'adaptive', 'method', 'correction', '_t_x')

    def __init__(self, params: Parameters, q_ip_0: Pose2) -> None:
        self.constants = constants_of(params)
        self.states: tuple[CompState, CompState, CompState] = (
            comp_start(q_ip_0[0], self.constants[0]), comp_start(q_ip_0[1], self.constants[1]),
            comp_start(q_ip_0[2], self.constants[2]))
        self.adaptive = self.constants[0][0] == ATS
        """ATS: `measured` identifies; the other methods need no measurement."""
        self._t_x = params.run.dt_exchange
        self.method = params.compensation.method
        self.correction: Correction | None = (load_correction(params.compensation.ilc_correction, params.run.exchanges)
                                              if self.constants[0][0] == ILC else None)
        """ILC's u(j) per DoF (x, y, φ), or None."""

    def command(self, j: int, q_ip: Pose2) -> Pose2:
        """c(j) of the decoded q_IP(j) (the exchanges in order, one call each)."""
        (kx, ky, kphi), (sx, sy, sphi) = self.constants, self.states
        u = (0.0, 0.0, 0.0) if self.correction is None else self.correction[j]
        cx, sx = compensate(q_ip[0], u[0], sx, kx)
        cy, sy = compensate(q_ip[1], u[1], sy, ky)
        cphi, sphi = compensate(q_ip[2], u[2], sphi, kphi)
        self.states = (sx, sy, sphi)
        return (cx, cy, cphi)

    def measured(self, j: int, c: Pose2, q_actual: Pose2) -> None:
        """ATS: the command c(j) sent and q'_IP(j) measured, into the coefficients used from c(j+1) on."""
        (kx, ky, kphi), (sx, sy, sphi) = self.constants, self.states
        t = sample_time(j, self._t_x)
        self.states = (identify(c[0], q_actual[0], t, sx, kx), identify(c[1], q_actual[1], t, sy, ky),
                       identify(c[2], q_actual[2], t, sphi, kphi))

    def coefficients(self) -> tuple[tuple[float, float, float], ...]:
        """ATS's (θ_0, θ_1, θ_2) per DoF as they stand (the nominal inverse's before the warm-up ends)."""
        return tuple((s[16], s[17], s[18]) for s in self.states)

    def report(self) -> dict[str, object]:
        """The method, and ATS's last coefficients per DoF (x, y, φ), for the run's summary."""
        if not self.adaptive:
            return {'method': self.method}
        return {'method': self.method, 'coefficients': dict(zip(('x', 'y', 'phi'), self.coefficients(), strict=True))}
