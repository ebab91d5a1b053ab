"""Whitespace-token reading shared by the text formats (Medit, SU2 restarts).

A :class:`Tokens` object holds every whitespace-separated token of a file (``#`` comments
removed) and the 1-based line each came from, so that errors can name ``file:line``.
"""

import numpy as np

from ..errors import SourceError


def read_text(path):
    """The text of ``path``; a :class:`SourceError` naming the file if it cannot be read."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise SourceError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if b"\0" in data[:4096]:
        raise SourceError(f"{path}: binary file; only the ASCII form of this format is supported")
    return data.decode("latin-1")


class Tokens:
    """Tokens of a text file with their line numbers.

    Attributes: ``words`` (list of str), ``lines`` (int array, 1-based line of each word),
    ``path``.
    """

    def __init__(self, path, text=None, comment="#"):
        self.path = str(path)
        text = read_text(path) if text is None else text
        words = []
        counts = []
        for line in text.splitlines():
            if comment and comment in line:
                line = line[: line.index(comment)]
            w = line.split()
            words.extend(w)
            counts.append(len(w))
        self.words = words
        self.lines = np.repeat(np.arange(1, len(counts) + 1), counts)

    def __len__(self):
        return len(self.words)

    def where(self, i):
        """``file:line`` of token i (the last line if i is past the end)."""
        if len(self.lines) == 0:
            return f"{self.path}:1"
        i = min(max(i, 0), len(self.lines) - 1)
        return f"{self.path}:{self.lines[i]}"

    def numbers(self, start, count, what):
        """float64 array of ``count`` tokens from ``start``; errors say what and where."""
        end = start + count
        if end > len(self.words):
            raise SourceError(
                f"{self.where(len(self.words))}: file ends early (truncated?) while reading {what}: "
                f"expected {count} numbers, found {len(self.words) - start}"
            )
        chunk = self.words[start:end]
        try:
            return np.array(chunk, dtype=np.float64)
        except ValueError:
            for k, w in enumerate(chunk):
                try:
                    float(w)
                except ValueError:
                    raise SourceError(f"{self.where(start + k)}: {what}: {w!r} is not a number") from None
            raise

    def integer(self, i, what):
        """The integer at token i (errors say what and where)."""
        if i >= len(self.words):
            raise SourceError(f"{self.where(i)}: file ends early (truncated?) while reading {what}")
        w = self.words[i]
        try:
            return int(w)
        except ValueError:
            try:
                v = float(w)
            except ValueError:
                v = None
            if v is not None and v.is_integer():
                return int(v)
            raise SourceError(f"{self.where(i)}: {what}: expected an integer, got {w!r}") from None


def is_keyword(word):
    """Medit-style keyword tokens start with a letter (numbers start with a digit, sign or dot)."""
    return word[:1].isalpha()


# ----------------------------------------------------------------------------------------------
# fast path: numbers parsed by numpy, whole blocks at a time
# ----------------------------------------------------------------------------------------------
class Fallback(Exception):
    """The fast reader met something it does not vouch for (a non-number, a short block, a
    keyword in the middle of a line, ...): the caller re-reads the file with :class:`Tokens`,
    which gives the exact error (file:line) or the same result."""


def read_bytes(path):
    """The bytes of ``path``; a :class:`SourceError` naming the file if it cannot be read."""
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as exc:
        raise SourceError(f"{path}: cannot read ({exc.strerror or exc})") from None


_CHUNK = 8 << 20  # bytes of text per thread, at least


def _parse_one(data, dtype):
    from ._numbers import floats, ints

    out = floats(data) if dtype is np.float64 else ints(data)
    if out is None:
        raise Fallback()
    return out


def parse_ints(data, count):
    """The ``count`` integers of ``data`` (bytes) as int64, by a numba kernel; :class:`Fallback`
    if the text holds anything else, or another number of integers."""
    from ._numbers import ints

    out = ints(data, count)
    if out is None:
        raise Fallback()
    return out


def parse_numbers(data, dtype=np.float64):
    """Every whitespace-separated number of ``data`` (bytes) as a 1-D float64 or int64 array,
    each as Python's ``float`` / ``int`` reads it (engine.io._numbers: numba kernels; large
    texts in a few pieces cut at line ends, on threads, since the kernels let go of the GIL).

    Raises :class:`Fallback` when anything in ``data`` is not a number of that type - the caller
    finds out what and where the slow way.
    """
    import os

    if dtype not in (np.float64, np.int64):
        raise TypeError(f"parse_numbers: float64 or int64, not {dtype}")
    pieces = min(os.cpu_count() or 1, 4, len(data) // _CHUNK)
    if pieces < 2:
        return _parse_one(data, dtype)
    cuts = [0]
    for k in range(1, pieces):
        at = data.find(b"\n", k * len(data) // pieces)
        if at < 0 or at <= cuts[-1]:
            break
        cuts.append(at)
    cuts.append(len(data))
    if len(cuts) < 3:
        return _parse_one(data, dtype)
    from concurrent.futures import ThreadPoolExecutor

    _parse_one(b"0", dtype)  # load (or compile) the kernel once, before the threads need it
    with ThreadPoolExecutor(len(cuts) - 1) as pool:
        parts = list(pool.map(lambda k: _parse_one(data[cuts[k] : cuts[k + 1]], dtype), range(len(cuts) - 1)))
    return np.concatenate(parts)
