"""The RTHS benchmark's evaluation criteria J1–J9 and the frequency evaluation index, carried over to this loop.

docs/ANALYSIS.md ("Benchmark criteria") says which J is which, in the benchmark paper's and its
official evaluation code's conventions, and how each is carried over from the benchmark's
three-storey frame (the first floor at the interface) to the disc, the interface and the foot.
Every function takes plain arrays sampled ``dt`` apart, so a bag and the fast engine alike can use them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numba
import numpy as np
import numpy.typing as npt

from rths_common.params import DOFS
from rths_engine.fast import FastRun
from rths_study import reductions

if TYPE_CHECKING:
    from rths_analysis.rundata import RunData

Array = npt.NDArray[np.float64]
DELAY_WINDOW_S = 0.2
"""J1 searches lags up to this (the official code: 50 samples at 4096 Hz, 12 ms; this actuator lags ~22 ms)."""
FEI_POWER = 2
"""The weighting exponent l of the frequency evaluation index."""


def _overlaps(command: Array, executed: Array, lags: npt.NDArray[np.int64]) -> tuple[Array, ...]:
    """Per lag k: Σ e[i]·c[i−k], and Σ e, Σ e² over i ≥ k, Σ c, Σ c² over i < N − k (N = len, both mean-free).

    The cross sum by an FFT only as long as the signal plus the longest lag (a fifth of a full
    linear correlation's), the others by running sums (`_running_sums`).
    """
    from scipy.fft import irfft, next_fast_len, rfft  # noqa: PLC0415 - scipy loads slowly

    size = next_fast_len(len(command) + int(lags[-1]) + 1, real=True)
    spectrum = rfft(executed, size)
    spectrum *= np.conj(rfft(command, size))
    cross = irfft(spectrum, size)[lags]
    e_sum, e_sq, c_sum, c_sq = _running_sums(command, executed, int(lags[-1]))
    return cross, e_sum, e_sq, c_sum, c_sq


@numba.njit(cache=True)
def _running_sums(c: Array, e: Array, last: int) -> Array:  # pragma: no cover - compiled
    """Σ e and Σ e² from the end down to i = k, Σ c and Σ c² from the start up to i = N−1−k, for k = 0…last.

    The very additions, in the very order, of numpy's cumulative sums (``np.cumsum(e[::-1])[::-1][k]``,
    ``np.cumsum(c)[N−1−k]``), so the same bits; the four chains in one pass, a tenth of their time.
    """
    n = len(c)
    out = np.empty((4, last + 1))
    se, se2, sc, sc2 = e[n - 1], e[n - 1] * e[n - 1], c[0], c[0] * c[0]
    for j in range(n):
        if j > 0:
            se += e[n - 1 - j]
            se2 += e[n - 1 - j] * e[n - 1 - j]
            sc += c[j]
            sc2 += c[j] * c[j]
        k = n - 1 - j
        if k <= last:
            out[0, k], out[1, k], out[2, k], out[3, k] = se, se2, sc, sc2
    return out


def warm(criteria: bool = True) -> None:
    """Load `reductions` and (``criteria``) scipy's FFT and the compiled `_running_sums` into this process, once.

    A sweep's pool calls it before it forks its workers, which then share them (each worker
    loading them itself took some 0.5 s of CPU); a worker started otherwise calls it first. A
    sweep without the criteria does not load scipy (0.27 s of CPU, 8 ms a cell of a 32-cell sweep).
    """
    reductions.warm(criteria)
    if criteria:
        import scipy.fft  # noqa: F401, PLC0415 - scipy loads slowly: only where criteria are computed

        _running_sums(np.zeros(2), np.zeros(2), 0)


def delays(command: Array, executed: Array, dt: float, window: float = DELAY_WINDOW_S) -> tuple[float, float]:
    """(J1, the least-squares delay of docs/ANALYSIS.md) in s, from one set of overlap sums; NaN if c is still.

    J1, as the benchmark's code: the lag k·dt in [0, window] maximising Pearson's
    r(executed[k:], command[:N−k]). The least-squares delay: the lag minimising the mean of
    (executed[i] − command[i−k])² over the overlap, refined by a parabola (rths analyze's delay).
    """
    n = len(command)
    if n < 3 or not np.any(command - command[0]):
        return math.nan, math.nan
    offset = float(command.mean())  # offsets out: no cancellation in the sums below
    c, e = command - offset, executed - offset
    lags = np.arange(min(round(window / dt), n - 2) + 1)
    m = (n - lags).astype(np.float64)
    cross, e_sum, e_sq, c_sum, c_sq = _overlaps(c, e, lags)
    covariance = cross - e_sum * c_sum / m
    variance = (e_sq - e_sum ** 2 / m) * (c_sq - c_sum ** 2 / m)
    with np.errstate(invalid='ignore', divide='ignore'):
        r = np.where(variance > 0, covariance / np.sqrt(np.where(variance > 0, variance, 1.0)), -np.inf)
    error = (e_sq + c_sq - 2 * cross) / m
    best = int(np.argmin(error))
    shift = 0.0
    if 0 < best < len(error) - 1:
        curvature = error[best - 1] - 2 * error[best] + error[best + 1]
        shift = 0.5 * (error[best - 1] - error[best + 1]) / curvature if curvature > 0 else 0.0
    return float(lags[int(np.argmax(r))] * dt), float((lags[best] + shift) * dt)


def correlation_delay(command: Array, executed: Array, dt: float, window: float = DELAY_WINDOW_S) -> float:
    """J1 (s) alone; see `delays`."""
    return delays(command, executed, dt, window)[0]


def _normalised(value: float, scale: float) -> float:
    """The benchmark's normalised RMS or peak in %, NaN for a still signal (both from `reductions.norms`).

    An error's std (peak) over the signal's std (its excursion max|signal − signal₀|, ``scale``)·100.
    """
    return 100.0 * value / scale if scale > 0 else math.nan


def _scales(signal: Array) -> tuple[float, float]:
    """The denominators of J2–J9 (`_normalised`) of a signal: std(signal), its excursion max|signal − signal₀|."""
    return float(np.std(signal)), float(np.max(np.abs(signal - signal[0])))


class ReferenceScales:
    """The reference run's scales of J4–J9 (`_scales` of q_IP, the disc, the beam per DoF), once per length.

    What the criteria of every run against one reference read of the reference alone: a sweep's
    cells that share a reference share these too (arrays of shape (samples, 3), as `criteria`'s).
    """

    def __init__(self, q_ref: Array, disc_ref: Array, beam_ref: Array) -> None:
        self.signals = (q_ref, disc_ref, beam_ref)
        self._by_length: dict[int, tuple[tuple[tuple[float, float], ...], ...]] = {}
        self._kept: dict[tuple[str, int], list[float]] = {}

    def kept(self, name: str, n: int, scale: Callable[[Array], float]) -> list[float]:
        """Another measure's scale of the reference's q_IP per DoF over ``n`` samples, computed once by its ``name``."""
        if (name, n) not in self._kept:
            self._kept[name, n] = [scale(row) for row in np.ascontiguousarray(self.signals[0][:n].T)]
        return self._kept[name, n]

    def at(self, n: int) -> tuple[tuple[tuple[float, float], ...], ...]:
        """Per signal (q_IP, disc, beam), per DoF: (std, excursion) over the first ``n`` samples."""
        if n not in self._by_length:
            self._by_length[n] = tuple(tuple(_scales(row) for row in np.ascontiguousarray(a[:n].T))
                                       for a in self.signals)
        return self._by_length[n]


def _endpoints_out(signal: Array) -> Array:
    """The signal less the line through its first and last samples: a run's span need not be a whole period."""
    ramp = np.linspace(signal[0], signal[-1], len(signal))
    return signal - ramp


def frequency_evaluation_index(command: Array, executed: Array, dt: float,
                               power: int = FEI_POWER) -> tuple[float, float, float, float]:
    """(amplitude A₀, phase φ (rad), equivalent delay δ (s), equivalent frequency f_eq (Hz)) of the tracking.

    FEI = Σ_j (X_m(f_j)/X_c(f_j))·|X_c(f_j)|^l / Σ_j |X_c(f_j)|^l, the transfer ratio averaged with the
    command's spectrum as weight, f_eq = Σ_j |X_c|^l·f_j / Σ_j |X_c|^l, A₀ = |FEI|, φ = arg FEI,
    δ = −φ/(2π·f_eq); spectra of each signal less the line through its ends, DC left out (docs/ANALYSIS.md).
    """
    if len(command) < 3:
        return math.nan, math.nan, math.nan, math.nan
    from scipy.fft import rfft  # noqa: PLC0415 - scipy loads slowly

    x_c, x_m = rfft(_endpoints_out(command))[1:], rfft(_endpoints_out(executed))[1:]
    f = np.fft.rfftfreq(len(command), dt)[1:]
    weight_c = np.abs(x_c) ** power
    total = float(weight_c.sum())
    if total <= 0:
        return math.nan, math.nan, math.nan, math.nan
    useful = weight_c > 0
    if useful.all():  # as a rule: the same numbers, in the same order, without three copies
        fei = complex(np.sum(x_m / x_c * weight_c) / total)
    else:
        fei = complex(np.sum(x_m[useful] / x_c[useful] * weight_c[useful]) / total)
    f_eq = float(np.sum(weight_c * f) / total)
    phase = math.atan2(fei.imag, fei.real)
    return abs(fei), phase, -phase / (2 * math.pi * f_eq), f_eq


def criteria(q_ip: Array, q_actual: Array, q_ref: Array, disc: Array, disc_ref: Array, beam: Array,
             beam_ref: Array, dt: float, scales: ReferenceScales | None = None) -> dict[str, float]:
    """J1–J9 per DoF (J1 in ms, the others in %), the FEI's amplitude, phase (rad) and delay (ms), the delay (ms).

    Arrays of shape (samples, 3): the command q_IP, the executed q'_IP, the reference run's command,
    the disc's and the beam's poses in the run and in its reference; the run's arrays may be
    longer than the reference's (and the reverse): both are cut to the samples they share.
    ``scales``: the reference's own (`ReferenceScales` of these q_ref, disc_ref, beam_ref), if kept.
    """
    n = min(len(q_ip), len(q_ref))
    reference = (scales or ReferenceScales(q_ref, disc_ref, beam_ref)).at(n)
    # per DoF contiguous rows (free for FastRun's signals): numpy is several times faster on them than on
    # a column's strided view
    q_ip, q_actual, q_ref, disc, disc_ref, beam, beam_ref = (np.ascontiguousarray(a[:n].T) for a in (
        q_ip, q_actual, q_ref, disc, disc_ref, beam, beam_ref))
    out: dict[str, float] = {}
    numbers = reductions.norms(q_ip, q_actual, q_ref, disc, disc_ref, beam, beam_ref)  # one compiled pass
    for i, dof in enumerate(DOFS):
        c, m = q_ip[i], q_actual[i]
        (ref_std, ref_peak), (disc_std, disc_peak), (beam_std, beam_peak) = (s[i] for s in reference)
        j1, least_squares = delays(c, m, dt)
        out[f'J1_{dof}'], out[f'delay_ms_{dof}'] = 1e3 * j1, 1e3 * least_squares
        c_std, c_peak, track_std, track_peak, against_std, against_peak, disc_error_std, disc_error_peak, \
            beam_error_std, beam_error_peak = (float(v) for v in numbers[i])
        out[f'J2_{dof}'] = _normalised(track_std, c_std)
        out[f'J3_{dof}'] = _normalised(track_peak, c_peak)
        out[f'J4_{dof}'] = _normalised(against_std, ref_std)
        out[f'J5_{dof}'] = _normalised(against_peak, ref_peak)
        out[f'J6_{dof}'] = _normalised(disc_error_std, disc_std)
        out[f'J7_{dof}'] = _normalised(beam_error_std, beam_std)
        out[f'J8_{dof}'] = _normalised(disc_error_peak, disc_peak)
        out[f'J9_{dof}'] = _normalised(beam_error_peak, beam_peak)
        amplitude, phase, delay, _ = frequency_evaluation_index(c, m, dt)
        out[f'fei_amplitude_{dof}'], out[f'fei_phase_{dof}'], out[f'fei_delay_ms_{dof}'] = amplitude, phase, 1e3 * delay
    return out


def reference_scales(reference: FastRun) -> ReferenceScales:
    """The `ReferenceScales` of a fast-engine reference run, for `of_runs` of every run against it."""
    return ReferenceScales(reference.block('q_ip_x'), reference.block('x_num'), reference.block('x_exp'))


def of_runs(run: FastRun, reference: FastRun, scales: ReferenceScales | None = None) -> dict[str, float]:
    """`criteria` of a fast-engine run against its reference run (J4–J9 NaN when the reference diverged).

    ``scales``: the reference's `reference_scales`, kept by a caller that compares many runs with it.
    """
    out = criteria(run.block('q_ip_x'), run.block('q_ip_actual_x'), reference.block('q_ip_x'), run.block('x_num'),
                    reference.block('x_num'), run.block('x_exp'), reference.block('x_exp'),
                    run.dt * run.exchange_every, scales)
    if reference.diverged:
        out.update({k: math.nan for k in out if k[:2] in ('J4', 'J5', 'J6', 'J7', 'J8', 'J9')})
    return out


def of_bags(run: RunData, reference: RunData) -> dict[str, float]:
    """`criteria` of a recorded run (e.g. `rths analyze`'s, from its bag) against its reference run's bag."""
    if len(run.t) < 2:
        raise ValueError(f'{run.name}: fewer than two samples')
    return criteria(run.q_ip, run.q_ip_actual, reference.q_ip, run.disc, reference.disc, run.beam, reference.beam,
                    float(run.t[1] - run.t[0]))
