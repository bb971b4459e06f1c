"""rths_common.norms.hypot is math.hypot to the bit, in Python and compiled (numba's own math.hypot is not)."""

from __future__ import annotations

import math
import random

from rths_common.compiled import compiled
from rths_common.norms import hypot

EDGES = (0.0, -0.0, 5e-324, 1e-310, 2.2250738585072014e-308, 1e-300, 0.5, 1.0, 3.0, 4.0, 1e300, 1.7e308,
         math.inf, -math.inf, math.nan)


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def test_hypot_is_math_hypot_bit_for_bit():
    rng = random.Random(20261220)
    pairs = [(a, b) for a in EDGES for b in EDGES]
    pairs += [(rng.uniform(-1e3, 1e3) * 10 ** rng.uniform(-12, 6), rng.uniform(-1e3, 1e3) * 10 ** rng.uniform(-12, 6))
              for _ in range(200_000)]
    fast = compiled(hypot)
    wrong = [(x, y) for x, y in pairs if not (same(hypot(x, y), math.hypot(x, y))
                                             and same(fast(x, y), math.hypot(x, y)))]
    assert not wrong, wrong[:5]
