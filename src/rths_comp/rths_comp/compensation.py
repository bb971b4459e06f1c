"""Tracking compensation, per interface DoF: the equations of docs/MODEL.md §14 as pure functions of floats.

`compensate` turns the decoded q_IP(j) into the command c(j) the actuator gets; `identify` (ATS only)
takes the pair (c(j), q'_IP(j)) into its least-squares sums and the next coefficients. Both are
called by `rths_comp.Compensator` and compiled into the fast engine (`rths_engine.kernel`): `math`
only, tuples of floats, no linear-algebra library (the 3×3 solve is written out, `cholesky_solve3`).
"""

from __future__ import annotations

import math

from rths_common.rates import wrap_angle

NONE, INVERSE, LEAD, ATS, ILC = 0, 1, 2, 3, 4
METHODS = {'none': NONE, 'inverse': INVERSE, 'lead': LEAD, 'ats': ATS, 'ilc': ILC}
"""`compensation.method` by its code in `CompConstants`."""
PI = math.pi

CompConstants = tuple[int, float, float, float, float, bool, float, float, float, float, float, float, float,
                      float, float, float, float, float]
"""One DoF's (method, a_1, a_2, a_3, α, wrapped, λ, ρ, ϑ⁰_0, ϑ⁰_1, ϑ⁰_2, T_0, θ_0 min, θ_0 max, θ_1 max,
θ_2 max, warm-up (s), T_x), from `comp_constants`."""
CompState = tuple[float, float, float, float, float, float, float, float, float, float, float, float, float,
                  float, float, float, float, float, float]
"""One DoF's (q_{j−1}, ∇q_{j−1}, ∇²q_{j−1}, y_{j−1}, q_0, x_{j−1}, ∇x_{j−1}, R_00, R_01, R_02, R_11, R_12, R_22,
r_0, r_1, r_2, θ_0, θ_1, θ_2), from `comp_start`."""


def comp_constants(method: str, f_n: float, zeta: float, delay: float, bandwidth: float, lead_time: float,
                   order: int, window: float, warmup: float, regularization: float, a0_min: float, a0_max: float,
                   a1_max: float, a2_max: float, t_x: float, wrapped: bool, ilc_base: str = 'none') -> CompConstants:
    """One DoF's constants at the exchange period T_x (§14): the differences' weights, the low-pass, ATS's window.

    ``inverse``: a_1 = (2ζ/ω + τ)/T_x, a_2 = (1/ω² + 2ζτ/ω + τ²/2)/T_x², α = 2π·f_c·T_x; ``lead``:
    s = τ_L/T_x, a_1 = s, a_2 = s(s+1)/2, a_3 = s(s+1)(s+2)/6 up to the order, α = 1; ``ats``: the
    nominal inverse's normalised coefficients ϑ⁰, T_0 = 1/ω, α as inverse's; ``ilc``: those of ``ilc_base``
    (none, lead or inverse), the feedback within each trial; ``wrapped``: φ's differences wrap.
    """
    code = METHODS[method]
    base = METHODS[ilc_base] if code == ILC else code
    omega = 2.0 * math.pi * f_n
    a_1 = a_2 = a_3 = 0.0
    alpha = 2.0 * math.pi * bandwidth * t_x if base in (INVERSE, ATS) else 1.0
    if base == INVERSE:
        a_1 = (2.0 * zeta / omega + delay) / t_x
        a_2 = (1.0 / (omega * omega) + 2.0 * zeta * delay / omega + 0.5 * delay * delay) / (t_x * t_x)
    elif base == LEAD:
        s = lead_time / t_x
        a_1 = s
        a_2 = s * (s + 1.0) / 2.0 if order >= 2 else 0.0
        a_3 = s * (s + 1.0) * (s + 2.0) / 6.0 if order >= 3 else 0.0
    tau_omega = delay * omega
    return (code, a_1, a_2, a_3, alpha, wrapped, 1.0 - t_x / window, regularization, 1.0,
            2.0 * zeta + tau_omega, 1.0 + 2.0 * zeta * tau_omega + 0.5 * tau_omega * tau_omega, 1.0 / omega,
            a0_min, a0_max, a1_max, a2_max, warmup, t_x)


def comp_start(q_0: float, k: CompConstants) -> CompState:
    """The state before exchange 0: every difference zero (q_{−i} = q_0), no data, θ the nominal inverse's."""
    t_0 = k[11]
    return (q_0, 0.0, 0.0, 0.0, q_0, q_0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            k[8], k[9] * t_0, k[10] * t_0 * t_0)


def difference(value: float, last: float, wrapped: bool) -> float:
    """∇ of one DoF's value (§14), φ's wrapped into [−π, π] as in `rths_common.rates.backward_difference`."""
    d = value - last
    if wrapped and not -PI <= d <= PI:
        return wrap_angle(d)
    return d


def compensate(q: float, feedforward: float, s: CompState, k: CompConstants) -> tuple[float, CompState]:
    """c(j) from the decoded q_IP(j) of one DoF, and the state with q(j)'s differences (§14).

    c = q + y, y ← y + α·(Δ − y) (α = 1: y = Δ exactly); inverse and lead: Δ = a_1·∇q + a_2·∇²q + a_3·∇³q;
    ats: Δ = (θ_0 − 1)·(q − q_0) + θ_1·∇q/T_x + θ_2·∇²q/T_x² with the coefficients of `identify`; ilc:
    c = q + y + ``feedforward``, y its base's (lead, inverse; none: 0) and u(j) the learned correction
    (`rths_comp.ilc`; the other methods ignore it).
    """
    method, a_1, a_2, a_3, alpha, wrapped = k[0], k[1], k[2], k[3], k[4], k[5]
    d_1 = difference(q, s[0], wrapped)
    d_2 = d_1 - s[1]
    d_3 = d_2 - s[2]
    if method == ATS:
        t_x = k[17]
        delta = (s[16] - 1.0) * (q - s[4]) + s[17] * (d_1 / t_x) + s[18] * (d_2 / (t_x * t_x))
    else:
        delta = a_1 * d_1 + a_2 * d_2 + a_3 * d_3
    y = delta if alpha >= 1.0 else s[3] + alpha * (delta - s[3])
    c = q + y + feedforward if method == ILC else q + y
    return c, (q, d_1, d_2, y, s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13], s[14], s[15],
               s[16], s[17], s[18])


def cholesky_solve3(r_00: float, r_01: float, r_02: float, r_11: float, r_12: float, r_22: float, b_0: float,
                    b_1: float, b_2: float) -> tuple[float, float, float]:
    """The x of R·x = b for a symmetric positive definite 3×3 R (upper triangle given): Cholesky, in a fixed order."""
    l_00 = math.sqrt(r_00)
    l_10 = r_01 / l_00
    l_20 = r_02 / l_00
    l_11 = math.sqrt(r_11 - l_10 * l_10)
    l_21 = (r_12 - l_20 * l_10) / l_11
    l_22 = math.sqrt(r_22 - l_20 * l_20 - l_21 * l_21)
    z_0 = b_0 / l_00
    z_1 = (b_1 - l_10 * z_0) / l_11
    z_2 = (b_2 - l_20 * z_0 - l_21 * z_1) / l_22
    x_2 = z_2 / l_22
    x_1 = (z_1 - l_21 * x_2) / l_11
    x_0 = (z_0 - l_10 * x_1 - l_20 * x_2) / l_00
    return x_0, x_1, x_2


def clamp(value: float, low: float, high: float) -> float:
    """``value`` within [low, high], by comparisons alone (the same double in every engine, ±0 included)."""
    if value < low:
        return low
    if value > high:
        return high
    return value


def identify(c: float, x: float, t: float, s: CompState, k: CompConstants) -> CompState:
    """ATS (§14): the pair (c(j), q'_IP(j)) into the windowed sums; θ for c(j+1) on, bounded; else s as it is.

    φ = (x − q_0, T_0·∇x/T_x, T_0²·∇²x/T_x²), R ← λR + φφᵀ, r ← λr + φ·(c − q_0); ϑ solves
    (R + ρ·tr(R)/3·I)·ϑ = r + ρ·tr(R)/3·ϑ⁰; θ = (ϑ_0, T_0·ϑ_1, T_0²·ϑ_2) clamped. Before the warm-up
    ends, or while tr(R) = 0, θ stays the nominal inverse's.
    """
    if k[0] != ATS:
        return s
    lam, rho, t_0, t_x = k[6], k[7], k[11], k[17]
    q_0 = s[4]
    dx_1 = difference(x, s[5], k[5])
    dx_2 = dx_1 - s[6]
    p_0 = x - q_0
    p_1 = t_0 * (dx_1 / t_x)
    p_2 = (t_0 * t_0) * (dx_2 / (t_x * t_x))
    u = c - q_0
    r_00 = lam * s[7] + p_0 * p_0
    r_01 = lam * s[8] + p_0 * p_1
    r_02 = lam * s[9] + p_0 * p_2
    r_11 = lam * s[10] + p_1 * p_1
    r_12 = lam * s[11] + p_1 * p_2
    r_22 = lam * s[12] + p_2 * p_2
    b_0 = lam * s[13] + p_0 * u
    b_1 = lam * s[14] + p_1 * u
    b_2 = lam * s[15] + p_2 * u
    theta_0, theta_1, theta_2 = s[16], s[17], s[18]
    ridge = rho * ((r_00 + r_11 + r_22) / 3.0)
    if t >= k[16] and ridge > 0.0:
        v_0, v_1, v_2 = cholesky_solve3(r_00 + ridge, r_01, r_02, r_11 + ridge, r_12, r_22 + ridge,
                                        b_0 + ridge * k[8], b_1 + ridge * k[9], b_2 + ridge * k[10])
        theta_0 = clamp(v_0, k[12], k[13])
        theta_1 = clamp(t_0 * v_1, 0.0, k[14])
        theta_2 = clamp((t_0 * t_0) * v_2, 0.0, k[15])
    return (s[0], s[1], s[2], s[3], q_0, x, dx_1, r_00, r_01, r_02, r_11, r_12, r_22, b_0, b_1, b_2,
            theta_0, theta_1, theta_2)
