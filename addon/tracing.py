"""One Trace run, in three steps the operators share (synchronous and modal alike).

1. :meth:`TraceJob.__init__` (main thread): read the source object's attribute(s) and the panel
   settings — everything that touches Blender data; no engine kernel runs here, so a Trace
   clicked while the engine compiles in the background (``warmup``) never blocks the UI;
2. :meth:`TraceJob.run` (main thread or a worker thread: it does not touch Blender): wait for a
   running background compile, then the engine: Hessian metric and smoothing when asked, the
   field, the trace. Bad input is rejected here too, still before the scene is changed;
3. :meth:`TraceJob.finish` (main thread): write the curves, store the stats.

The quality stats the panel shows (spacing and coverage, when Quality Stats is on) are measured
in step 2, after the trace: they take 1-6 × the trace's own time on the shared aerofoils and
the portrait, which the main thread would spend with Blender's window frozen.

Coordinates: the engine works in the source's local XY plane (local units); the curves are
parented to the source so they follow its transform.
"""

import time

import numpy as np

from . import attributes, curves, warmup
from .jobs import BackgroundJob
from .numba_setup import engine, engine_optional, errors

# source object name -> (PseudoMesh, field) of its last Trace in this session (for the Report)
LAST_RESULTS = {}


def last_result(name, n_points):
    """(pm, field) of the last Trace of ``name`` if it is the one the scene shows, else None."""
    result = LAST_RESULTS.get(name)
    if result is None or result[0].n_points != n_points:
        return None
    return result


def resolve_source(context, settings, name=""):
    """The source object: by ``name``, else the panel's source, else the active object."""
    import bpy

    if name:
        obj = bpy.data.objects.get(name)
        if obj is None:
            raise attributes.MeshInputError(f"no object named {name!r}")
        return obj
    return settings.source or getattr(context, "active_object", None)


def source_arrays(obj, settings):
    """What the engine needs from the source, read in the main thread (no engine kernel runs).

    Returns (xy, triangles, z, compute) where ``compute()`` (any thread) gives
    (tensors (N, 3), notes) following the panel settings: the metric attribute (clamped to SPD
    when asked) or the Hessian metric of the solution attribute, then smoothing, then gradation.
    """
    hessian = settings.source_kind == "HESSIAN"
    if hessian:
        xy, tris, values, z = attributes.read_solution(obj, settings.solution_attribute)
        h = dict(
            c=settings.hessian_c,
            hmin=settings.hessian_hmin,
            hmax=settings.hessian_hmax,
            name=settings.solution_attribute,
        )
    else:
        mm = attributes.read_metric(obj, settings.metric_attribute, clamp=settings.clamp_spd)
        xy, tris, tens, z = mm.vertices, mm.triangles, mm.tensors, mm.z
        n_clamped = mm.n_clamped
    solution_name = settings.solution_attribute
    iterations, relax = int(settings.smooth_iterations), float(settings.smooth_relax)
    hgrad = float(settings.gradation)
    if 0.0 < hgrad <= 1.0:
        raise errors().ParameterError(f"Gradation must be 0 (off) or a factor above 1, got {hgrad:g}")

    def compute():
        notes = []
        if hessian:
            tensors, hnotes = hessian_tensors(xy, tris, values, **h)
            notes.append(f"metric of Eq. 5 from the Hessian of {solution_name!r}")
            notes.extend(hnotes)
        else:
            tensors = tens
            if n_clamped:
                notes.append(f"{n_clamped} tensors clamped to SPD")
        if iterations > 0:
            tensors = smooth_tensors(xy, tris, tensors, iterations, relax)
            notes.append(f"{iterations} smoothing iterations, ω = {relax:g}")
        if hgrad > 0.0:
            tensors, sweeps = graded_tensors(xy, tris, tensors, hgrad)
            notes.append(f"gradation {hgrad:g}: {sweeps} sweeps")
        return tensors, notes

    return xy, tris, z, compute


def source_tensors(obj, settings):
    """(vertices, triangles, tensors, z, notes) of the source following the panel settings."""
    xy, tris, z, compute = source_arrays(obj, settings)
    tens, notes = compute()
    return xy, tris, tens, z, notes


def hessian_tensors(xy, tris, values, c=0.0, hmin=0.0, hmax=0.0, method="lsq", name="solution"):
    """The metric of Eq. 5 from the recovered Hessian of a P1 solution
    (:func:`engine.sources.hessian_metric_of_arrays`).

    ``c`` scales |λ(H)| to 1/length²; ``hmin`` ≤ ``hmax`` are Euclidean sizes in local units;
    0 means the engine's default (C from a relative interpolation error, hmin = 1e-4·L,
    hmax = L/20 for a domain of size L). Returns (tensors (N, 3), notes).
    """
    M, desc, notes = engine("sources").hessian_metric_of_arrays(
        xy,
        tris,
        values,
        name=name,
        method=method,
        C=float(c) if c > 0 else None,
        hmin=float(hmin) if hmin > 0 else None,
        hmax=float(hmax) if hmax > 0 else None,
    )
    notes = list(notes) + [f"C = {desc['C']:.4g}, hmin = {desc['hmin']:.4g}, hmax = {desc['hmax']:.4g}"]
    return M, notes


def smooth_tensors(xy, tris, tensors, iterations, relax):
    """Laplacian smoothing of Eq. 14 on the mesh edges (engine.operations.smooth_mesh)."""
    return engine("operations").smooth_mesh(xy, tris, tensors, int(iterations), float(relax))


def graded_tensors(xy, tris, tensors, hgrad):
    """MMG-style gradation on the mesh edges (engine.operations.gradation): (tensors, sweeps)."""
    ops = engine("operations")
    return ops.gradation(xy, ops.mesh_edges(tris), tensors, float(hgrad))


def trace_params(settings):
    """Engine parameters from the panel (d_p, d_s only when overriding the preset)."""
    params = dict(
        preset=settings.preset,
        seed=int(settings.seed),
        theta_p=float(settings.theta_p),
        min_anisotropy=float(settings.min_anisotropy),
    )
    if settings.override_distances:
        params.update(d_p=float(settings.d_p), d_s=float(settings.d_s))
    isotropic = getattr(settings, "isotropic", "preset")
    if isotropic != "preset":
        params["isotropic"] = isotropic
    return params


class TraceJob:
    """A prepared trace of one source object (see the module docstring for the three steps)."""

    def __init__(self, context, obj, settings):
        self.t_start = time.perf_counter()
        attributes.mesh_of(obj)
        self.source_name = obj.name
        self.line_width = float(settings.line_width) or None
        self.thin_lines = bool(settings.thin_lines)
        self.params = trace_params(settings)
        self.xy, self.tris, self.z, self._compute = source_arrays(obj, settings)
        self.interpolation, self.size_scale = settings.interpolation, float(settings.size_scale)
        self.measure_quality = bool(settings.compute_quality)
        self.notes = []
        self.field = None
        self.pm = None
        self.stats = None  # the panel's quality stats (measured in run)
        self.engine_time = 0.0

    def run(self, progress=None, cancel=None):
        """Run the engine (no Blender access: safe in a worker thread). Raises Cancelled."""
        warmup.wait(progress=progress, cancel=cancel)
        t0 = time.perf_counter()
        tensors, self.notes = self._compute()
        fields = engine("fields")
        grid = fields.regular_grid_of(self.xy, self.tris)
        if grid is not None:  # an image or grid mesh: traced as the command line traces its file
            shape, origin, spacing = grid
            self.field = fields.GridField(
                np.asarray(tensors).reshape(*shape, 3),
                origin=origin,
                spacing=spacing,
                interpolation=self.interpolation,
                size_scale=self.size_scale,
                name=self.source_name,
            )
        else:
            self.field = fields.P1Field(
                self.xy,
                self.tris,
                tensors,
                interpolation=self.interpolation,
                size_scale=self.size_scale,
                name=self.source_name,
            )
        placement = engine("placement")
        if self.measure_quality:  # a first trace on an empty cache: its helper compiles them too
            engine("warmup").compile_with_tracer("quality")
        self.pm = placement.trace(self.field, progress=progress, cancel=cancel, **self.params)
        self.engine_time = time.perf_counter() - t0
        if self.measure_quality:
            if cancel is not None and cancel():
                raise errors().Cancelled("tracing cancelled")
            if progress is not None:
                progress(1.0, "measuring quality")
            self.stats = panel_stats(self.pm, self.field)
        return self.pm

    def finish(self, context, settings):
        """Write the pseudo-mesh into the scene and the stats into ``settings``; returns a summary."""
        import bpy

        source = bpy.data.objects.get(self.source_name)
        if source is None:  # deleted or renamed while the engine ran (interactive Trace)
            raise attributes.MeshInputError(
                f"the source object {self.source_name!r} was removed or renamed during the trace; nothing written"
            )
        written = curves.write_pseudomesh(
            context.scene, source, self.pm, z=self.z, line_width=self.line_width, thin_by_size=self.thin_lines
        )
        LAST_RESULTS[self.source_name] = (self.pm, self.field)
        pm = self.pm
        settings.last_source = self.source_name
        settings.last_lines = pm.n_lines
        settings.last_points = pm.n_points
        settings.last_time = self.engine_time
        settings.last_total_time = time.perf_counter() - self.t_start
        messages = list(self.notes) + list(pm.messages)
        settings.last_message = "; ".join(messages)
        store_stats(settings, self.stats if settings.compute_quality else None)
        self.written = written
        return f"{pm.n_lines} lines, {pm.n_points} points in {self.engine_time:.2f} s" + (
            f" ({settings.last_message})" if messages else ""
        )


#: What the Last Run panel shows of engine.quality's measures (counts come with any).
PANEL_MEASURES = ("spacing", "coverage")


def panel_stats(pm, field):
    """The panel's quality stats of ``pm`` (engine.quality, :data:`PANEL_MEASURES`), or None
    when there is nothing to measure or the installed engine has no quality module. Any
    thread: it does not touch Blender."""
    quality = engine_optional("quality")
    if quality is None or not hasattr(quality, "pseudomesh_stats") or pm.n_lines == 0:
        return None
    return quality.pseudomesh_stats(pm, field, measures=PANEL_MEASURES)


def store_stats(settings, stats):
    """Spacing and coverage from :func:`panel_stats` into the panel's settings (−1: not
    measured)."""
    spacing = (stats or {}).get("spacing", {})
    coverage = (stats or {}).get("coverage", {})
    settings.last_spacing = _number(spacing.get("median"))
    settings.last_spacing_band = _number(spacing.get("share_unit_band"))
    # where the metric's sizes grow slowly (the first bin of engine.quality.GROWTH_BINS, under
    # MMG's default 1.3 per unit): lines follow a fast-growing size only by ending
    slow = (spacing.get("by_growth") or [{}])[0]
    settings.last_band_slow_growth = _number(slow.get("share_unit_band"))
    samples = spacing.get("samples") or 0
    settings.last_slow_growth_share = slow["samples"] / samples if samples and "samples" in slow else -1.0
    settings.last_coverage_major = _number(coverage.get("major"))
    settings.last_coverage_minor = _number(coverage.get("minor"))


def _number(value):
    return -1.0 if value is None else float(value)


class BackgroundTrace(BackgroundJob):
    """A :class:`TraceJob`'s engine run in a worker thread (:class:`jobs.BackgroundJob`), polled
    by the modal Trace; ``job.finish`` then writes the curves in the main thread."""

    def __init__(self, job):
        super().__init__(
            lambda progress, cancel: job.run(progress=progress, cancel=cancel),
            label="Tracing pseudo-mesh",
            name="metric-pseudomesh-trace",
        )
        self.job = job
