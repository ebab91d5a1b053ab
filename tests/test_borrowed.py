"""engine._jit.borrowed: arrays the kernels pass down without reference counting.

A borrowed array is a view without NRT meminfo: the kernels that borrow must never hand one
back to Python (it would not keep its memory alive). These tests check that the view reads and
writes the original, and that ``trace_lines`` (separatrices and the heap) returns either the buffer
they were given or a properly owned larger one, whether or not the kernel grew it (a borrowed
one would not even get that far: boxing it for Python crashes the interpreter, checked by
making the kernel return its borrowed buffer)."""

from collections import namedtuple

import numpy as np

from engine import placement
from engine._jit import borrowed, njit
from engine.fields import AnalyticField


@njit
def _write_through(a):
    b = borrowed(a)
    b[0, 1] = 7.0
    return b.sum(), b.shape[0], b.shape[1]


def test_borrowed_view_reads_and_writes_the_original():
    a = np.arange(6.0).reshape(3, 2)
    total, rows, cols = _write_through(a)
    assert a[0, 1] == 7.0
    assert (rows, cols) == (3, 2)
    assert total == a.sum()


Inner = namedtuple("Inner", "values count")
Outer = namedtuple("Outer", "xy inner scale")


@njit
def _write_through_tuple(t):
    b = borrowed(t)  # every array in it, the nested tuple's included; the float unchanged
    b.xy[1, 0] = -1.0
    b.inner.values[2] += 10.0
    b.inner.count[0] += 1
    return b.xy.sum(), b.inner.values.sum(), b.inner.count[0], b.scale, b.xy.shape[0]


def test_borrowed_tuple_borrows_every_array_and_keeps_the_rest():
    xy = np.arange(8.0).reshape(4, 2)
    t = Outer(xy, Inner(np.ones(3), np.array([5], np.int64)), 2.5)
    xy_sum, v_sum, count, scale, rows = _write_through_tuple(t)
    assert xy[1, 0] == -1.0 and t.inner.values[2] == 11.0 and t.inner.count[0] == 6
    assert (xy_sum, v_sum, count, scale, rows) == (xy.sum(), 13.0, 6, 2.5, 4)


def _spy(monkeypatch, name, buf_arg, buf_ret):
    """Wrap placement.<name>: the first call of each mode (seed lines given or not: separatrices
    or the heap) gets a 1-slot buffer (the kernel must grow it); records (buffer passed, buffer
    returned) of every call."""
    calls = []
    modes = set()
    original = getattr(placement, name)

    def spy(*args):
        args = list(args)
        mode = len(args[6]) > 0
        if mode not in modes:
            modes.add(mode)
            args[buf_arg] = np.empty(1, np.int64)
        out = original(*args)
        calls.append((args[buf_arg], out[buf_ret]))
        return out

    monkeypatch.setattr(placement, name, spy)
    return calls


def test_kernels_never_return_a_borrowed_buffer(monkeypatch):
    field = AnalyticField("eq13")
    rows = np.array([[3.5, 4.5, 0, 1.0, 0.0], [3.5, 4.5, 1, 0.0, 1.0], [1.0, 2.0, 0, -1.0, 0.0]])
    want = placement.trace(field, seed=0, seed_lines=rows)
    calls = _spy(monkeypatch, "trace_lines", 9, 2)
    got = placement.trace(field, seed=0, seed_lines=rows)
    assert calls
    grown = 0
    for passed, returned in calls:
        if returned is passed:
            continue
        grown += 1
        # a buffer the kernel allocated: owned by its numba MemInfo (a borrowed view has no base)
        assert returned.base is not None and len(returned) > len(passed)
    assert grown >= 2  # the 1-slot buffers of both modes' first calls were replaced
    assert got.n_lines == want.n_lines
    np.testing.assert_array_equal(got.points, want.points)
