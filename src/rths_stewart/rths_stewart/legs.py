"""The legs' servos of the joint-space twin, six at once, forward Euler at ΔT (docs/MODEL.md §13, §9).

`lag`: each leg length follows a second-order lag of its commanded length, as the Cartesian
twin's DoFs do (§7). `cascade`: the study's decentralised P-PI-PI, position P → velocity PI →
force PI, on a leg plant: moving mass m, viscous friction c, a drive whose force follows its
command with time constant τ and saturates at ±F_max, and the leg's load f (the leg force of
the statics, which pushes back on the leg's mass). With the force loop's zero on the drive's
pole (k_i,f = k_f/τ) the force loop is the first-order lag k_f/τ/(s + k_f/τ); with the velocity
PI's zero on the friction pole (k_i,v/k_v = c/m) and k_v = 2ζω·m, k_pos = ω/(2ζ), the outer
loops are exactly ω²/(s² + 2ζω·s + ω²): the defaults make the cascade the lag behind a 2000
rad/s force loop (docs/STEWART.md). Gravity on the legs is constant and left to the integrators.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

from rths_common.params import StewartParams

Six = tuple[float, float, float, float, float, float]
"""One value per leg."""
CascadeGains = tuple[float, float, float, float, float, float, float, float, float]
"""(k_pos, k_vel, k_i,vel, k_force, k_i,force, m, c, τ, F_max) of `legs_cascade_step`."""


def legs_lag_step(lengths: Six, rates: Six, commanded: Six, w2: float, two_zeta_w: float, dt: float) -> tuple[Six, Six]:
    """L̈ = ω²(L_c − L) − 2ζω·L̇ per leg, one forward-Euler step of both states (the loads do not move a lag)."""
    return ((lengths[0] + dt * rates[0], lengths[1] + dt * rates[1], lengths[2] + dt * rates[2],
             lengths[3] + dt * rates[3], lengths[4] + dt * rates[4], lengths[5] + dt * rates[5]),
            (_lag_rate(lengths[0], rates[0], commanded[0], w2, two_zeta_w, dt),
             _lag_rate(lengths[1], rates[1], commanded[1], w2, two_zeta_w, dt),
             _lag_rate(lengths[2], rates[2], commanded[2], w2, two_zeta_w, dt),
             _lag_rate(lengths[3], rates[3], commanded[3], w2, two_zeta_w, dt),
             _lag_rate(lengths[4], rates[4], commanded[4], w2, two_zeta_w, dt),
             _lag_rate(lengths[5], rates[5], commanded[5], w2, two_zeta_w, dt)))


def _lag_rate(length: float, rate: float, commanded: float, w2: float, d: float, dt: float) -> float:
    return rate + dt * (w2 * (commanded - length) - d * rate)


CascadeLeg = tuple[float, float, float, float, float]
"""One leg's (L, L̇, F, I_v, I_f)."""


def cascade_leg_step(state: CascadeLeg, commanded: float, load: float, k: CascadeGains, dt: float) -> CascadeLeg:
    """One forward-Euler step of one leg's P-PI-PI and plant, its force integrator held while saturated further."""
    length, rate, force, i_vel, i_force = state
    k_pos, k_vel, k_i_vel, k_force, k_i_force, m, c, tau, f_max = k
    e_v = k_pos * (commanded - length) - rate
    e_f = k_vel * e_v + i_vel - force
    u = k_force * e_f + i_force
    u_sat = f_max if u > f_max else -f_max if u < -f_max else u
    if u_sat == u or (u > f_max) != (e_f > 0.0):
        i_force += dt * k_i_force * e_f
    return (length + dt * rate, rate + dt * (force - c * rate - load) / m, force + dt * (u_sat - force) / tau,
            i_vel + dt * k_i_vel * e_v, i_force)


def legs_cascade_step(legs: tuple[CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg],
                 commanded: Six, loads: Six, k: CascadeGains,
                 dt: float) -> tuple[CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg, CascadeLeg]:
    """`cascade_leg_step` of every leg."""
    return (cascade_leg_step(legs[0], commanded[0], loads[0], k, dt),
            cascade_leg_step(legs[1], commanded[1], loads[1], k, dt),
            cascade_leg_step(legs[2], commanded[2], loads[2], k, dt),
            cascade_leg_step(legs[3], commanded[3], loads[3], k, dt),
            cascade_leg_step(legs[4], commanded[4], loads[4], k, dt),
            cascade_leg_step(legs[5], commanded[5], loads[5], k, dt))


def legs_lag_constants(p: StewartParams) -> tuple[float, float]:
    """(ω², 2ζω) of the legs' lag."""
    omega = 2.0 * math.pi * p.f_n
    return omega * omega, 2.0 * p.zeta * omega


def cascade_design(f_n: float, zeta: float, m_leg: float, c_leg: float, tau_drive: float,
                   k_force: float) -> tuple[float, float, float, float]:
    """(k_pos, k_vel, k_i,vel, k_i,force) that make the cascade ω²/(s² + 2ζω·s + ω²) behind a force lag τ/k_force.

    The defaults' design (docs/STEWART.md): k_pos = ω/(2ζ), k_vel = 2ζω·m, k_i,vel = k_vel·c/m (the
    velocity PI's zero on the friction pole), k_i,force = k_force/τ (the force PI's zero on the drive's pole).
    """
    omega = 2.0 * math.pi * f_n
    k_vel = 2.0 * zeta * omega * m_leg
    return omega / (2.0 * zeta), k_vel, k_vel * c_leg / m_leg, k_force / tau_drive


def cascade_gains(p: StewartParams) -> CascadeGains:
    """The cascade's gains and the leg plant's constants, in `CascadeGains`' order."""
    return (p.k_pos, p.k_vel, p.k_i_vel, p.k_force, p.k_i_force, p.m_leg, p.c_leg, p.tau_drive, p.f_drive_max)


class LegServo(Protocol):
    """Six legs: lengths (m) and rates (m/s) at t_k; `advance` steps them to t_{k+1}."""

    @property
    def lengths(self) -> Sequence[float]:
        """The legs' lengths (m)."""

    @property
    def rates(self) -> Sequence[float]:
        """The legs' rates (m/s)."""

    def advance(self, commanded: Sequence[float], loads: Sequence[float], dt: float) -> None:
        """One forward-Euler step with the commanded lengths (m) and the legs' loads (N) at t_k."""

    def drive_forces(self) -> Sequence[float]:
        """The force each leg's drive exerts (N); the lag has no drive, so it says the load it carries."""


def _six(values: Sequence[float]) -> Six:
    return (values[0], values[1], values[2], values[3], values[4], values[5])


class LagLegs:
    """L̈ = ω²(L_c − L) − 2ζω·L̇ per leg, both states by forward Euler, at rest at ``lengths`` (`legs_lag_step`)."""

    __slots__ = ('lengths', 'rates', '_w2', '_two_zeta_w', '_loads')

    def __init__(self, p: StewartParams, lengths: Sequence[float], loads: Sequence[float]) -> None:
        self._w2, self._two_zeta_w = legs_lag_constants(p)
        self.lengths: Six = _six(lengths)
        self.rates: Six = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._loads = _six(loads)

    def advance(self, commanded: Sequence[float], loads: Sequence[float], dt: float) -> None:
        """One step; the loads do not move a lag (an ideal position servo), they are only remembered."""
        self.lengths, self.rates = legs_lag_step(self.lengths, self.rates, _six(commanded), self._w2,
                                                 self._two_zeta_w, dt)
        self._loads = _six(loads)

    def drive_forces(self) -> Sequence[float]:
        """The loads of the last step: what an ideal position servo exerts."""
        return self._loads


class CascadeLegs:
    """P-PI-PI per leg on its plant; at rest at ``lengths`` carrying ``loads`` (every integrator pre-set to them).

    Per leg at t_k: v_ref = k_pos·(L_c − L); e_v = v_ref − L̇; F_ref = k_v·e_v + I_v; e_f = F_ref − F;
    u = k_f·e_f + I_f, saturated at ±F_max; then m·L̈ = F − c·L̇ − f_load, τ·Ḟ = u_sat − F, İ_v = k_i,v·e_v,
    İ_f = k_i,f·e_f (the force integrator holds while the drive is saturated further the same way:
    anti-windup), all by forward Euler from the state at t_k (`legs_cascade_step`).
    """

    __slots__ = ('state', '_gains')

    def __init__(self, p: StewartParams, lengths: Sequence[float], loads: Sequence[float]) -> None:
        self.state = tuple((lengths[i], 0.0, loads[i], loads[i], loads[i]) for i in range(6))
        self._gains = cascade_gains(p)

    @property
    def lengths(self) -> Six:
        """The legs' lengths (m)."""
        s = self.state
        return (s[0][0], s[1][0], s[2][0], s[3][0], s[4][0], s[5][0])

    @property
    def rates(self) -> Six:
        """The legs' rates (m/s)."""
        s = self.state
        return (s[0][1], s[1][1], s[2][1], s[3][1], s[4][1], s[5][1])

    @property
    def forces(self) -> Six:
        """The drives' forces (N)."""
        s = self.state
        return (s[0][2], s[1][2], s[2][2], s[3][2], s[4][2], s[5][2])

    def advance(self, commanded: Sequence[float], loads: Sequence[float], dt: float) -> None:
        """One step of every leg."""
        self.state = legs_cascade_step(self.state, _six(commanded), _six(loads), self._gains, dt)  # type: ignore[arg-type]

    def drive_forces(self) -> Sequence[float]:
        """The drives' forces (N)."""
        return self.forces


def leg_servo(p: StewartParams, lengths: Sequence[float], loads: Sequence[float]) -> LegServo:
    """The servo ``p.servo`` names, at rest at ``lengths`` under ``loads``."""
    if p.servo == 'cascade':
        return CascadeLegs(p, lengths, loads)
    return LagLegs(p, lengths, loads)
