"""The tracer allocates per line, not per query or per integration step.

Each allocation in a compiled kernel costs a malloc, a free and the reference counting of the
new array (about 150 ns against a 4 ns query step on this project's VM); the traversal stacks
of the quadtree queries used to be allocated per query (142 000 allocations in a 308-line trace
of the peer problem). Counted with numba's NRT statistics on a warm trace, analytic and P1."""

import helpers
import numpy as np
import pytest
from numba.core.runtime import _nrt_python, rtsys

from engine.fields import AnalyticField, P1Field
from engine.placement import trace


def _p1_eq13(n=61):
    verts, tris = helpers.grid_mesh(n, n, (0.0, 0.0, 7.0, 9.0))
    return P1Field(verts, tris, AnalyticField("eq13").metric(verts), name="eq13 as P1")


@pytest.mark.parametrize("make", [lambda: AnalyticField("eq13", size_scale=1.5), _p1_eq13], ids=["analytic", "p1"])
def test_a_warm_trace_allocates_per_line(make):
    field = make()
    trace(field)  # warm: compiled or loaded
    _nrt_python.memsys_enable_stats()
    try:
        before = rtsys.get_allocation_stats()
        pm = trace(field)
        after = rtsys.get_allocation_stats()
    finally:
        _nrt_python.memsys_disable_stats()
    allocs = after.alloc - before.alloc
    assert pm.n_lines > 50 and np.isfinite(pm.points).all()
    assert after.free - before.free == allocs  # nothing leaked
    assert allocs < 40 * pm.n_lines, f"{allocs} NRT allocations for {pm.n_lines} lines ({pm.n_points} points)"
