"""numpy arrays through the C library's maths, element by element: a result's last bits the same on every CPU.

numpy's own sin, arctan2, exp, … are SIMD code chosen by the CPU (on AVX-512 arctan2 differs from
libm's in some 8 % of arguments); the nodes and both engines compute with libm through `math`, so
what the analysis recomputes from a run's samples goes through `math` too (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def by_libm(function: Callable[..., float], *columns: Array) -> Array:
    """``function`` (one of `math`'s) of the columns' elements, one call per element, as a float64 array."""
    return np.fromiter(map(function, *(c.tolist() for c in columns)), np.float64, len(columns[0]))


__all__ = ['by_libm']
