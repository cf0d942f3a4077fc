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


def nearest_readable(below: Any, r: Any, half_gap: Any, gap_below: Any
                     ) -> tuple[Any, Any, Any]:
    """Of the decimals ``below`` and ``below + 1`` (in units of the last digit; v sits at
    below + r, 0 ≤ r < 1): the one ``repr`` prints, whether either reads back, unsure.
    ``&``, ``|`` and ``logical_not``, not ``and``, ``or`` and ``not``: they mean the same
    on arrays and on one value, and compiled they leave no branch to mispredict."""
    ok_below = r < gap_below
    ok_above = (1.0 - r) < half_gap
    unsure = (abs(r - gap_below) < BAND) | (abs((1.0 - r) - half_gap) < BAND) | \
        (ok_below & ok_above & (abs(r - 0.5) < BAND))
    up = ok_above & (np.logical_not(ok_below) | (r > 0.5))
    return below + up, ok_below | ok_above, unsure
