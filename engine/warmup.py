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

import os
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


def _tiny_field(kind="p1", metric="eq13", interpolation="linear"):
    """A small field of one kind ("analytic", "p1" or "grid"; a P1 field on :func:`_grid`, the
    grid field on the same nodes), sizes 3× the paper's: what a warm-up traces."""
    from . import fields

    if kind == "analytic":
        return fields.AnalyticField(metric, size_scale=3.0)
    v, t = _grid()
    ny, nx = 8, 6
    tensors = fields.AnalyticField(metric).metric(v)
    if kind == "p1":
        return fields.P1Field(v, t, tensors, interpolation=interpolation, size_scale=3.0, name="warm-up")
    # a node lattice (an image, the Add Analytic Metric grid) is traced as a grid field
    return fields.GridField(
        tensors.reshape(ny, nx, 3),
        origin=(v[0, 0], v[0, 1]),
        spacing=(v[1, 0] - v[0, 0], v[nx, 1] - v[0, 1]),
        interpolation=interpolation,
        size_scale=3.0,
        name="warm-up",
    )


def _stage_trace():
    from . import placement, quality

    compile_with_tracer("quality")  # on an empty cache the first trace's helper compiles them
    for metric, interpolation in (("eq13", "linear"), ("eq13", "log"), ("eq11", "linear")):
        # eq11: isotropic, filled (cross field)
        for kind in ("p1", "grid"):
            field = _tiny_field(kind, metric, interpolation)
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


# ----------------------------------------------------------------------------------------------
# the first, compiling trace on two cores
# ----------------------------------------------------------------------------------------------
#: Set to "0" to compile in one process (the helper runs with it set: it never starts another).
PARALLEL_ENV = "MPM_PARALLEL_COMPILE"
_PARALLEL = {"tried": False, "extras": ()}
#: What else the helper may compile, asked for with :func:`compile_with_tracer`.
HELPER_EXTRAS = ("quality",)

# The helper's bootstrap: import the engine under the package name the parent knows it by
# (numba caches a kernel under its module's name) without running the parent packages'
# __init__ (the Blender extension's imports bpy): empty stand-ins, the last one pointing to the
# folder that holds the engine.
_HELPER = r"""
import importlib, sys, types
package, folder, kind, interpolation = sys.argv[1:5]
extras = tuple(sys.argv[5:])
parts = package.split(".")
if len(parts) == 1:
    sys.path.insert(0, folder)
for i in range(1, len(parts)):
    name = ".".join(parts[:i])
    if name not in sys.modules:
        stub = types.ModuleType(name)
        stub.__path__ = [folder] if i == len(parts) - 1 else []
        sys.modules[name] = stub
importlib.import_module(package + ".warmup")._helper_main(kind, interpolation, extras)
"""


def field_kind(field):
    """ "analytic", "p1" or "grid": the kind of :func:`_tiny_field` that compiles what ``field``
    needs (a cross-field-filled field is traced as its source's kind)."""
    from . import fields

    if isinstance(field, fields.AnalyticField):
        return "analytic"
    return "grid" if isinstance(field, fields.GridField) else "p1"


def compile_with_tracer(*extras):
    """Ask the helper of the first, compiling trace (:func:`compile_tracer_in_parallel`) to
    compile ``extras`` too (names of :data:`HELPER_EXTRAS`; none: ask for nothing more).

    "quality": the measures the Blender panel takes after every trace (spacing, coverage), which
    a caller that measures right after its first trace would otherwise compile after it, on one
    core (about 6 s on this project's VM). The command line's ``trace`` asks for nothing: the
    helper would make it wait longer for kernels it never calls."""
    unknown = [e for e in extras if e not in HELPER_EXTRAS]
    if unknown:
        raise ValueError(f"unknown helper extra(s) {unknown}; known: {list(HELPER_EXTRAS)}")
    _PARALLEL["extras"] = tuple(extras)


def compile_tracer_in_parallel(field):
    """On an empty numba cache, compile the kernels a trace of ``field`` needs on two cores.

    numba compiles in the calling thread, one kernel after the other: a first trace compiled
    about 35 s on this project's 2-core VM, of which the tracer's kernel (``trace_lines``: the
    integrator, the seeding, the proximity queries, the field) is about 20 s and the rest
    (topology, probes, the crossing check, the field evaluation) about 15 s. So this starts a
    helper process that compiles the rest into the cache (:func:`_compile_around_tracer`) while
    this one compiles the tracer (:func:`_compile_tracer`), both on tiny fields of ``field``'s
    kind; then it waits for the helper, and the trace loads the helper's kernels from the cache.

    Runs once per process, and only when it can help: the cache is on and does not hold the
    tracer yet, this process has not compiled it, the machine has two cores or more, the numba
    version is the one ``engine._jit`` patches (inner functions stay out of the helper's cache
    saves, so that the two processes never write the same cache file) and ``MPM_PARALLEL_COMPILE``
    is not "0". The helper's failure is not an error: what it did not compile, the trace
    compiles in line. Outputs are the same either way (only where the machine code comes from
    differs). Returns whether the helper ran."""
    if _PARALLEL["tried"]:
        return False
    _PARALLEL["tried"] = True
    if not _parallel_worthwhile():
        return False
    from .fields import INTERPOLATIONS

    kind = field_kind(field)
    interpolation = getattr(field, "interpolation", None)  # analytic fields have none
    if interpolation not in INTERPOLATIONS:
        interpolation = "linear"
    helper = _start_helper(kind, interpolation, _PARALLEL["extras"])
    if helper is None:
        return False
    try:
        _compile_tracer(_tiny_field(kind, "eq13", interpolation))
    finally:
        try:
            helper.wait(timeout=600)
        except Exception:  # a hung helper: the trace compiles what it lacks itself
            helper.kill()
            helper.wait()
    return helper.returncode == 0


def _cpus():
    """The cores this process may run on (its affinity, else the machine's count): the engine's
    one count, for the compile helper, the family threads and the quality measures' threads."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _parallel_worthwhile():
    from . import _jit, placement

    if os.environ.get(PARALLEL_ENV, "1") == "0" or _cpus() < 2:
        return False
    if not _jit.lazy_cache_loads():  # another numba: inner functions are cached as numba does
        return False
    kernel = placement.trace_lines
    cache = getattr(kernel, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    if not index or kernel.overloads:
        return False
    return not os.path.exists(index)


def _start_helper(kind, interpolation, extras=()):
    """The helper process (:data:`_HELPER`), or None if it cannot start."""
    import subprocess
    import sys

    import numba

    if not os.path.basename(sys.executable or "").lower().startswith("python"):
        return None  # not a Python interpreter (an embedding program's own binary): no helper
    package = __name__.rpartition(".")[0]  # "engine", or "<extension package>.engine"
    folder = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ)
    env[PARALLEL_ENV] = "0"
    env["NUMBA_CACHE_DIR"] = str(numba.config.CACHE_DIR)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if isinstance(p, str) and p)
    try:
        return subprocess.Popen(
            [sys.executable, "-c", _HELPER, package, folder, kind, interpolation, *extras],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def _helper_main(kind, interpolation, extras=()):
    """In the helper: compile everything a trace needs but the tracer's kernel, into the cache,
    then the ``extras`` (:func:`compile_with_tracer`). It saves entry kernels only
    (:func:`engine._jit.save_entry_kernels_only`): the inner functions it compiles are the
    parent's too (the field, the queries), and two processes saving one function's cache
    entries at once could give two signatures the same data file."""
    from ._jit import save_entry_kernels_only

    save_entry_kernels_only()
    field = _tiny_field(kind, "eq13", interpolation)
    _compile_around_tracer(field)
    if "quality" in extras:
        _compile_panel_quality(field)


def _compile_panel_quality(field):
    """Compile the Blender panel's measures (spacing and coverage, engine.quality) on ``field``
    without tracing it (the tracer is the parent's to compile): on two straight lines per
    family across the field's box."""
    from .pseudomesh import PseudoMesh
    from .quality import pseudomesh_stats

    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    ys = (y0 + 0.4 * (y1 - y0), y0 + 0.6 * (y1 - y0))
    xs = (x0 + 0.4 * (x1 - x0), x0 + 0.6 * (x1 - x0))
    t = np.linspace(0.05, 0.95, 9)
    lines = [np.c_[x0 + t * (x1 - x0), np.full(9, y)] for y in ys]
    lines += [np.c_[np.full(9, x), y0 + t * (y1 - y0)] for x in xs]
    pm = PseudoMesh(
        np.concatenate(lines),
        np.arange(0, 37, 9),
        np.array([0, 0, 1, 1]),
        field.bbox,
        stop_reason=np.zeros((4, 2), np.int64),
    )
    pseudomesh_stats(pm, field, measures=("spacing", "coverage"))


def _compile_tracer(field):
    """Compile ``placement.trace_lines`` (both modes: a separatrix row, then the heap) and the
    seed push on ``field``, with the argument types :func:`engine.placement.trace` passes."""
    from . import placement
    from .params import resolve

    sat = placement._Saturation(field, placement._param_vector(resolve("default")))
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    sat.run_seed_lines(np.array([[cx, cy, 0.0, 1.0, 0.0]]), lambda *a: None)
    xy = np.array([[cx + 0.1 * (x1 - x0), cy]])
    sat.push(xy, np.array([1]), np.array([0.5]), field.metric(xy))
    sat.run_heap(lambda *a: None)


def _compile_around_tracer(field):
    """Compile, on ``field``, what :func:`engine.placement.trace` calls besides the tracer's
    kernel: the work estimate, the topology (separatrix seeds), the metric probes and a probe
    round, the seed push, the assembly of the lines, the crossing check and the metric at the
    points (the same calls with the same argument types)."""
    import math

    from . import placement
    from .crossings import cut_family_crossings
    from .params import resolve
    from .stops import STOP_PROXIMITY

    p = resolve("default")
    placement.check_cells(field, None, p["max_step"])
    placement._topology_seeds(field, p)
    probes = placement.metric_probes(field.data, np.asarray(field.bbox, np.float64), p["probe_spacing"], p["seed"])
    tensors = np.ascontiguousarray(probes[:, 3:6])
    xy = np.ascontiguousarray(probes[:, :2])
    sat = placement._Saturation(field, placement._param_vector(p))
    state = np.zeros(len(xy), np.int8)
    cos_par = math.cos(math.radians(p["parallel_angle"]))
    placement.update_probes(
        sat.stores[0], xy, tensors, 0, state, p["max_step"], cos_par, p["min_anisotropy"], p["probe_cover"], len(xy)
    )
    sat.push(xy[:1], np.full(1, 0), np.full(1, 0.5), tensors[:1])
    points, offsets, family, stops, origin, arc = sat.to_pseudomesh()
    # two crossing lines of one family (the crossing kernel runs only when there are lines)
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    points = np.array([[x0, y0], [x1, y1], [x0, y1], [x1, y0]], np.float64)
    offsets = np.array([0, 2, 4], offsets.dtype)
    family, origin = np.zeros(2, family.dtype), np.zeros(2, origin.dtype)
    stops, arc = np.zeros((2, 2), stops.dtype), np.array([0.0, 1.0, 0.0, 1.0], arc.dtype)
    cut = cut_family_crossings(points, offsets, family, stops, origin, arc, field.bbox, STOP_PROXIMITY)
    field.metric(cut[0])
