"""Iterative learning control over repeated trials of the same excitation (docs/MODEL.md §14, `ilc`).

Within a trial the correction u(j) per DoF is a fixed feedforward added to the base compensator's
command (`compensate`: c = q_IP + y + u); between trials `learned` makes the next one from the last
trial's tracking error e = q_IP − q'_IP (14.1): u_{k+1} = clamp(Q[u_k + γ·L e_k], ±bound), L the
nominal lag's inverse by forward differences (14.2), Q a zero-phase first-order low-pass (14.3);
`identified_lag` fits the lag (f_n, ζ, delay) to a trial's command and motion (14.4), for the next.
Pure functions of floats; the files are .npy arrays of shape (exchanges, 3), read and written here only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rths_comp.errors import CorrectionFileError

Correction = Sequence[tuple[float, float, float]]
"""u(j) per exchange j, per DoF (x, y, φ)."""


def load_correction(path: str, exchanges: int) -> Correction:
    """The correction of ``compensation.ilc.correction``: zero everywhere for '' (the first trial)."""
    if not path:
        return [(0.0, 0.0, 0.0)] * exchanges
    try:
        array = np.load(Path(path), allow_pickle=False)
    except (OSError, ValueError) as err:
        raise CorrectionFileError(f'compensation.ilc.correction = {path!r}: cannot read it ({err})') from err
    if array.shape != (exchanges, 3) or array.dtype != np.float64:
        raise CorrectionFileError(f'compensation.ilc.correction = {path!r}: holds {array.dtype} of shape '
                                  f'{array.shape}, where this run needs float64 of shape ({exchanges}, 3) (one row '
                                  'per exchange: x, y, φ)')
    return [(float(r[0]), float(r[1]), float(r[2])) for r in array]


def save_correction(path: Path, correction: Sequence[Sequence[float]] | np.ndarray) -> None:
    """Write a correction (rows per exchange: x, y, φ) as the .npy that `load_correction` reads."""
    np.save(path, np.array(correction, dtype=np.float64), allow_pickle=False)


def zero_phase_lowpass(values: Sequence[float], alpha: float) -> list[float]:
    """The first-order low-pass y ← y + α·(v − y) forward from v(0), then backward from the end: no phase."""
    forward = []
    y = values[0]
    for v in values:
        y = y + alpha * (v - y)
        forward.append(y)
    out = [0.0] * len(forward)
    y = forward[-1]
    for j in range(len(forward) - 1, -1, -1):
        y = y + alpha * (forward[j] - y)
        out[j] = y
    return out


def model_inverse(error: Sequence[float], a_1: float, a_2: float) -> list[float]:
    """L e (14.2): the nominal lag's inverse of the error, e_j + a_1·(e_{j+1} − e_j) + a_2·(e_{j+2} − 2e_{j+1} + e_j).

    a_1, a_2 are the `inverse` method's weights (`comp_constants`); forward differences, as the trial
    is over: with N = 1 and no model delay it is the forward-Euler lag's exact inverse. Beyond the
    error's end its last value counts.
    """
    last = len(error) - 1
    out = []
    for j in range(last + 1):
        e_0, e_1, e_2 = error[j], error[min(j + 1, last)], error[min(j + 2, last)]
        out.append(e_0 + a_1 * (e_1 - e_0) + a_2 * ((e_2 - e_1) - (e_1 - e_0)))
    return out


def learned(u: Sequence[float], error: Sequence[float], gain: float, a_1: float, a_2: float, alpha: float,
            bound: float) -> list[float]:
    """One DoF's next correction (14.1): Q[u + γ·L e] clamped to ±bound, u(0) = 0 (the actuator starts at rest).

    ``error`` is the last trial's e = q_IP − q'_IP per exchange; ``alpha`` is Q's 2π·f_Q·T_x, 1 no filter.
    """
    step = model_inverse(error, a_1, a_2)
    raw = [u[j] + gain * step[j] for j in range(len(u))]
    filtered = zero_phase_lowpass(raw, alpha) if alpha < 1.0 else raw
    out = [-bound if v < -bound else bound if v > bound else v for v in filtered]
    out[0] = 0.0
    return out


IDENTIFY_MAX_DELAY = 0.05
"""s: the longest pure delay `identified_lag` tries (the issue's perturbed plants have up to 5 ms)."""


def identified_lag(command: np.ndarray, measured: np.ndarray, t_x: float) -> tuple[float, float, float] | None:
    """(f_n, ζ, delay in s) of the lag that best maps one DoF's command c to its motion x over a trial (14.4).

    The forward-Euler lag of §7 at T_x with a delay of n exchanges:
    x_{k+2} − 2x_{k+1} + x_k = b·(c_{k−n} − x_k) − a·(x_{k+1} − x_k), b = ω²T_x², a = 2ζω·T_x;
    (b, a) by least squares for each n up to `IDENTIFY_MAX_DELAY`, the n of the least residual.
    The 2×2 normal equations are written out (no linear-algebra library); sums are numpy's, over
    whole arrays in a fixed order (`lag_sums`; `fitted_lag` the rest). None where the DoF did not
    move enough to tell (or the fit is not a damped lag). Exact at N = 1; at N > 1 the lag runs
    between exchanges and the fit is the nearest lag at T_x.
    """
    x, c = np.asarray(measured, dtype=np.float64), np.asarray(command, dtype=np.float64)
    return fitted_lag([lag_sums(c, x, n) for n in range(delays_tried(len(x), t_x))], t_x)


def delays_tried(exchanges: int, t_x: float) -> int:
    """How many delays n = 0, 1, … `identified_lag` tries over a trial of ``exchanges``: up to `IDENTIFY_MAX_DELAY`."""
    return max(0, min(round(IDENTIFY_MAX_DELAY / t_x), exchanges - 3) + 1)


def lag_sums(c: np.ndarray, x: np.ndarray, n: int) -> tuple[float, float, float, float, float, float]:
    """The normal equations' sums of delay n (14.4): Σp_b², Σp_b·p_a, Σp_a², Σp_b·y, Σp_a·y, Σy², numpy's.

    y = x_{k+2} − 2x_{k+1} + x_k, p_b = c_{k−n} − x_k, p_a = x_k − x_{k+1} over the k both have.
    """
    y = x[n + 2:] - 2.0 * x[n + 1:-1] + x[n:-2]
    p_b = c[:len(c) - n - 2] - x[n:-2]
    p_a = x[n:-2] - x[n + 1:-1]
    return (float(np.sum(p_b * p_b)), float(np.sum(p_b * p_a)), float(np.sum(p_a * p_a)), float(np.sum(p_b * y)),
            float(np.sum(p_a * y)), float(np.sum(y * y)))


def fitted_lag(sums: Sequence[Sequence[float]], t_x: float) -> tuple[float, float, float] | None:
    """(f_n, ζ, delay in s) from each delay n's `lag_sums` (``sums[n]``): (b, a) solved, the least residual's (14.4)."""
    best: tuple[float, int, float, float] | None = None
    for n, (s_bb, s_ba, s_aa, r_b, r_a, s_yy) in enumerate(sums):
        det = s_bb * s_aa - s_ba * s_ba
        if not det > 0.0:
            continue
        b, a = (r_b * s_aa - r_a * s_ba) / det, (s_bb * r_a - s_ba * r_b) / det
        residual = s_yy - (b * r_b + a * r_a)
        if b > 0.0 and a >= 0.0 and (best is None or residual < best[0]):
            best = (residual, n, b, a)
    if best is None:
        return None
    _, n, b, a = best
    omega = math.sqrt(b) / t_x
    return omega / (2.0 * math.pi), a / (2.0 * omega * t_x), n * t_x


def lag_delay(f_n: float, zeta: float, delay: float) -> float:
    """The lag's delay at low frequency, 2ζ/ω + τ (14.5): the lead time `lead` needs to make up for it."""
    return 2.0 * zeta / (2.0 * math.pi * f_n) + delay
