"""numba kernels that read whitespace-separated decimal numbers (the number blocks of the text
formats), several times faster than numpy's text parser and exactly as Python's ``float`` and
``int`` read them. Imported on first use, so that reading other formats does not load numba.

Floats: a word ``[+-]digits[.digits][(e|E)[+-]digits]`` with at most 19 significant digits is
converted by Clinger's fast path (mantissa ≤ 2⁵³ and |exponent| ≤ 22: one correctly rounded
multiplication or division by an exact power of ten) or else by the Eisel-Lemire algorithm
(D. Lemire, "Number Parsing at a Gigabyte per Second", Software: Practice and Experience 51,
2021; N. Mushtak and D. Lemire, "Fast number parsing without fallback", 2023): the 128-bit
truncated product of the mantissa with 5^q, which decides the correctly rounded double in every
case it accepts. Words it does not vouch for (more than 19 significant digits, subnormal or
overflowing results, ``nan``, ``inf``, ``1.0D+00``...) are handed back to Python's ``float``, so
the result is always bit for bit what ``float(word)`` gives, or an error if ``float`` refuses.
"""

import functools

import numpy as np

from .._jit import njit, njit_inline

# ----------------------------------------------------------------------------------------------
# 128-bit truncated powers of five, 5^q for q in [Q_MIN, Q_MAX] (fast_float's table, computed)
# ----------------------------------------------------------------------------------------------
Q_MIN = -342
Q_MAX = 308


@functools.cache
def powers_of_five():
    """(hi, lo) uint64 arrays: the top 128 bits of 5^q (q ≥ 0, truncated) or of 2^b / 5^−q
    (q < 0, rounded up), normalised so that bit 127 is set. Computed on first use (46 ms of
    big-integer arithmetic that a process reading no text file should not pay at import)."""
    hi = np.empty(Q_MAX - Q_MIN + 1, np.uint64)
    lo = np.empty_like(hi)
    top = 1 << 128
    for k, q in enumerate(range(Q_MIN, Q_MAX + 1)):
        if q < 0:
            p5 = 5**-q
            z = p5.bit_length() if p5 & (p5 - 1) else p5.bit_length() - 1  # 2^z ≥ 5^−q
            b = z + 127 if q >= -27 else 2 * z + 128
            c = 2**b // p5 + 1
            while c >= top:
                c //= 2
        else:
            c = 5**q
            c <<= max(0, 127 - (c.bit_length() - 1))
            c >>= max(0, c.bit_length() - 128)
        hi[k] = c >> 64
        lo[k] = c & ((1 << 64) - 1)
    return hi, lo


EXACT_TENS = np.array([10.0**k for k in range(23)])  # 1e0 … 1e22, all exact doubles

_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U32 = np.uint64(32)
_U63 = np.uint64(63)
_U64 = np.uint64(64)
_M32 = np.uint64(0xFFFFFFFF)
_PRECISION_MASK = np.uint64(0x1FF)  # 64 − 55 low bits of the product's high word
_HIDDEN = np.uint64(1 << 52)
_MANT_OVERFLOW = np.uint64(2 << 52)
_FAST_MAX = np.uint64(1 << 53)
_NINETEEN = 19


@njit_inline
def _mul128(a, b):
    """(high, low) words of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _M32, a >> _U32
    b_lo, b_hi = b & _M32, b >> _U32
    p0, p1, p2, p3 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid = (p0 >> _U32) + (p1 & _M32) + (p2 & _M32)
    return p3 + (p1 >> _U32) + (p2 >> _U32) + (mid >> _U32), (p0 & _M32) | (mid << _U32)


@njit_inline
def _leading_zeros(w):
    n = 0
    for s in (32, 16, 8, 4, 2, 1):
        if w >> np.uint64(64 - s) == _U0:
            w = w << np.uint64(s)
            n += s
    return n


@njit_inline
def _eisel_lemire(w, q, pow_hi, pow_lo):
    """The IEEE bits (sign excluded) of the double nearest w·10^q (w > 0, Q_MIN ≤ q ≤ Q_MAX), or
    −1 when the result would be subnormal or infinite (the caller asks Python)."""
    lz = _leading_zeros(w)
    w = w << np.uint64(lz)
    k = q - Q_MIN
    hi, lo = _mul128(w, pow_hi[k])
    if hi & _PRECISION_MASK == _PRECISION_MASK:  # the low word of 5^q could carry into the bits kept
        hi2, _ = _mul128(w, pow_lo[k])
        lo = lo + hi2
        if hi2 > lo:
            hi = hi + _U1
    upper = hi >> _U63
    shift = np.uint64(upper + np.uint64(9))  # upperbit + 64 − 52 − 3
    mantissa = hi >> shift
    power2 = (((152170 + 65536) * q) >> 16) + 63 + np.int64(upper) - lz + 1023
    if power2 <= 0:
        return -1
    if lo <= _U1 and -4 <= q <= 23 and mantissa & np.uint64(3) == _U1 and (mantissa << shift) == hi:
        mantissa = mantissa & ~_U1  # exactly halfway: round to even
    mantissa = (mantissa + (mantissa & _U1)) >> _U1
    if mantissa >= _MANT_OVERFLOW:
        mantissa = _HIDDEN
        power2 += 1
    if power2 >= 0x7FF:
        return -1
    return np.int64((mantissa & ~_HIDDEN) | (np.uint64(power2) << np.uint64(52)))


@njit_inline
def _is_space(c):
    return c == 32 or (9 <= c <= 13)


@njit
def count_words(buf):
    """Number of whitespace-separated words in ``buf`` (uint8 text)."""
    n = 0
    inside = False
    for i in range(len(buf)):
        if _is_space(buf[i]):
            inside = False
        elif not inside:
            inside = True
            n += 1
    return n


@njit
def parse_floats(buf, out, pow_hi, pow_lo, tens, slow):
    """Parse the words of ``buf`` (uint8 text) into ``out`` (float64, one per word; the caller
    counted them). Words the kernel does not vouch for get NaN in ``out`` and a row (word
    number, start, end byte offsets) in ``slow`` (M, 3), as many as it holds. Returns how many
    such words there are (possibly more than M), or −1 if the count of words is not ``len(out)``."""
    bits = out.view(np.uint64)
    n = 0
    n_slow = 0
    i = 0
    size = len(buf)
    while i < size:
        c = buf[i]
        if _is_space(c):
            i += 1
            continue
        if n >= len(out):
            return -1
        start = i
        neg = False
        if c == 45 or c == 43:
            neg = c == 45
            i += 1
        w = np.uint64(0)
        digits = 0  # significant digits (leading zeros not counted)
        seen = 0  # mantissa digits, zeros included
        exp10 = 0
        while i < size and 48 <= buf[i] <= 57:
            d = np.uint64(buf[i] - 48)
            if digits or d:
                w = w * np.uint64(10) + d
                digits += 1
            seen += 1
            i += 1
        if i < size and buf[i] == 46:  # '.'
            i += 1
            while i < size and 48 <= buf[i] <= 57:
                d = np.uint64(buf[i] - 48)
                if digits or d:
                    w = w * np.uint64(10) + d
                    digits += 1
                seen += 1
                exp10 -= 1
                i += 1
        ok = seen > 0 and digits <= _NINETEEN
        if ok and i < size and (buf[i] == 101 or buf[i] == 69):  # 'e' / 'E'
            i += 1
            eneg = False
            if i < size and (buf[i] == 45 or buf[i] == 43):
                eneg = buf[i] == 45
                i += 1
            e = 0
            estart = i
            while i < size and 48 <= buf[i] <= 57:
                if e < 100000:
                    e = e * 10 + (buf[i] - 48)
                i += 1
            if i == estart:
                ok = False
            exp10 += -e if eneg else e
        if i < size and not _is_space(buf[i]):
            ok = False
        if ok:
            if w == _U0:
                out[n] = -0.0 if neg else 0.0
            elif -22 <= exp10 <= 22 and w <= _FAST_MAX:
                v = np.float64(w) * tens[exp10] if exp10 >= 0 else np.float64(w) / tens[-exp10]
                out[n] = -v if neg else v
            elif Q_MIN <= exp10 <= Q_MAX:
                b = _eisel_lemire(w, exp10, pow_hi, pow_lo)
                if b < 0:
                    ok = False
                else:
                    bits[n] = np.uint64(b) | (np.uint64(1) << _U63 if neg else _U0)
            else:
                ok = False
        if not ok:
            while i < size and not _is_space(buf[i]):
                i += 1
            out[n] = np.nan
            if n_slow < len(slow):
                slow[n_slow, 0] = n
                slow[n_slow, 1] = start
                slow[n_slow, 2] = i
            n_slow += 1
        n += 1
    return n_slow if n == len(out) else -1


@njit
def parse_ints(buf, out):
    """Fill ``out`` with the integers of ``buf`` (uint8 text). Returns how many were read, or -1
    when a word is not a plain ``[+-]digits`` integer of at most 18 digits, or -2 when there
    are more than ``len(out)``: the caller then reads the text the slow way."""
    n = 0
    i = 0
    size = len(buf)
    while i < size:
        c = buf[i]
        if _is_space(c):
            i += 1
            continue
        neg = False
        if c == 45 or c == 43:
            neg = c == 45
            i += 1
        start = i
        v = 0
        while i < size and 48 <= buf[i] <= 57:
            v = v * 10 + (buf[i] - 48)
            i += 1
        if i == start or i - start > 18:
            return -1
        if i < size and not _is_space(buf[i]):
            return -1
        if n >= len(out):
            return -2
        out[n] = -v if neg else v
        n += 1
    return n


def ints(data, count=None):
    """(count,) int64 array of the integers in ``data`` (bytes), or None if the text holds
    anything else or another number of integers (``count`` None: however many words there are)."""
    buf = np.frombuffer(data, np.uint8)
    if count is None:
        count = count_words(buf)
    out = np.empty(count, np.int64)
    n = parse_ints(buf, out)
    return out if n == count else None


def floats(data):
    """float64 array of every whitespace-separated word of ``data`` (bytes), each exactly as
    ``float(word)`` reads it; None if a word is not a number ``float`` accepts."""
    buf = np.frombuffer(data, np.uint8)
    out = np.empty(count_words(buf), np.float64)
    slow = np.empty((min(len(out), 1 << 12), 3), np.int64)
    pow_hi, pow_lo = powers_of_five()
    n_slow = parse_floats(buf, out, pow_hi, pow_lo, EXACT_TENS, slow)
    if n_slow > len(slow):  # many odd words: room for all of them, second pass
        slow = np.empty((n_slow, 3), np.int64)
        n_slow = parse_floats(buf, out, pow_hi, pow_lo, EXACT_TENS, slow)
    if n_slow < 0:
        return None
    for k, s, e in slow[:n_slow].tolist():
        try:
            out[k] = float(data[s:e])
        except ValueError:
            return None
    return out
