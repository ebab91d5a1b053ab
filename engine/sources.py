"""Metric sources: built-in analytic metrics, metric files, and Hessian metrics of solutions.

Contract used by the CLI, the add-on and the figures:

- :func:`load_field(source, **options)` returns a :class:`engine.fields.MetricField` (the command
  line's options for it: :mod:`engine.cli.source_options`, ``--help`` documents the defaults);
- :func:`load_source(source, **options)` is the lower layer: a :class:`MetricSource` with the
  mesh, every solution field (the add-on imports them as point attributes) and the metric
  tensors (or None when the file holds no obvious metric and none was asked for).

How the metric is chosen
------------------------
``--metric-field K`` takes tensor field K (Medit ``f0, f1, ...``; VTK/Gmsh array names).
``--hessian-of E`` builds paper Eq. 5 from the Hessian of E: a field name, ``mach`` (SU2), or an
expression such as ``norm(f1)/f4`` (see :mod:`engine.expressions`). Without either: images use
their grey levels, SU2 restarts their Mach number, a tensor field named ``metric`` (or the only
tensor array of a VTK/Gmsh file) that tensor, a file with a single field that field (its Hessian
if it is a scalar); anything else is an error listing the fields.

Defaults of Eq. 5 (documented in ``--help``), L = largest side of the domain's bounding box
(Euclidean units; pixels for images), range = max u − min u of the solution:

=========  ==========================  ===============  =========  ===================
source     ε (C = 2/(9ε))              h_min            h_max      Hessian
=========  ==========================  ===============  =========  ===================
mesh       0.002 × range               1e-4 × L         L / 20     lsq (quadratic fit)
image      0.05 × range                2 px             L / 20     Gaussian, σ = 2 px
=========  ==========================  ===============  =========  ===================

(constants MESH_ERROR_REL, IMAGE_ERROR_REL, MESH_HMIN_REL, IMAGE_HMIN, HMAX_REL, IMAGE_SIGMA).
On the real cases these give: MMG supersonic Mach ε ≈ 0.0033, C ≈ 68, h in [0.004, 2];
SU2 transonic Mach ε ≈ 0.0028, C ≈ 81, h in [0.004, 2]; the Riemann portrait (grey levels in
[0, 1]) ε = 0.05, C ≈ 4.4, h in [2, 49] px, σ = 2 px: below σ ≈ 1.5 px the engraving's hatching
and JPEG noise dominate the Hessian and the picture is a uniform tangle.

Order of operations: metric (Eq. 5, or L^p normalisation with ``--complexity``; or the file's
tensors, ``--fix-spd`` repairing non-SPD ones) → ``--intersect`` → ``--smooth``/``--relax``
(Eq. 14) → ``--hgrad`` (gradation) → clamping (``--hmin``/``--hmax`` for file metrics,
``--max-anisotropy``) → field (``--interpolation``, ``--size-scale``).
"""

import math
import os

import numpy as np

from . import operations as ops
from .errors import MetricError, ParameterError, SourceError
from .expressions import _shown as shown_expression
from .expressions import evaluate, names_in
from .fields import ANALYTIC, AnalyticField, GridField, P1Field, spd_violations
from .hessian import hessian_grid, recover_hessian
from .io import SourceData, metric_rows, read_source
from .placement import limit_value

# Defaults of Eq. 5 (see the module docstring); chosen so the real cases in ../shared/data give
# pseudo-meshes of a few thousand cells (MMG, SU2) and a few tens of thousands (the portrait).
MESH_ERROR_REL = 2e-3
IMAGE_ERROR_REL = 5e-2
MESH_HMIN_REL = 1e-4
IMAGE_HMIN = 2.0
HMAX_REL = 1.0 / 20.0
IMAGE_SIGMA = 2.0

OPTION_DEFAULTS = dict(
    sol=None,
    metric_field=None,
    hessian_of=None,
    hessian_method="lsq",
    image_hessian="gaussian",
    image_sigma=IMAGE_SIGMA,
    C=None,
    error=None,
    hmin=None,
    hmax=None,
    complexity=None,
    norm_order=1.0,
    smooth=0,
    relax=0.1,
    hgrad=None,
    intersect=None,
    max_anisotropy=None,
    fix_spd=False,
    interpolation="linear",
    domain=None,  # expression: keep the triangles where it is > 0 (restrict_domain)
    max_pixels=None,  # None: the defaults of engine.params.LIMITS
    max_smooth_work=None,
    max_filter_work=None,
)


# ----------------------------------------------------------------------------------------------
# the lower layer: MetricSource
# ----------------------------------------------------------------------------------------------
class MetricSource:
    """A file read and its metric: what the add-on and :func:`load_field` use.

    Attributes
    ----------
    vertices : (N, 2) float   Euclidean (file units; pixels for images, y up)
    triangles : (T, 3) int64  0-based (images: built on first access)
    fields : dict             name -> (N,) or (N, k) solution arrays, in file order
    kinds : dict              name -> "scalar" | "vector" | "tensor"
    metric : (N, 3) | None    (m11, m12, m22) in 1/length², after all operations
    grid_shape : (ny, nx) | None   images: vertex k is pixel (k % nx, k // nx)
    description : dict        how the metric was made (JSON-serialisable; goes into meta)
    notes : list of str       what was derived, converted or repaired
    data : engine.io.SourceData
    """

    def __init__(self, data, metric, description, notes):
        self.data = data
        self.vertices = data.vertices
        self.fields = data.fields
        self.kinds = data.kinds
        self.grid_shape = data.grid_shape
        self.metric = metric
        self.description = description
        self.notes = notes

    @property
    def triangles(self):
        return self.data.triangles

    def to_field(self, interpolation="linear", size_scale=1.0):
        """The metric as a :class:`P1Field` (meshes) or :class:`GridField` (images)."""
        if self.metric is None:
            raise SourceError(_choose_message(self.data))
        name = os.path.basename(self.data.path)
        if self.grid_shape is not None:
            ny, nx = self.grid_shape
            f = SourceGridField(self.metric.reshape(ny, nx, 3), (0.0, 0.0), (1.0, 1.0), interpolation, size_scale, name)
        else:
            f = SourceP1Field(
                self.vertices,
                self.triangles,
                self.metric,
                interpolation,
                size_scale,
                name,
                index_base=self.data.index_base,
            )
        f.source_description = self.description
        f.notes = self.notes
        return f


class SourceP1Field(P1Field):
    """A :class:`P1Field` that also describes how its metric was made (``source`` in meta)."""

    source_description = None
    notes = ()

    def describe(self):
        d = super().describe()
        d["source"] = self.source_description
        return d


class SourceGridField(GridField):
    """A :class:`GridField` that also describes how its metric was made (``source`` in meta)."""

    source_description = None
    notes = ()

    def describe(self):
        d = super().describe()
        d["source"] = self.source_description
        return d


def domain_size(vertices):
    """L: the largest side of the vertices' bounding box (Euclidean)."""
    v = np.asarray(vertices)
    return float(np.ptp(v, axis=0).max())


def _choose_message(data):
    listing = ", ".join(f"{k} ({data.kinds[k]})" for k in data.fields) or "(none)"
    extra = "" if data.fields else " (the file holds no solution: pass --sol FILE)"
    return (
        f"{data.path}: which metric? give --metric-field K (a tensor field) or --hessian-of EXPR "
        f"(a field or expression); available fields: {listing}{extra}"
    )


def _default_choice(data):
    """(metric_field, hessian_of) chosen when the user gave neither; (None, None) if ambiguous."""
    if data.format == "image":
        return None, "grey"
    if data.format == "su2" and "mach" in data.fields:
        return None, "mach"
    tensors = [k for k in data.fields if data.kinds[k] == "tensor"]
    if "metric" in tensors:
        return "metric", None
    if len(tensors) == 1 and data.format in ("vtk", "gmsh", "pos"):
        return tensors[0], None
    if len(data.fields) == 1:
        (name,) = data.fields
        return (name, None) if data.kinds[name] == "tensor" else (None, name)
    return None, None


def _solution_values(data, expression):
    """The scalar solution (N,) named/computed by ``expression``; clear errors otherwise."""
    where = f"{data.path}: --hessian-of {shown_expression(str(expression))}"
    if expression in data.fields and data.kinds.get(expression) == "tensor":
        raise SourceError(f"{where}: {expression} is a tensor field; use it as --metric-field {expression}")
    if not data.fields:
        raise SourceError(f"{where}: the file holds no solution fields (pass --sol FILE)")
    try:
        u = evaluate(expression, data.fields)
    except SourceError as exc:
        raise SourceError(f"{data.path}: {exc}") from None
    if np.ndim(u) == 0:
        raise SourceError(f"{where}: the expression is a constant; its Hessian is zero")
    if u.ndim != 1:
        raise SourceError(
            f"{where}: the expression is a {u.shape[1]}-component field, not a scalar (use norm(...) or [i])"
        )
    bad = ~np.isfinite(u)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        x, y = data.vertices[i]
        raise SourceError(
            f"{where}: {int(bad.sum())} values are NaN or infinite; the first at {data.vertex_name(i)} "
            f"(x, y) = ({x:.6g}, {y:.6g}) (fields used: {', '.join(names_in(expression))})"
        )
    return u


def _hessian_metric(data, expression, o, notes):
    u = _solution_values(data, expression)
    L = domain_size(data.vertices)
    image = data.grid_shape is not None
    if image:
        H = hessian_grid(u.reshape(data.grid_shape), o["image_hessian"], o["image_sigma"], where=data.path).reshape(
            -1, 3
        )
        method = {"method": o["image_hessian"]} | (
            {"sigma_px": o["image_sigma"]} if o["image_hessian"] == "gaussian" else {}
        )
    else:
        H, failed = recover_hessian(data.vertices, data.triangles, u, o["hessian_method"], where=data.path)
        method = {"method": o["hessian_method"]}
        if failed:
            notes.append(f"{failed} vertices had a degenerate patch up to the 3-ring; their Hessian is set to 0")
    hmin = o["hmin"] if o["hmin"] is not None else (IMAGE_HMIN if image else MESH_HMIN_REL * L)
    hmax = o["hmax"] if o["hmax"] is not None else HMAX_REL * L
    given = [k for k in ("C", "error", "complexity") if o[k] is not None]
    if len(given) > 1:
        raise ParameterError(
            f"give only one of --C, --error and --complexity (got {', '.join('--' + k for k in given)})"
        )
    desc = {"metric": "hessian", "of": expression, **method, "hmin": hmin, "hmax": hmax, "domain_size": L}
    if o["complexity"] is not None:
        M = ops.normalise_to_complexity(H, _areas(data), o["complexity"], o["norm_order"], hmin, hmax)
        desc.update(complexity_target=o["complexity"], norm_order=o["norm_order"])
    else:
        if o["C"] is not None:
            C = float(o["C"])
        else:
            if o["error"] is not None:
                eps = float(o["error"])
            else:
                span = float(np.ptp(u))
                if span == 0:
                    raise SourceError(
                        f"{data.path}: --hessian-of {shown_expression(str(expression))} is constant; "
                        "its Hessian is zero"
                    )
                eps = (IMAGE_ERROR_REL if image else MESH_ERROR_REL) * span
            C = ops.c_from_error(eps)
            desc["error"] = eps
        M = ops.metric_from_hessian(H, C, hmin, hmax)
        desc["C"] = C
    return M, desc


def _areas(data):
    if data.grid_shape is not None:
        ny, nx = data.grid_shape
        a = np.ones((ny, nx))
        a[0, :] *= 0.5
        a[-1, :] *= 0.5
        a[:, 0] *= 0.5
        a[:, -1] *= 0.5
        return a.ravel()
    return ops.vertex_areas(data.vertices, data.triangles)


def _file_metric(data, name, o, notes):
    arr = data.field(name)
    M = metric_rows(name, data.kinds[name], arr, data.path)
    bad = spd_violations(M)
    if data.grid_shape is None:
        used = np.zeros(len(M), bool)
        used[data.triangles.ravel()] = True
        bad &= used
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        t = M[i]
        nan = not np.isfinite(t).all()
        if o["fix_spd"] and not nan and np.isfinite(M[bad]).all():
            L = domain_size(data.vertices)
            floor = (o["hmax"] if o["hmax"] is not None else L) ** -2
            M, changed = ops.fix_spd(M, floor)
            notes.append(
                f"--fix-spd: clamped the eigenvalues of {changed} tensors to >= {floor:.6g} "
                f"(first: {data.vertex_name(i)})"
            )
        else:
            x, y = data.vertices[i]
            hint = "" if nan else " (--fix-spd clamps their eigenvalues)"
            raise MetricError(
                f"{data.path}: field {name}: {int(bad.sum())} of {len(M)} tensors are "
                f"NaN/infinite or not symmetric positive-definite; the first is at {data.vertex_name(i)} "
                f"(x, y) = ({x:.6g}, {y:.6g}): (m11, m12, m22) = ({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g}) is "
                f"{'NaN or infinite' if nan else 'not SPD'}{hint}"
            )
    desc = {"metric": "field", "field": name}
    if o["hmin"] is not None or o["hmax"] is not None:
        M = ops.clamp(M, o["hmin"], o["hmax"])
        desc.update(hmin=o["hmin"], hmax=o["hmax"])
    return M, desc


def _edges(data):
    if data.grid_shape is not None:
        return ops.grid_edges(*data.grid_shape)
    return ops.mesh_edges(data.triangles)


def apply_operations(data, M, o, desc, notes):
    """--intersect, --smooth, --hgrad, --max-anisotropy, in that order, on metric rows M."""
    edges = None
    if o["intersect"]:
        other = load_field(o["intersect"])
        Mo = other.metric(data.vertices)
        inside = np.isfinite(Mo).all(axis=1)
        M = M.copy()
        if inside.any():
            M[inside] = ops.intersect(M[inside], Mo[inside])
        desc["intersect"] = o["intersect"]
        if not inside.all():
            notes.append(
                f"--intersect: {int((~inside).sum())} vertices lie outside {o['intersect']}; kept as they were"
            )
    if o["smooth"]:
        if data.grid_shape is not None:
            M = ops.smooth_grid(M.reshape(*data.grid_shape, 3), o["smooth"], o["relax"]).reshape(-1, 3)
        else:
            edges = _edges(data)
            try:
                M = ops.smooth(data.vertices, edges, M, o["smooth"], o["relax"], index_base=data.index_base)
            except MetricError as exc:
                raise MetricError(f"{data.path}: {exc}") from None
        desc["smooth"] = {"iterations": int(o["smooth"]), "relax": float(o["relax"])}
    if o["hgrad"] is not None:
        edges = _edges(data) if edges is None else edges
        M, sweeps = ops.gradation(data.vertices, edges, M, o["hgrad"])
        desc["hgrad"] = float(o["hgrad"])
        notes.append(f"gradation hgrad = {o['hgrad']:g}: {sweeps} sweeps")
    if o["max_anisotropy"] is not None:
        M = ops.clamp(M, max_anisotropy=o["max_anisotropy"])
        desc["max_anisotropy"] = float(o["max_anisotropy"])
    return M


def check_work(data, o):
    """Refuse, before any work, smoothing and image filters that would run for too long
    (:data:`engine.params.LIMITS`): --smooth iterations × vertices, and the Gaussian filters'
    pixels × taps (an --image-sigma beyond the image's largest side means nothing either)."""
    n = data.n_vertices
    if o["smooth"]:
        try:
            it = int(o["smooth"])
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"--smooth must be a number of iterations, got {o['smooth']!r}") from None
        limit = limit_value("max_smooth_work", o["max_smooth_work"])
        if it * n > limit:
            raise ParameterError(
                f"{data.path}: --smooth {it} on {n} vertices is {float(it) * n:.3g} vertex-iterations; the limit is "
                f"{limit:.3g} (about half a minute): use fewer iterations, or raise the limit with --max-smooth-work N"
            )
    image = data.grid_shape is not None
    uses_sigma = (
        image
        and o["image_hessian"] == "gaussian"
        and (o["metric_field"] is None)
        and (o["hessian_of"] is not None or _default_choice(data)[1] is not None)
    )
    if uses_sigma:
        sigma = o["image_sigma"]
        ny, nx = data.grid_shape
        try:
            sigma = float(sigma)
        except (TypeError, ValueError):
            raise ParameterError(f"--image-sigma must be a number of pixels, got {o['image_sigma']!r}") from None
        if not (np.isfinite(sigma) and sigma > 0):
            raise ParameterError(f"--image-sigma must be a positive number of pixels, got {o['image_sigma']!r}")
        if sigma > max(nx, ny):
            raise ParameterError(
                f"{data.path}: --image-sigma {sigma:g} px is larger than the image ({nx} x {ny} px); "
                "the Gaussian would blur it flat"
            )
        taps = 2 * max(1, math.ceil(4.0 * sigma)) + 1
        limit = limit_value("max_filter_work", o["max_filter_work"])
        if float(n) * taps > limit:
            raise ParameterError(
                f"{data.path}: --image-sigma {sigma:g} on {nx} x {ny} px is {float(n) * taps:.3g} pixel-taps per filter "
                f"pass; the limit is {limit:.3g}: use a smaller --image-sigma, or raise the limit with --max-filter-work N"
            )


def restrict_domain(data, expression):
    """The part of ``data`` (a :class:`SourceData`) where ``expression`` > 0: the triangles whose
    corners' mean value of it is positive, the vertices they use (renumbered; messages still
    name them as the file does) and the fields there. ``data`` itself when ``expression`` is
    empty. For a mesh that covers a solid body too, e.g. the MMG supersonic case, whose field f6
    (the signed wall distance) is negative inside the aerofoil: ``--domain f6``."""
    if expression is None or not str(expression).strip():
        return data
    text = str(expression).strip()
    where = f"{data.path}: --domain {shown_expression(text)}"
    try:
        u = evaluate(text, data.fields, option="--domain")
    except SourceError as exc:
        raise SourceError(f"{data.path}: {exc}") from None
    if np.ndim(u) != 1 or len(u) != data.n_vertices:
        raise SourceError(f"{where}: the expression must be one number per vertex (a scalar field)")
    tris = np.asarray(data.triangles, np.int64)
    bad = ~np.isfinite(u)
    bad_tri = bad[tris].any(axis=1)
    if bad_tri.any():
        corners = tris[np.flatnonzero(bad_tri)[0]]
        i = int(corners[bad[corners]][0])
        raise SourceError(f"{where}: the value is NaN or infinite at {data.vertex_name(i)}")
    keep = u[tris].mean(axis=1) > 0.0
    if not keep.any():
        raise SourceError(f"{where}: the expression is > 0 on no triangle (the domain would be empty)")
    used = np.zeros(data.n_vertices, bool)
    used[tris[keep].ravel()] = True
    new_of_old = np.cumsum(used) - 1
    ids = np.flatnonzero(used)
    out = SourceData(
        data.path,
        data.format,
        np.ascontiguousarray(np.asarray(data.vertices)[used]),
        np.ascontiguousarray(new_of_old[tris[keep]]),
        {k: np.ascontiguousarray(np.asarray(v)[used]) for k, v in data.fields.items()},
        dict(data.kinds),
        notes=data.notes
        + [f"domain: where {text} > 0, {int(keep.sum()):,} of {len(tris):,} triangles ({len(ids):,} vertices)"],
        sol_path=data.sol_path,
        index_base=data.index_base,
    )
    out.vertex_ids = ids if data.vertex_ids is None else np.asarray(data.vertex_ids)[ids]
    return out


def build_metric(data, **options):
    """(metric rows (N, 3) or None, description, notes) for a :class:`SourceData`.

    Options are those of :func:`load_source`. None is returned when neither --metric-field nor
    --hessian-of is given and the file has no obvious metric (see :func:`_default_choice`).
    """
    o = dict(OPTION_DEFAULTS)
    unknown = set(options) - set(o)
    if unknown:
        raise ParameterError(f"unknown source option(s): {', '.join(sorted(unknown))}")
    o.update({k: v for k, v in options.items()})
    if o["metric_field"] and o["hessian_of"]:
        raise ParameterError("give either --metric-field or --hessian-of, not both")
    check_work(data, o)
    notes = list(data.notes)
    metric_field, hessian_of = o["metric_field"], o["hessian_of"]
    if not metric_field and not hessian_of:
        metric_field, hessian_of = _default_choice(data)
        if not metric_field and not hessian_of:
            return None, {"source": data.describe()}, notes
        notes.append(
            f"metric: {'field ' + metric_field if metric_field else 'Hessian of ' + hessian_of} (default choice)"
        )
    if metric_field:
        M, desc = _file_metric(data, metric_field, o, notes)
    else:
        M, desc = _hessian_metric(data, hessian_of, o, notes)
    M = apply_operations(data, M, o, desc, notes)
    desc["interpolation"] = o["interpolation"]
    desc["file"] = data.path
    if data.sol_path:
        desc["solution_file"] = data.sol_path
    return np.ascontiguousarray(M), desc, notes


def hessian_metric_of_arrays(vertices, triangles, values, name="solution", method="lsq", C=None, hmin=None, hmax=None):
    """The metric of Eq. 5 from a P1 solution given as arrays (a host's mesh, e.g. Blender's).

    ``values`` (N,) at ``vertices`` (N, 2) of ``triangles`` (T, 3); ``name`` is how messages
    and notes call the solution; ``C`` scales |λ(H)| to 1/length², ``hmin`` ≤ ``hmax`` are
    Euclidean sizes (None: the defaults of :func:`load_source`). Returns (metric rows (N, 3),
    description, notes), as :func:`build_metric` does for a file.
    """
    data = SourceData(name, "arrays", vertices, triangles, {name: np.asarray(values, np.float64)}, {name: "scalar"})
    return build_metric(data, hessian_of=name, hessian_method=method, C=C, hmin=hmin, hmax=hmax)


def load_source(source, sol=None, **options):
    """Read ``source`` (a file path) and build its metric: a :class:`MetricSource`.

    Options: ``metric_field``, ``hessian_of``, ``hessian_method`` ("lsq"|"l2"),
    ``image_hessian`` ("gaussian"|"fd"), ``image_sigma`` (px), ``C``, ``error``, ``hmin``,
    ``hmax`` (Euclidean sizes), ``complexity``, ``norm_order``, ``smooth`` (iterations),
    ``relax``, ``hgrad``, ``intersect`` (another source), ``max_anisotropy``, ``fix_spd``,
    ``interpolation`` (only recorded here), ``domain`` (an expression: only the part of the file
    where it is > 0 is kept, :func:`restrict_domain`, before anything else).
    """
    data = (
        source if isinstance(source, SourceData) else read_source(source, sol=sol, max_pixels=options.get("max_pixels"))
    )
    data = restrict_domain(data, options.get("domain"))
    M, desc, notes = build_metric(data, **options)
    if options.get("domain"):
        desc["domain"] = str(options["domain"]).strip()
    return MetricSource(data, M, desc, notes)


def load_field(source, eps=0.01, size_scale=1.0, **options):
    """A metric field from a built-in name or a file path (options: see :func:`load_source`)."""
    o = dict(OPTION_DEFAULTS)
    o.update(options)
    if isinstance(source, str) and source in ANALYTIC:
        changed = [
            k
            for k, v in o.items()
            if k not in ("interpolation", "norm_order", "relax", "hessian_method", "image_hessian", "image_sigma")
            and v not in (None, False, 0)
        ]
        if changed:
            raise ParameterError(
                f"{source} is a built-in analytic metric; "
                f"{', '.join('--' + k.replace('_', '-') for k in changed)} apply to file sources only"
            )
        return AnalyticField(source, eps=eps, size_scale=size_scale)
    if isinstance(source, str) and not os.path.exists(source) and os.path.splitext(source)[1] == "":
        raise SourceError(
            f"unknown source {source!r}: not a built-in metric ({', '.join(ANALYTIC)}) nor a readable file"
        )
    sol = o.pop("sol")
    ms = load_source(source, sol=sol, **o)
    return ms.to_field(o["interpolation"], size_scale)


# ----------------------------------------------------------------------------------------------
# what a file holds (`info`), writing a metric (`convert`)
# ----------------------------------------------------------------------------------------------
def field_summary(name, kind, arr, vertices):
    """JSON-ready summary of one field: kind, components, ranges, NaN count (tensors: sizes, SPD)."""
    a = np.asarray(arr, dtype=np.float64)
    a2 = a.reshape(len(a), -1)
    finite = np.isfinite(a2).all(axis=1)
    d = {"name": name, "kind": kind, "components": int(a2.shape[1]), "nan": int((~finite).sum())}
    if finite.any():
        d["min"] = [float(v) for v in a2[finite].min(axis=0)]
        d["max"] = [float(v) for v in a2[finite].max(axis=0)]
    if kind == "tensor":
        try:
            M = metric_rows(name, kind, a2)
        except SourceError:
            return d
        bad = spd_violations(M)
        d["not_spd"] = int(bad.sum())
        if (~bad).any():
            from .eigen import sizes

            h = sizes(M[~bad])
            d["sizes"] = [float(h[:, 0].min()), float(h[:, 1].max())]
    return d


def source_info(path, sol=None, max_pixels=None):
    """JSON-ready description of a file: mesh counts, bbox, notes, and every field's summary."""
    data = read_source(path, sol=sol, max_pixels=max_pixels)
    v = data.vertices
    info = data.describe()
    info["bbox"] = [float(v[:, 0].min()), float(v[:, 1].min()), float(v[:, 0].max()), float(v[:, 1].max())]
    info["fields"] = [field_summary(k, data.kinds[k], data.fields[k], v) for k in data.fields]
    mf, ho = _default_choice(data)
    info["default_metric"] = f"field {mf}" if mf else (f"hessian of {ho}" if ho else None)
    return info


METRIC_FORMATS = (".mesh", ".meshb", ".sol", ".solb", ".vtu")  # what write_metric writes


def write_metric(ms, output, size_scale=1.0):
    """Write a :class:`MetricSource`'s metric (M / size_scale²) to .mesh+.sol, .sol or .vtu."""
    from .io import medit, vtk
    from .io.atomic import write_atomic

    if ms.metric is None:
        raise SourceError(_choose_message(ms.data))
    M = ms.metric / float(size_scale) ** 2
    ext = os.path.splitext(output)[1].lower()
    if ext in (".mesh", ".meshb"):
        binary = ext == ".meshb"
        mesh_data = (medit.meshb_bytes if binary else medit.mesh_bytes)(ms.vertices, ms.triangles)
        sol_data = (medit.solb_bytes if binary else medit.sol_bytes)([("metric", "tensor", M)])
        sol_path = os.path.splitext(output)[0] + (".solb" if binary else ".sol")
        write_atomic(output, lambda f: f.write(mesh_data))
        write_atomic(sol_path, lambda f: f.write(sol_data))
        return [output, sol_path]
    if ext in (".sol", ".solb"):
        sol_data = (medit.solb_bytes if ext == ".solb" else medit.sol_bytes)([("metric", "tensor", M)])
        write_atomic(output, lambda f: f.write(sol_data))
        return [output]
    if ext == ".vtu":
        point_data = {k: v for k, v in ms.fields.items() if ms.kinds[k] in ("scalar", "vector") and np.ndim(v) <= 2}
        vtk.write_vtu(output, ms.vertices, ms.triangles, point_data, M)
        return [output]
    raise ParameterError(
        f"{output}: unknown output type {ext!r}; use .mesh (+.sol), .sol, .meshb (+.solb), .solb or .vtu"
    )


def output_files(output):
    """What :func:`write_metric` writes for ``output`` (a ``.mesh`` also writes its ``.sol``)."""
    ext = os.path.splitext(output)[1].lower()
    if ext in (".mesh", ".meshb"):
        return [output, os.path.splitext(output)[0] + (".solb" if ext == ".meshb" else ".sol")]
    return [output]
