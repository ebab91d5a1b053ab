"""A numba kernel that reads whitespace-separated decimal integers (element blocks of the text
formats: vertex numbers), several times faster than numpy's text parser. Imported on first use,
so that reading other formats does not load numba."""

import numpy as np

from .._jit import njit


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
        if c == 32 or (9 <= c <= 13):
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
        if i < size and not (buf[i] == 32 or (9 <= buf[i] <= 13)):
            return -1
        if n >= len(out):
            return -2
        out[n] = -v if neg else v
        n += 1
    return n


def ints(data, count):
    """(count,) int64 array of the integers in ``data`` (bytes), or None if the text holds
    anything else or another number of integers."""
    out = np.empty(count, np.int64)
    n = parse_ints(np.frombuffer(data, np.uint8), out)
    return out if n == count else None
