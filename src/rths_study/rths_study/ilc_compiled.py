"""ILC's work between trials compiled: the same IEEE operations in the same order, the same bits (MODEL.md §14).

ILC's trials spent most of their CPU not in the runs but between them: `identified_lag`'s six numpy
sums over 40 000-element temporaries for each of 501 delays, the learning step's pure-Python loops
over 40 001 values, and each pose encoded and decoded as its message carries it. Here each is one
compiled call, built from or checked against the definitions, which stay in `rths_comp.ilc`:
`learned` and `pose_to_fields` are those very functions compiled (`rths_engine.compiled`);
`lag_sums_all` writes the terms numpy's array operations wrote and adds them in numpy's pairwise
order (`rths_study.reductions`). No fused multiply-add, no fastmath; the tests compare each with the
Python/numpy definition bit for bit on a trial's data.

Numba's cache of `lag_sums_all` knows this file only: it inlines `reductions._block` and calls
`reductions.plan`, so a change there must touch this file (or clear its __pycache__) to recompile.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from rths_common.planar import pose_to_fields
from rths_comp.ilc import delays_tried, fitted_lag, learned
from rths_engine.compiled import compiled
from rths_study.reductions import BLOCK, Plan, _block, plan

Array = npt.NDArray[np.float64]
LANES = 6
"""`rths_comp.ilc.lag_sums`' sums, in its order: Σp_b², Σp_b·p_a, Σp_a², Σp_b·y, Σp_a·y, Σy²."""


@numba.njit(cache=True, error_model='numpy')
def _leaf_terms(c: Array, x: Array, n: int, lo: int, m: int, t: Array) -> None:  # pragma: no cover - compiled
    """The terms k = lo … lo+m−1 of delay n's sums into ``t`` (`LANES` rows): what `lag_sums`' numpy wrote.

    y = (x_{n+k+2} − 2.0·x_{n+k+1}) + x_{n+k} as numpy evaluates it, p_b = c_k − x_{n+k}, p_a = x_{n+k} − x_{n+k+1}.
    """
    for k in range(m):
        j = lo + k
        x_0, x_1, x_2 = x[n + j], x[n + j + 1], x[n + j + 2]
        y = (x_2 - 2.0 * x_1) + x_0
        p_b = c[j] - x_0
        p_a = x_0 - x_1
        t[0, k] = p_b * p_b
        t[1, k] = p_b * p_a
        t[2, k] = p_a * p_a
        t[3, k] = p_b * y
        t[4, k] = p_a * y
        t[5, k] = y * y


@numba.njit(cache=True, error_model='numpy')
def _delay_sums(c: Array, x: Array, n: int, tree: Plan, t: Array, sums: Array,
                out: Array) -> None:  # pragma: no cover - compiled
    """Delay n's six sums into ``out``, each by ``tree`` (`reductions.plan` of its length) as `reductions._planned`.

    One pass: each leaf's terms written once into ``t`` (in the cache), its six block sums, the halves added.
    """
    starts, lengths, steps, count = tree
    leaf, depth = 0, 0
    for k in range(count):
        if steps[k] == 0:
            _leaf_terms(c, x, n, starts[leaf], lengths[leaf], t)
            for i in range(LANES):
                sums[i, depth] = _block(t[i], 0, lengths[leaf])
            leaf, depth = leaf + 1, depth + 1
        else:
            depth -= 1
            for i in range(LANES):
                sums[i, depth - 1] = sums[i, depth - 1] + sums[i, depth]
    for i in range(LANES):
        out[i] = 0.0 + sums[i, 0]


@numba.njit(cache=True, error_model='numpy')
def lag_sums_all(c: Array, x: Array, count: int) -> Array:  # pragma: no cover - compiled
    """``[rths_comp.ilc.lag_sums(c, x, n) for n in range(count)]`` as a (count, 6) array, numpy's bits.

    ``c`` and ``x`` contiguous float64 of one length, ``count`` at most its length − 2 (`delays_tried`).
    """
    out = np.empty((count, LANES))
    t, sums = np.empty((LANES, BLOCK)), np.empty((LANES, 64))
    for n in range(count):
        _delay_sums(c, x, n, plan(len(x) - n - 2), t, sums, out[n])
    return out


def identified_lag(command: Array, measured: Array, t_x: float) -> tuple[float, float, float] | None:
    """`rths_comp.ilc.identified_lag` with its sums compiled (`lag_sums_all`): the same fit, the same bits."""
    x = np.ascontiguousarray(measured, dtype=np.float64)
    c = np.ascontiguousarray(command, dtype=np.float64)
    return fitted_lag(lag_sums_all(c, x, delays_tried(len(x), t_x)).tolist(), t_x)


_learned = compiled(learned, cache=True)


def learned_column(u: Array, error: Array, gain: float, a_1: float, a_2: float, alpha: float,
                   bound: float) -> list[float]:
    """`rths_comp.ilc.learned` compiled (14.1–14.3), over one DoF's columns of the last correction and error."""
    result: list[float] = _learned(np.ascontiguousarray(u, dtype=np.float64),
                                   np.ascontiguousarray(error, dtype=np.float64), gain, a_1, a_2, alpha, bound)
    return result


def recorded_fields(poses: Any) -> Any:  # noqa: ANN401 - compiled below; numpy arrays in and out
    """Each (x, y, φ) row's seven Pose doubles, as `pose_to_fields` gives them (rows per exchange)."""
    fields = np.empty((len(poses), 7))
    for j in range(len(poses)):
        x, y, z, q_x, q_y, q_z, q_w = pose_to_fields((poses[j, 0], poses[j, 1], poses[j, 2]))
        fields[j, 0], fields[j, 1], fields[j, 2], fields[j, 3] = x, y, z, q_x
        fields[j, 4], fields[j, 5], fields[j, 6] = q_y, q_z, q_w
    return fields


_recorded_fields = compiled(recorded_fields, cache=True)


def pose_fields(poses: Array) -> Array:
    """`recorded_fields` compiled (pose_to_fields compiled into it: math's sin and cos, libm's bits)."""
    result: Array = _recorded_fields(np.ascontiguousarray(poses, dtype=np.float64))
    return result


def warm() -> None:
    """Compile (or load from numba's cache) the three kernels for the signatures the trials call them with."""
    row = np.zeros(8)
    lag_sums_all(row, row, 2)
    learned_column(row, row, 1.0, 0.5, 0.25, 0.5, 1.0)
    pose_fields(np.zeros((2, 3)))
