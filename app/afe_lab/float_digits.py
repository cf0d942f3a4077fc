"""The two pieces of arithmetic that decide a float64's shortest decimal, shared by the
CSV writers (:mod:`afe_lab.float_text` in numpy, :mod:`afe_lab.float_text_compiled`
compiled): plain arithmetic that means the same on numpy arrays and on one value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

SPLIT = 134217729.0  # 2^27 + 1: Dekker's split of a float64 into two 26-bit halves
#: Half-width of the band around a test's threshold where ``repr`` decides.
BAND = 1e-12


def dekker_scaled(v: Any, b: Any, b_lo: Any) -> tuple[Any, Any]:
    """v · (b + b_lo) as a double-double (hi, lo), v > 0: Dekker's exact product of v and
    b, plus v · b_lo."""
    p = v * b
    c = SPLIT * v
    ah = c - (c - v)
    al = v - ah
    c = SPLIT * b
    bh = c - (c - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl + v * b_lo
    hi = p + e
    return hi, e - (hi - p)


def nearest_candidate(d17: Any, r17: Any, half_gap: Any, below_factor: Any,
                      scale: int) -> tuple[Any, Any, Any]:
    """The test of the two decimals with 17 − log₁₀ ``scale`` digits either side of v
    (``scale`` 100, 10 or 1: 15, 16 or 17 digits).  v sits at d17 + r17 units of its 17th
    digit (0 ≤ r17 < 1), ``half_gap`` is half the gap to the next float above in those
    units, ``below_factor`` · that the gap below (0.5 at a power of two, else 1).
    Returns (the one ``repr`` prints, in units of its own last digit; whether either
    reads back; whether the test is unsure).

    ``&``, ``|`` and ``logical_not``, not ``and``, ``or`` and ``not``: they mean the same
    on arrays and on one value, and compiled they leave no branch to mispredict."""
    below = d17 // scale
    r = (d17 - scale * below + r17) / scale
    gap_above = half_gap / scale
    gap_below = below_factor * half_gap / scale
    ok_below = r < gap_below
    ok_above = (1.0 - r) < gap_above
    unsure = (abs(r - gap_below) < BAND) | (abs((1.0 - r) - gap_above) < BAND) | \
        (ok_below & ok_above & (abs(r - 0.5) < BAND))
    up = ok_above & (np.logical_not(ok_below) | (r > 0.5))
    return below + up, ok_below | ok_above, unsure
