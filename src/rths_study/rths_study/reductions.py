"""A sweep's per-sample reductions compiled, with numpy's very additions in numpy's order: the same bits, one pass.

A cell's measures (`rths_study.measures.run_measures`) and the J-criteria's norms and peaks
(`rths_study.benchmark.criteria`) were some forty numpy operations over each DoF's 40 001
exchanges, each a pass over memory and a Python call. Here each DoF's are one compiled call:
numpy sums a contiguous float64 array pairwise (blocks of 128 summed by eight accumulators,
halves at multiples of eight); `_pairwise` is that sum, step for step, of the terms numpy's
operations would have written (each term the same IEEE operations: no fused multiply-add), so
every mean, RMS and standard deviation has numpy's bits, and a maximum has them in any order.
The tests compare each with numpy's own.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
BLOCK = 128
"""numpy's PW_BLOCKSIZE: below it, eight running sums; above, halves."""
TRACKING = ('deviation', 'rms_track', 'excursion_rms', 'rms_ref', 'peak_track', 'peak_ref', 'npc_energy')
"""The columns of `tracking`'s result, per DoF."""
NORMS = ('c_std', 'c_peak', 'track_std', 'track_peak', 'ref_std', 'ref_peak', 'disc_std', 'disc_peak',
         'beam_std', 'beam_peak')
"""The columns of `norms`' result, per DoF."""


SUM, SQUARED_FROM, SQUARED_DIFFERENCE, DIFFERENCE, DIFFERENCE_SQUARED_FROM, POWER, POWER_WRAPPED = range(7)
"""The terms `_pairwise` adds at k: a[k]; (a[k] − s)²; (a[k] − b[k])²; a[k] − b[k]; ((a[k] − b[k]) − s)²;
b[k]·(Δa[k]/s) with Δa[k] = a[k] − a[k−1] (Δa[0] = a[0] − a[0]), and the same with Δa wrapped to [−π, π)."""


@numba.njit(cache=True, error_model='numpy')
def _wrapped(d: float) -> float:  # pragma: no cover - compiled
    """``np.remainder(d + π, 2π) − π``: numpy's npy_remainder (fmod, then the divisor's sign).

    fmod's result is exact: a itself for |a| < 2π, a − 2π (exact, Sterbenz) for 2π ≤ a < 4π, the
    usual case of a step's difference; libm's fmod for the rest.
    """
    a, b = d + np.pi, 2 * np.pi
    if -b < a < b:
        mod = a
    elif b <= a < 2 * b:
        mod = a - b
    else:
        mod = np.fmod(a, b)
    if mod != 0.0:
        if (b < 0) != (mod < 0):
            mod += b
    else:
        mod = math.copysign(0.0, b)
    return mod - np.pi


@numba.njit(cache=True, error_model='numpy')
def _terms(kind: int, a: Array, b: Array, s: float, lo: int, n: int, out: Array) -> None:  # pragma: no cover
    """The n terms of a sum of ``kind`` (`SUM` …) from ``lo`` into ``out``: what numpy's array operations wrote.

    One loop per kind (the kind's test outside it), into a block's buffer that stays in the cache.
    """
    if kind == SUM:
        for k in range(n):
            out[k] = a[lo + k]
    elif kind == SQUARED_FROM:
        for k in range(n):
            d = a[lo + k] - s
            out[k] = d * d
    elif kind == SQUARED_DIFFERENCE:
        for k in range(n):
            d = a[lo + k] - b[lo + k]
            out[k] = d * d
    elif kind == DIFFERENCE:
        for k in range(n):
            out[k] = a[lo + k] - b[lo + k]
    elif kind == DIFFERENCE_SQUARED_FROM:
        for k in range(n):
            d = (a[lo + k] - b[lo + k]) - s
            out[k] = d * d
    else:
        for k in range(n):
            j = lo + k
            d = a[j] - a[j - 1] if j > 0 else a[0] - a[0]
            if kind == POWER_WRAPPED:
                d = _wrapped(d)
            out[k] = b[j] * (d / s)


@numba.njit(cache=True, error_model='numpy', inline='always')
def _block(t: Array, lo: int, n: int) -> float:  # pragma: no cover - compiled
    """Σ t[lo:lo+n], n ≤ `BLOCK`, as numpy adds it: one by one below eight, else eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += t[i]
        return float(res)
    r0, r1, r2, r3 = t[lo], t[lo + 1], t[lo + 2], t[lo + 3]
    r4, r5, r6, r7 = t[lo + 4], t[lo + 5], t[lo + 6], t[lo + 7]
    whole = n - n % 8
    for j in range(1, whole // 8):
        i = lo + 8 * j
        r0 += t[i]
        r1 += t[i + 1]
        r2 += t[i + 2]
        r3 += t[i + 3]
        r4 += t[i + 4]
        r5 += t[i + 5]
        r6 += t[i + 6]
        r7 += t[i + 7]
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(lo + whole, lo + n):
        res += t[i]
    return float(res)


Plan = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], int]
"""numpy's pairwise tree of a length (`plan`): its leaves' starts and lengths, its post-order steps, their count."""


@numba.njit(cache=True, error_model='numpy')
def plan(n: int) -> Plan:  # pragma: no cover - compiled
    """The tree numpy's DOUBLE_pairwise_sum (numpy/_core/src/umath/loops_utils.h.src) adds n values by.

    numpy recurses: a part longer than `BLOCK` is the sum of its halves (the first a multiple of
    eight long), a shorter one a leaf (`_block`). Walked once per length (numba's cache fails a
    recursive function), as the leaves in order and the steps: 0 a leaf's sum, 1 the last two added.
    """
    size = 2 * (n // 64 + 2)
    starts, lengths, steps = np.empty(size, np.int64), np.empty(size, np.int64), np.empty(2 * size, np.int64)
    at, span, stage = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64, np.int64)
    at[0], span[0], stage[0] = 0, n, 0
    depth, leaves, count = 1, 0, 0
    while depth:
        top = depth - 1
        start, length = at[top], span[top]
        if length <= BLOCK:
            starts[leaves], lengths[leaves], steps[count] = start, length, 0
            leaves, count, depth = leaves + 1, count + 1, depth - 1
            continue
        half = length // 2
        half -= half % 8
        if stage[top] < 2:  # the first half, then the second
            stage[top] += 1
            first = stage[top] == 1
            at[depth] = start if first else start + half
            span[depth], stage[depth] = half if first else length - half, 0
            depth += 1
        else:  # both halves summed: first + second
            steps[count] = 1
            count, depth = count + 1, depth - 1
    return starts, lengths, steps, count


@numba.njit(cache=True, error_model='numpy')
def _planned(t: Array, tree: Plan) -> float:  # pragma: no cover - compiled
    """Σ t by the tree `plan` made for its length: numpy's sum, from add's identity, 0."""
    starts, lengths, steps, count = tree
    sums = np.empty(64)
    leaf, depth = 0, 0
    for k in range(count):
        if steps[k] == 0:
            sums[depth] = _block(t, starts[leaf], lengths[leaf])
            leaf, depth = leaf + 1, depth + 1
        else:
            depth -= 1
            sums[depth - 1] = sums[depth - 1] + sums[depth]
    return 0.0 + float(sums[0])


@numba.njit(cache=True, error_model='numpy')
def _pairwise(kind: int, a: Array, b: Array, s: float, n: int, tree: Plan,
              work: Array) -> float:  # pragma: no cover - compiled
    """Σ of the first n terms of ``kind`` (`SUM` …), ``tree`` n's `plan`, as numpy's reduction adds them.

    The terms are written to ``work`` first (at least n long; one vectorised loop), then summed.
    """
    if kind == SUM:
        return _planned(a, tree)
    _terms(kind, a, b, s, 0, n, work)
    return _planned(work, tree)


@numba.njit(cache=True, error_model='numpy')
def total(a: Array) -> float:  # pragma: no cover - compiled
    """``np.sum(a)`` of a contiguous float64 array."""
    return _pairwise(SUM, a, a, 0.0, len(a), plan(len(a)), a)


@numba.njit(cache=True, error_model='numpy')
def peak(a: Array, b: Array, n: int) -> float:  # pragma: no cover - compiled
    """``np.max(np.abs(a[:n] − b[:n]))``, NaN if any is (numpy's maximum propagates it), NaN for no samples."""
    if n == 0:
        return math.nan
    out = 0.0
    for k in range(n):
        m = abs(a[k] - b[k])
        if math.isnan(m):
            return float(m)
        out = max(out, m)
    return out


@numba.njit(cache=True, error_model='numpy')
def excursion(a: Array, n: int) -> float:  # pragma: no cover - compiled
    """``np.max(np.abs(a[:n] − a[0]))``, NaN if any is, NaN for no samples."""
    if n == 0:
        return math.nan
    out, first = 0.0, a[0]
    for k in range(n):
        m = abs(a[k] - first)
        if math.isnan(m):
            return float(m)
        out = max(out, m)
    return out


@numba.njit(cache=True, error_model='numpy')
def std(a: Array, n: int, tree: Plan, work: Array) -> float:  # pragma: no cover - compiled
    """``np.std(a[:n])``: √(Σ(a − ā)²/n), ā = Σa/n, each sum pairwise (numpy's _var); ``tree`` n's `plan`."""
    mean = _pairwise(SUM, a, a, 0.0, n, tree, work) / n
    return math.sqrt(_pairwise(SQUARED_FROM, a, a, mean, n, tree, work) / n)


@numba.njit(cache=True, error_model='numpy')
def std_of_difference(a: Array, b: Array, n: int, tree: Plan, work: Array) -> float:  # pragma: no cover - compiled
    """``np.std(a[:n] − b[:n])``."""
    mean = _pairwise(DIFFERENCE, a, b, 0.0, n, tree, work) / n
    return math.sqrt(_pairwise(DIFFERENCE_SQUARED_FROM, a, b, mean, n, tree, work) / n)


@numba.njit(cache=True, error_model='numpy')
def rms(a: Array, b: Array, n: int, tree: Plan, work: Array) -> float:  # pragma: no cover - compiled
    """``np.sqrt(np.mean(np.square(a[:n] − b[:n])))``, NaN for no samples."""
    return math.sqrt(_pairwise(SQUARED_DIFFERENCE, a, b, 0.0, n, tree, work) / n) if n else math.nan


@numba.njit(cache=True, error_model='numpy')
def rms_from(a: Array, s: float, n: int, tree: Plan, work: Array) -> float:  # pragma: no cover - compiled
    """``np.sqrt(np.mean(np.square(a[:n] − s)))``, NaN for no samples."""
    return math.sqrt(_pairwise(SQUARED_FROM, a, a, s, n, tree, work) / n) if n else math.nan


@numba.njit(cache=True, error_model='numpy')
def energy(q: Array, f: Array, t_x: float, wrapped: bool, n: int, tree: Plan,
           work: Array) -> float:  # pragma: no cover - compiled
    """``np.sum(f * backward_rate(q, t_x, wrapped)) * t_x`` over n (`rths_analysis.analysis.backward_rate`)."""
    return _pairwise(POWER_WRAPPED if wrapped else POWER, q, f, t_x, n, tree, work) * t_x


@numba.njit(cache=True, error_model='numpy')
def tracking(run: Array, reference: Array, rows: npt.NDArray[np.int64], n: int, t_x: float,
             angle: int) -> Array:  # pragma: no cover - compiled
    """Per DoF the `TRACKING` numbers of `run_measures`, from a run's and its reference's `FastRun.signals`.

    ``rows``: the first rows of the run's disc, q_IP, q'_IP and f_d and of the reference's disc and q_IP;
    the reference's over the first ``n`` exchanges. deviation max|disc − disc_ref|, RMS of q_IP − q'_IP,
    RMS(q_IP − q_IP₀), RMS of q_ref − q'_IP, the two errors' peaks, and Σ f_d·ż_IP·ΔT with ż_IP
    `rths_analysis.analysis.backward_rate`'s (DoF ``angle``'s wrapped), as run_measures' numpy gave each.
    """
    n_run = run.shape[1]
    disc, q_ip, q_act, f_d, disc_ref, q_ref = rows
    out = np.empty((3, len(TRACKING)))
    tree_run, tree, work = plan(n_run), plan(n), np.empty(max(n_run, 1))
    for i in range(3):
        c, m, r = run[q_ip + i], run[q_act + i], reference[q_ref + i]
        out[i, 0] = peak(run[disc + i], reference[disc_ref + i], n)
        out[i, 1], out[i, 4] = rms(c, m, n_run, tree_run, work), peak(c, m, n_run)
        out[i, 2] = rms_from(c, c[0], n_run, tree_run, work) if n_run else math.nan
        out[i, 3], out[i, 5] = rms(r, m, n, tree, work), peak(r, m, n)
        out[i, 6] = energy(c, run[f_d + i], t_x, i == angle, n_run, tree_run, work)
    return out


@numba.njit(cache=True, error_model='numpy')
def norms(c: Array, m: Array, ref: Array, disc: Array, disc_ref: Array, beam: Array,
          beam_ref: Array) -> Array:  # pragma: no cover - compiled
    """Per DoF (rows of shape (3, n)) the `NORMS` of the J-criteria, as benchmark's _scales and numpy gave them.

    Std and excursion of the command, std and peak of the tracking error, of the error against the
    reference, of the disc's and the beam's deviations. The command's excursion is max|c − c₀|.
    """
    n = c.shape[1]
    out = np.empty((3, len(NORMS)))
    tree, work = plan(n), np.empty(max(n, 1))
    for i in range(3):
        out[i, 0], out[i, 1] = std(c[i], n, tree, work), excursion(c[i], n)
        for j, (a, b) in enumerate(((m, c), (m, ref), (disc, disc_ref), (beam, beam_ref))):
            out[i, 2 + 2 * j], out[i, 3 + 2 * j] = std_of_difference(a[i], b[i], n, tree, work), peak(a[i], b[i], n)
    return out


def warm(criteria: bool = True) -> None:
    """Load `tracking` and (``criteria``) `norms` from numba's cache (~8 ms each), before a pool forks its workers."""
    rows = np.zeros((3, 2))
    tracking(rows, rows, np.zeros(6, dtype=np.int64), 2, 1.0, 2)
    if criteria:
        norms(rows, rows, rows, rows, rows, rows, rows)
