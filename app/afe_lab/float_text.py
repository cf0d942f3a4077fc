"""float64 arrays as CSV text, vectorised: every value exactly as ``Trace.to_csv`` has
always written it (``repr`` of the float: the shortest decimal that reads back to the
same float64; an integral value of at most 1e15 as an integer, ``7`` not ``7.0``), in
numpy array operations instead of a Python call per value.

How.  For a finite v ≠ 0 with 10^E ≤ |v| < 10^(E+1), ``repr`` prints the fewest
digits p (1 … 17) of a decimal D · 10^(E−p+1) that reads back to v.  Only the two
p-digit decimals either side of v can; one that does lies within half the gap to v's
neighbouring float64 on its side (below a power of two that gap is half the gap
above); of two that do, the nearer is printed.  If any p ≤ 15 works, the 15-digit one
does, with trailing zeros (a shorter decimal within a hair of v is also the nearest
15-digit one); so three tests (15, 16, 17 digits) find every value's digits.
|v| · 10^(p−1−E) is computed in double-double arithmetic (Dekker's exact product, 10^k
as an exactly rounded pair of floats), to about 1e-15 of a unit of the last digit.  A
value whose test falls within 1e-12 of its threshold (an exact tie, a decimal
exactly halfway between two floats), and any value outside 1e-280 … 1e280 or not
finite, is printed by ``repr`` itself: the result is byte-for-byte the old writer's.

Text is assembled in a fixed template of byte columns per value: sign, leading "0",
digits before the point, point, zeros after it, digits after it, "0" of "…0.0",
exponent; each column is either a character or 0, and the zeros are dropped in one
step (``buf[buf != 0]``), keeping the order.  No scatter, no per-value Python.

Two writers, one algorithm.  A large table (from :data:`COMPILED_MIN_VALUES` values, a
long run's trace.csv) goes to the same tests compiled one value at a time
(:mod:`afe_lab.float_text_compiled`): about 0.28 s of CPU for a 100 s paper-sim1 run's
two tables against 0.62 s in numpy (2026-12-23), and the writer thread shares the
machine with the simulation.  A small one (a short run, the lab's downloads) stays in
numpy, which loads nothing compiled.  Tests hold both to ``repr``, byte for byte.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache

import numpy as np

from .float_digits import dekker_scaled, nearest_candidate

#: Above 1e15 an integral value is written like any other (repr, e.g. 2e+16).
INTEGER_LIMIT = 1e15
#: The vectorised path covers 1e-280 ≤ |v| < 1e280 (its scale factors stay finite).
_SMALL, _LARGE = 1e-280, 1e280
_EXP_RANGE = 300
#: Values formatted per block (the template of a block stays in the cache).
_BLOCK = 1 << 15
_POW10 = 10 ** np.arange(18, dtype=np.int64)
_ZERO = ord("0")
_ASCII_ZEROS = np.uint64(0x3030303030303030)
_ONE = np.uint64(1)


def _byte_mask(first: int, stop: int) -> list[int]:
    """Three little-endian words with 0xff in bytes first … stop−1 of their 24."""
    words = [0, 0, 0]
    for j in range(first, stop):
        words[j // 8] |= 0xFF << (8 * (j % 8))
    return words


#: Bytes of the first 16 digits before the point, by their count nb (0 … 17).
_MASK_BEFORE = np.array([_byte_mask(0, min(nb, 16))[:2] for nb in range(18)], dtype=np.uint64)
#: Bytes of the first 16 digits after the point, nb … sig−1, at index nb · 18 + sig.
_MASK_AFTER = np.array([_byte_mask(nb, min(max(nb, sig), 16))[:2] for nb in range(18)
                        for sig in range(18)], dtype=np.uint64)
#: Byte 0 the leading "0" (of "0.0…"), byte 1 the point, bytes 2 … 4 zeros after it,
#: at index leading_zero · 8 + has_point · 4 + zeros.
_MID = np.array([(_ZERO if lead else 0) | (ord(".") << 8 if point else 0)
                 | sum(_ZERO << (8 * (2 + k)) for k in range(z))
                 for lead in (0, 1) for point in (0, 1) for z in range(4)], dtype=np.uint64)
_MINUS = np.uint64(ord("-"))
_COMMA_WORD = np.uint64(ord(",") << 56)
_NEWLINE_WORD = np.uint64(ord("\n") << 56)
_DOT_ZERO = np.uint64(_ZERO << 8)


def _exponent_word(e: int) -> int:
    """"e±XX" (or "e±XXX") in bytes 2 … 6 of a little-endian word."""
    text = f"e{e:+03d}".encode()
    return sum(c << (8 * (2 + i)) for i, c in enumerate(text))


#: The exponent's text by E (index E + 300).
_EXPONENT = np.array([_exponent_word(e) for e in range(-_EXP_RANGE, _EXP_RANGE + 1)],
                     dtype=np.uint64)


@cache
def _powers_of_ten() -> tuple[np.ndarray, np.ndarray]:
    """(hi, lo) with hi + lo = 10^k to about 2^-106, for k = −300 … 300 (index k + 300)."""
    hi = np.empty(2 * _EXP_RANGE + 1)
    lo = np.empty(2 * _EXP_RANGE + 1)
    for i, k in enumerate(range(-_EXP_RANGE, _EXP_RANGE + 1)):
        exact = Fraction(10) ** k
        hi[i] = float(exact)
        lo[i] = float(exact - Fraction(hi[i]))
    return hi, lo


def _scaled(v: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """v · 10^k as a double-double (hi, lo), v > 0."""
    ph, pl = _powers_of_ten()
    return dekker_scaled(v, ph[k + _EXP_RANGE], pl[k + _EXP_RANGE])


def _shortest(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For v > 0 in the vectorised range: (D₁₇, E, unsure), D₁₇ the digits ``repr``
    prints, padded with zeros to 17, of the decimal D₁₇ · 10^(E − 16).

    One double-double product y = v · 10^(16−E) gives all three tests: the 15- and
    16-digit candidates are y/100 and y/10, split exactly into integer and fraction."""
    e10 = np.floor(np.log10(v)).astype(np.int64)
    hi, lo = _scaled(v, 16 - e10)
    # log10 can be one off next to a power of ten: then E ± 1 and y again
    over = (hi > 1e17) | ((hi == 1e17) & (lo >= 0))
    under = (hi < 1e16) | ((hi == 1e16) & (lo < 0))
    fix = np.flatnonzero(over | under)
    if fix.size:
        e10[fix] += over[fix].astype(np.int64) - under[fix]
        hi[fix], lo[fix] = _scaled(v[fix], 16 - e10[fix])
    f = np.floor(hi)
    r = (hi - f) + lo
    fr = np.floor(r)
    d17 = f.astype(np.int64) + fr.astype(np.int64)
    r17 = r - fr
    ph, _ = _powers_of_ten()
    half_gap = 0.5 * np.spacing(v) * ph[16 - e10 + _EXP_RANGE]
    power_of_two = (v.view(np.int64) & ((1 << 52) - 1)) == 0
    below_factor = np.where(power_of_two, 0.5, 1.0)
    c15, ok15, u15 = nearest_candidate(d17, r17, half_gap, below_factor, 100)
    c16, ok16, u16 = nearest_candidate(d17, r17, half_gap, below_factor, 10)
    c17, _, u17 = nearest_candidate(d17, r17, half_gap, below_factor, 1)
    out = np.where(ok15, c15 * 100, np.where(ok16, c16 * 10, c17))
    unsure = np.where(ok15, u15, np.where(ok16, u15 | u16, u15 | u16 | u17))
    carry = out >= _POW10[17]  # 9.99… rounded up to 10.0…
    return np.where(carry, _POW10[16], out), e10 + carry, unsure


def _digit_lanes(x: np.ndarray) -> np.ndarray:
    """The 8 decimal digits of x (< 10^8, int64) in the 8 bytes of a little-endian
    uint64, most significant first (SWAR: the four-digit halves in 32-bit lanes, then
    two-digit quarters in 16-bit lanes, then digits in bytes; every lane's product stays
    inside its lane)."""
    hi = x // 10_000
    v = (hi | ((x - hi * 10_000) << 32)).astype(np.uint64)
    q = ((v * np.uint64(5243)) >> np.uint64(19)) & np.uint64(0x0000007F0000007F)  # /100
    v = q | ((v - q * np.uint64(100)) << np.uint64(16))
    t = ((v * np.uint64(103)) >> np.uint64(10)) & np.uint64(0x000F000F000F000F)  # /10
    return t | ((v - t * np.uint64(10)) << np.uint64(8))


def _top_byte(w: np.ndarray) -> np.ndarray:
    """Index (0 … 7) of the highest non-zero byte of each word (> 0, bytes ≤ 9)."""
    return (np.frexp(w.astype(np.float64))[1] - 1) // 8


def _block_text(flat: np.ndarray, last_of_row: np.ndarray) -> bytes:
    """The text of consecutive cells ``flat``, each followed by "," or (where
    ``last_of_row``) a newline."""
    n = flat.shape[0]
    absv = np.abs(flat)
    # NaN and ±inf compare false with everything: they fall to the fallback
    with np.errstate(invalid="ignore"):
        integral = flat == np.trunc(flat)
    integral &= absv <= INTEGER_LIMIT
    zero = absv == 0.0
    regular = absv >= _SMALL
    regular &= absv < _LARGE
    regular &= ~integral
    fallback = ~(integral | regular)
    # integers take the same path (their shortest decimal is their own digits); zero
    # and the fallback values stand in as 1 until the end
    d17, e10, unsure = _shortest(np.where(zero | fallback, 1.0, absv))
    d17[zero] = 0
    fallback |= unsure

    # the 17 digits in two words and a digit (digit values; "0" is added later); the
    # digits printed (sig) end at the last non-zero one
    a16 = d17 // 10
    last = d17 - 10 * a16
    hi8 = a16 // 100_000_000
    r0, r1 = _digit_lanes(hi8), _digit_lanes(a16 - hi8 * 100_000_000)
    sig = np.where(last != 0, 17, np.where(r1 != 0, 9 + _top_byte(r1 | _ONE),
                                           np.where(r0 != 0, 1 + _top_byte(r0 | _ONE), 0)))
    w0, w1 = r0 + _ASCII_ZEROS, r1 + _ASCII_ZEROS

    # the layout, seven words per value: sign | digits before the point (nb ≤ 16) |
    # "0." and zeros after the point | digits after it (nb … sig−1) | the 17th digit,
    # the "0" of "….0", the exponent, the separator
    positional = regular & (e10 >= -4) & (e10 < 16)
    scientific = regular & ~positional
    small = positional & (e10 < 0)
    nb = np.where(integral, e10 + 1, np.where(positional, np.maximum(e10 + 1, 0), 1))
    nb[zero] = 0
    dot = positional | (scientific & (sig > 1))
    frac_zeros = np.where(small, -e10 - 1, 0)
    dot_zero = positional & (sig <= e10 + 1)  # an integral value above 1e15

    before = _MASK_BEFORE[nb]
    after = _MASK_AFTER[nb * 18 + sig]
    raw = bytearray(n * 56)
    buf = np.frombuffer(raw, dtype="<u8").reshape(n, 7)
    buf[:, 0] = (flat < 0) & ~zero
    buf[:, 0] *= _MINUS
    buf[:, 1] = w0 & before[:, 0]
    buf[:, 2] = w1 & before[:, 1]
    buf[:, 3] = _MID[(small | zero) * 8 + dot * 4 + frac_zeros]
    buf[:, 4] = w0 & after[:, 0]
    buf[:, 5] = w1 & after[:, 1]
    sep = np.where(last_of_row, _NEWLINE_WORD, _COMMA_WORD)
    buf[:, 6] = sep | ((last + _ZERO) * (sig == 17)).astype(np.uint64) | \
        (dot_zero * _DOT_ZERO) | (_EXPONENT[e10 + _EXP_RANGE] * scientific)
    rows = np.flatnonzero(fallback)
    if rows.size:  # the rare values repr must print, in the place of the digits
        texts = [scalar_text(v).encode("ascii") for v in flat[rows].tolist()]
        buf[rows] = 0
        buf[rows, 1:4] = np.array(texts, dtype="S24").view("<u8").reshape(rows.size, 3)
        buf[rows, 6] = sep[rows]
    return bytes(raw.translate(None, b"\0"))


def format_rows(values: np.ndarray, compiled: bool | None = None) -> bytes:
    """CSV text of a 2-D float array: "a,b,c\\n" per row, each value as
    :func:`scalar_text` writes it (see the module docstring).

    ``compiled``: format with the compiled writer (:mod:`afe_lab.float_text_compiled`)
    or with numpy; the same bytes either way.  By default the compiled one from
    :data:`COMPILED_MIN_VALUES` values on, when numba is on."""
    data = np.ascontiguousarray(values, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"format_rows takes a 2-D array, got shape {data.shape}")
    rows, width = data.shape
    if rows == 0 or width == 0:
        return b"\n" * rows
    flat = data.ravel()
    if compiled is None:
        compiled = flat.shape[0] >= COMPILED_MIN_VALUES and _compiled_writer_on()
    if compiled:
        return _compiled_rows(flat, width)
    out = []
    step = max(width, _BLOCK // width * width)  # whole rows per block
    for start in range(0, flat.shape[0], step):
        block = flat[start : start + step]
        last_of_row = np.zeros(block.shape[0], dtype=bool)
        last_of_row[width - 1 :: width] = True
        out.append(_block_text(block, last_of_row))
    return b"".join(out)


#: From this many values on, :func:`format_rows` uses the compiled writer (when numba
#: is on): below it, loading the compiled writer costs more than it saves, and a short
#: run (a 10 ms warm start) does not load it at all.
COMPILED_MIN_VALUES = 20_000
#: Values formatted per call of the compiled writer (its buffer: 32 bytes a value).
_COMPILED_BLOCK = 1 << 16


def _compiled_writer_on() -> bool:
    from .model.jit import JIT_ENABLED

    return JIT_ENABLED


def _compiled_rows(flat: np.ndarray, width: int) -> bytes:
    """:func:`format_rows` by :mod:`afe_lab.float_text_compiled`: the same bytes; the
    values it stops at (ties, outside 1e-280 … 1e280) printed by :func:`scalar_text`."""
    from . import float_text_compiled as kernel

    ten_hi, ten_lo = _powers_of_ten()
    step = max(width, _COMPILED_BLOCK // width * width)  # whole rows per block
    parts = []
    digits = np.zeros(kernel.DIGITS_BYTES, dtype=np.uint8)
    for first in range(0, flat.shape[0], step):
        block = flat[first : first + step]
        out = np.empty(block.shape[0] * kernel.MAX_CELL_BYTES + kernel.OVERRUN_BYTES,
                       dtype=np.uint8)
        i, pos = 0, 0
        while True:
            i, pos = kernel.format_cells_into(block, block.view(np.int64), i, width, ten_hi,
                                              ten_lo, out, pos, digits)
            if i == block.shape[0]:
                break
            text = scalar_text(float(block[i])).encode("ascii") + \
                (b"\n" if (i + 1) % width == 0 else b",")
            out[pos : pos + len(text)] = np.frombuffer(text, dtype=np.uint8)
            pos += len(text)
            i += 1
        parts.append(out[:pos].tobytes())
    return b"".join(parts)


def scalar_text(v: float) -> str:
    """One value as ``Trace.to_csv`` has always written it: ``repr``, or an integral
    value of at most 1e15 as an integer (the reference of :func:`format_rows`)."""
    if v != v or v in (float("inf"), float("-inf")) or v != int(v) or abs(v) > INTEGER_LIMIT:
        return repr(v)
    return f"{int(v)}"
