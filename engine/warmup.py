"""Compile (or load from numba's on-disk cache) the kernels a first click needs, ahead of it.

numba compiles a kernel on its first call with given argument types, so the first Trace of a
session used to wait for the compiler (about 20 s on a 2-core laptop; a cache load takes a few
seconds). :func:`warm_up` makes those first calls on tiny problems, stage by stage, so that a
host (the Blender add-on, in a background thread) can have it done before the user asks:

1. ``import``: numba and the engine's kernel modules;
2. ``trace``: a P1 field (what the add-on traces: a mesh with a metric attribute) and a grid
   field (what it traces when the mesh is a node lattice: an image, the analytic grid) with both
   interpolations, saturation, degenerate points, an isotropic one (the cross-field fill) and
   the quality measures (spacing, coverage);
3. ``analytic``: the same on an analytic field (the command line's built-in metrics);
4. ``operations``: smoothing (Eq. 14), the Hessian metric (Eq. 5) of a P1 solution, the
   Delaunay triangulation of Gmsh point views, the surfaces' connected components and the
   Medit readers (ASCII and binary).

The problems are tiny (a 6 × 8-vertex grid, sizes 3× the paper's), so the time is the
compiler's (or the cache's), not the work's. Kernels are compiled for the same argument types
the real calls use, so the first real trace compiles nothing (``tests/test_warmup.py``).
"""

import time

import numpy as np

STAGES = ("import", "trace", "analytic", "operations")
# share of a cold (compiling) warm-up each stage takes, measured on the reference machine
_WEIGHTS = {"import": 0.02, "trace": 0.80, "analytic": 0.01, "operations": 0.17}
# numba compile events a cold run of each stage makes (its progress within the stage)
_COMPILES = {"import": 1, "trace": 86, "analytic": 1, "operations": 48}


def _grid(nx=6, ny=8, bbox=(0.0, 0.0, 7.0, 9.0)):
    """(vertices (N, 2), triangles (T, 3)) of a small regular grid over ``bbox``."""
    from .io import grid_triangles, grid_vertices

    x0, y0, x1, y1 = bbox
    v = grid_vertices(ny, nx, origin=(x0, y0), spacing=((x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1)))
    return v, grid_triangles(ny, nx)


def _stage_import():
    from . import fields, placement, quality  # noqa: F401  (numba and the kernel modules)


def _stage_trace():
    from . import fields, placement, quality

    v, t = _grid()
    ny, nx = 8, 6
    for metric, interpolation in (("eq13", "linear"), ("eq13", "log"), ("eq11", "linear")):
        tensors = fields.AnalyticField(metric).metric(v)  # eq11: isotropic, filled (cross field)
        p1 = fields.P1Field(v, t, tensors, interpolation=interpolation, size_scale=3.0, name="warm-up")
        # a node lattice (an image, the Add Analytic Metric grid) is traced as a grid field
        grid = fields.GridField(
            tensors.reshape(ny, nx, 3),
            origin=(v[0, 0], v[0, 1]),
            spacing=(v[1, 0] - v[0, 0], v[nx, 1] - v[0, 1]),
            interpolation=interpolation,
            size_scale=3.0,
            name="warm-up",
        )
        for field in (p1, grid):
            pm = placement.trace(field)
            if pm.n_lines:
                quality.pseudomesh_stats(pm, field)


def _stage_analytic():
    from . import fields, placement

    for name in ("eq13", "eq12"):
        placement.trace(fields.AnalyticField(name, size_scale=3.0))


def _stage_operations():
    from . import hessian, operations

    v, t = _grid()
    from .fields import AnalyticField

    tensors = AnalyticField("eq13").metric(v)
    operations.smooth_mesh(v, t, tensors, 2, 0.1)
    hessian.recover_hessian(v, t, v[:, 0] ** 2 + 0.5 * v[:, 1] ** 2)
    from .delaunay import delaunay
    from .surfaces import connected_components

    delaunay(v + 0.01 * np.sin(7.0 * v[:, ::-1]))
    connected_components(len(v), t[:, 0].copy(), t[:, 1].copy())
    _stage_readers(v, t, tensors)


def _stage_readers(v, t, tensors):
    """Write and read back a tiny Medit file, ASCII and binary (the readers' own kernels)."""
    import os
    import tempfile

    from .io import read_source
    from .io.medit import write_mesh, write_sol
    from .io.meshb import write_meshb, write_solb

    with tempfile.TemporaryDirectory(prefix="mpm-warm-up-") as tmp:
        for stem, mesh_writer, sol_writer, ext in (
            ("a", write_mesh, write_sol, (".mesh", ".sol")),
            ("b", write_meshb, write_solb, (".meshb", ".solb")),
        ):
            mesh_writer(os.path.join(tmp, stem + ext[0]), v, t)
            sol_writer(os.path.join(tmp, stem + ext[1]), [("metric", "tensor", tensors)])
            read_source(os.path.join(tmp, stem + ext[0]))


_RUN = {"import": _stage_import, "trace": _stage_trace, "analytic": _stage_analytic, "operations": _stage_operations}


class _CompileCounter:
    """Counts numba's "numba:compile" events (one per kernel compiled) while installed."""

    def __init__(self):
        self.count = 0
        self.last = ""

    def __enter__(self):
        from numba.core import event

        counter = self

        class _Listener(event.Listener):
            def on_start(self, ev):
                dispatcher = (ev.data or {}).get("dispatcher")
                counter.last = getattr(getattr(dispatcher, "py_func", None), "__name__", "")

            def on_end(self, ev):
                counter.count += 1

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc):
        from numba.core import event

        event.unregister("numba:compile", self._listener)


def warm_up(stages=STAGES, progress=None, cancel=None):
    """Run the warm-up ``stages`` in order; returns {stage: seconds}.

    ``progress(fraction, message)`` (fraction 0..1 of the estimated total) is called before each
    stage, after each kernel numba compiles (message: the stage and the kernel), and at the end
    (message ``"ready"``); it may be called from the thread running this. ``cancel()``
    returning True stops between stages (what is compiled stays compiled). Errors propagate: a
    kernel that does not compile is a bug to see.
    """
    unknown = [s for s in stages if s not in _RUN]
    if unknown:
        raise ValueError(f"unknown warm-up stage(s) {unknown}; known: {list(STAGES)}")
    total = sum(_WEIGHTS[s] for s in stages) or 1.0
    done, seconds = 0.0, {}
    _stage_import()  # numba itself, before the compile listener
    with _CompileCounter() as counter:
        for stage in stages:
            if cancel is not None and cancel():
                break
            start = counter.count
            if progress is not None:
                progress(done / total, stage)
            t0 = time.perf_counter()
            if progress is not None:
                counter_progress = _stage_progress(progress, counter, start, stage, done, total)
                counter._listener.on_end = counter_progress
            _RUN[stage]()
            seconds[stage] = time.perf_counter() - t0
            done += _WEIGHTS[stage]
    if progress is not None:
        progress(min(1.0, done / total), "ready")
    return seconds


def _stage_progress(progress, counter, start, stage, done, total):
    """An on_end callback: count the kernel, report the stage's share so far (at most 95 %)."""

    def on_end(_ev):
        counter.count += 1
        within = min(0.95, (counter.count - start) / _COMPILES[stage])
        name = f"{stage}: {counter.last}" if counter.last else stage
        progress((done + within * _WEIGHTS[stage]) / total, name)

    return on_end
