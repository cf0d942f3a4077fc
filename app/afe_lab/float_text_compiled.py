"""The CSV writer of :mod:`afe_lab.float_text`, compiled: the same digits, one value at a
time in a compiled loop instead of some sixty numpy passes over a block.

Measured here (2026-12-23, a 100 s paper-sim1 run's two tables, 2.2 million values):
the numpy writer 250–350 ns of CPU a value (0.62 s), this one 115–150 ns (0.28 s).
The writer runs in a thread beside the simulation, and on this 2-vCPU machine it slowed
the run: ``Simulation.run`` of 100 s took 0.88 s alone, 1.19–1.23 s beside the numpy
writer, 0.92 s beside this one.

The arithmetic that decides is the numpy writer's own, compiled: the functions of
:mod:`afe_lab.float_digits` (no fused multiply-adds: numba does not contract without
``fastmath``), v · 10^(16−E) as a double-double (Dekker's exact product with 10^k as an
exactly rounded pair), the 15-, 16- and 17-digit candidates either side of v tested
against half the gap to v's neighbours; :func:`_shortest` repeats for one value what
:func:`afe_lab.float_text._shortest` does around them for an array, and keeps the
fewest digits that read back.  E comes from v's binary exponent and one
comparison instead of ``log10``, the gap from a table instead of ``np.spacing``; where E
can be one off, the double-double check corrects it, as it corrects ``log10``'s.  Values
the tests cannot decide (within 1e-12 of a threshold) and values outside
1e-280 … 1e280 are not printed here: :func:`format_cells_into` stops at them and
Python's ``repr`` prints them (:func:`afe_lab.float_text.format_rows`), so every byte
is ``repr``'s, as the numpy writer's are.  NaN and ±inf are printed here, as ``repr``
prints them.
"""

from __future__ import annotations

import math

import numpy as np

from .float_digits import dekker_scaled, nearest_candidate
from .model.jit import njit_kernel, njit_leaf

#: Bytes a value's text may take: sign, "0.000", 17 digits, ".0", "e-280", separator.
MAX_CELL_BYTES = 32
#: How far past the text's end a value may write (its digits are copied 16 at a time,
#: and the next value writes over them): the slack a buffer needs after its last value.
OVERRUN_BYTES = 40
#: The scratch for a value's digits: 17, and room for a copy of 16 from any of them.
DIGITS_BYTES = 33
_RANGE = 300  # 10^k for k = −300 … 300, index k + 300
_SMALL, _LARGE = 1e-280, 1e280
_INTEGER_LIMIT = 1e15
_ZERO, _MINUS, _DOT, _COMMA, _NEWLINE = 48, 45, 46, 44, 10


_dekker_scaled = njit_leaf(dekker_scaled)
_nearest_candidate = njit_leaf(nearest_candidate)


@njit_leaf
def _scaled(v: float, k: int, ten_hi: np.ndarray, ten_lo: np.ndarray) -> tuple[float, float]:
    """v · 10^k as a double-double (hi, lo), v > 0."""
    return _dekker_scaled(v, ten_hi[k + _RANGE], ten_lo[k + _RANGE])


#: 2^(f − 1075) by the biased exponent f of a float64: the gap to the next float above
#: a normal value whose exponent field is f.
_ULP = np.ldexp(1.0, np.arange(2048) - 1075)
_LOG10_2 = 0.30102999566398120
_MANTISSA = (1 << 52) - 1


@njit_leaf
def _shortest(v: float, bits: int, ten_hi: np.ndarray,
              ten_lo: np.ndarray) -> tuple[int, int, bool]:
    """(D₁₇, E, unsure) for v > 0 in range (``bits`` its float64 bit pattern): the
    digits ``repr`` prints, padded with zeros to 17, of the decimal D₁₇ · 10^(E − 16).

    E is found from the binary exponent e (2^e ≤ v): ⌊e log₁₀ 2⌋ or one more (one
    comparison with 10^k); where 10^k is not a float64 that can be one off, and the
    double-double test that follows corrects it, as it corrects ``log10``'s."""
    field = bits >> 52
    e10 = int(math.floor((field - 1023) * _LOG10_2))
    if v >= ten_hi[e10 + 1 + _RANGE]:
        e10 += 1
    hi, lo = _scaled(v, 16 - e10, ten_hi, ten_lo)
    over = hi > 1e17 or (hi == 1e17 and lo >= 0)
    under = hi < 1e16 or (hi == 1e16 and lo < 0)
    if over or under:
        e10 += (1 if over else 0) - (1 if under else 0)
        hi, lo = _scaled(v, 16 - e10, ten_hi, ten_lo)
    f = math.floor(hi)
    r = (hi - f) + lo
    fr = math.floor(r)
    d17 = int(f) + int(fr)
    r17 = r - fr
    half_gap = 0.5 * _ULP[field] * ten_hi[16 - e10 + _RANGE]
    below_factor = 0.5 if bits & _MANTISSA == 0 else 1.0  # a power of two
    c15, ok15, u15 = _nearest_candidate(d17, r17, half_gap, below_factor, 100)
    c16, ok16, u16 = _nearest_candidate(d17, r17, half_gap, below_factor, 10)
    c17, _, u17 = _nearest_candidate(d17, r17, half_gap, below_factor, 1)
    if ok15:
        out, unsure = c15 * 100, u15
    elif ok16:
        out, unsure = c16 * 10, u15 or u16
    else:
        out, unsure = c17, u15 or u16 or u17
    if out >= 100_000_000_000_000_000:  # 9.99… rounded up to 10.0…
        return 10_000_000_000_000_000, e10 + 1, unsure
    return out, e10, unsure


#: "00" … "99": the two ASCII digits of each number below 100.
_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode(), dtype=np.uint8).copy()


@njit_leaf
def _digits8_into(x: int, digits: np.ndarray, at: int) -> None:
    """The 8 ASCII digits of 0 ≤ x < 10^8 (zero-padded) at digits[at:] (four pairs,
    each from :data:`_PAIRS`; the divisions by constants are multiplications)."""
    a = x // 10_000
    b = x - a * 10_000
    a1 = a // 100
    a0 = a - a1 * 100
    b1 = b // 100
    b0 = b - b1 * 100
    digits[at], digits[at + 1] = _PAIRS[2 * a1], _PAIRS[2 * a1 + 1]
    digits[at + 2], digits[at + 3] = _PAIRS[2 * a0], _PAIRS[2 * a0 + 1]
    digits[at + 4], digits[at + 5] = _PAIRS[2 * b1], _PAIRS[2 * b1 + 1]
    digits[at + 6], digits[at + 7] = _PAIRS[2 * b0], _PAIRS[2 * b0 + 1]


@njit_leaf
def _digits16_into(x: int, digits: np.ndarray, at: int) -> None:
    """The 16 ASCII digits of 0 ≤ x < 10^16 (zero-padded) at digits[at:]."""
    high = x // 100_000_000
    _digits8_into(high, digits, at)
    _digits8_into(x - high * 100_000_000, digits, at + 8)


@njit_leaf
def _copy16(digits: np.ndarray, first: int, out: np.ndarray, at: int) -> None:
    """digits[first:first + 16] to out[at:]: always 16 bytes (a loop of known length,
    no branch), of which the caller keeps the ones it means and writes over the rest."""
    for j in range(16):
        out[at + j] = digits[first + j]


@njit_leaf
def _cell_into(v: float, bits: int, out: np.ndarray, at: int, ten_hi: np.ndarray,
               ten_lo: np.ndarray, digits: np.ndarray) -> int:
    """Write v as ``repr`` does (an integral value up to 1e15 as an integer) at
    out[at:] (``bits``: v's bit pattern), using ``digits`` (:data:`DIGITS_BYTES`) for its
    digits; the position after it, or −1 when ``repr`` must print it.  It may write
    bytes past that position (:data:`OVERRUN_BYTES`), for the next value to overwrite."""
    if v != v:
        out[at], out[at + 1], out[at + 2] = 110, 97, 110  # nan
        return at + 3
    a = abs(v)
    pos = at
    if v < 0:
        out[pos] = _MINUS
        pos += 1
    if a == math.inf:
        out[pos], out[pos + 1], out[pos + 2] = 105, 110, 102  # inf
        return pos + 3
    if a == math.floor(a) and a <= _INTEGER_LIMIT:
        if a == 0.0:
            out[at] = _ZERO  # "0", never "-0"
            return at + 1
        _digits16_into(int(a), digits, 0)
        first = 0
        while digits[first] == _ZERO:
            first += 1
        _copy16(digits, first, out, pos)
        return pos + 16 - first
    if a < _SMALL or a >= _LARGE:
        return -1
    d17, e10, unsure = _shortest(a, bits & 0x7FFF_FFFF_FFFF_FFFF, ten_hi, ten_lo)
    if unsure:
        return -1
    lead = d17 // 10**16  # 1 … 9
    digits[0] = _ZERO + lead
    _digits16_into(d17 - lead * 10**16, digits, 1)
    sig = 17  # the digits printed: up to the last non-zero one
    while digits[sig - 1] == _ZERO:
        sig -= 1
    if -4 <= e10 < 16:  # positional
        if e10 < 0:  # 0.000ddd
            out[pos], out[pos + 1], out[pos + 2] = _ZERO, _DOT, _ZERO
            out[pos + 3], out[pos + 4] = _ZERO, _ZERO
            pos += 1 - e10
            _copy16(digits, 0, out, pos)
            out[pos + 16] = digits[16]
            return pos + sig
        before = e10 + 1  # 1 … 16 digits, the point, the rest (or "0")
        _copy16(digits, 0, out, pos)
        out[pos + before] = _DOT
        if sig <= before:
            out[pos + before + 1] = _ZERO  # "….0"
            return pos + before + 2
        _copy16(digits, before, out, pos + before + 1)
        return pos + sig + 1
    out[pos] = digits[0]  # scientific: d.ddde±XX
    if sig > 1:
        out[pos + 1] = _DOT
        _copy16(digits, 1, out, pos + 2)
        pos += sig + 1
    else:
        pos += 1
    out[pos] = 101  # e
    out[pos + 1] = _MINUS if e10 < 0 else 43  # - or +
    exponent = abs(e10)
    pos += 2
    if exponent >= 100:
        out[pos] = _ZERO + exponent // 100
        exponent -= 100 * (exponent // 100)
        pos += 1
    out[pos], out[pos + 1] = _PAIRS[2 * exponent], _PAIRS[2 * exponent + 1]
    return pos + 2


@njit_kernel
def format_cells_into(flat: np.ndarray, bits: np.ndarray, start: int, width: int,
                      ten_hi: np.ndarray, ten_lo: np.ndarray, out: np.ndarray, at: int,
                      digits: np.ndarray) -> tuple[int, int]:
    """Write the cells ``flat[start:]`` (rows of ``width``; ``bits``: ``flat`` seen as
    int64), each followed by "," or, at the end of a row, a newline, into ``out`` from
    ``at`` (room for :data:`MAX_CELL_BYTES` a cell and :data:`OVERRUN_BYTES` more);
    (the index of the first cell not written, the position after the text).  It stops
    at a value ``repr`` must print.  ``digits``: :data:`DIGITS_BYTES` of scratch;
    ``ten_hi + ten_lo``: 10^k for k = −300 … 300."""
    pos = at
    for i in range(start, flat.shape[0]):
        end = _cell_into(flat[i], bits[i], out, pos, ten_hi, ten_lo, digits)
        if end < 0:
            return i, pos
        out[end] = _NEWLINE if (i + 1) % width == 0 else _COMMA
        pos = end + 1
    return flat.shape[0], pos
