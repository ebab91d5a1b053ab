"""The data behind the panels: metrics, pseudo-meshes, adapted meshes (MMG, Gmsh) and iso-lines.

Everything goes through the engine of the loaded add-on (``set_engine``), so the figures use
exactly the code users run in Blender. Metric choices for the real cases are the defaults of
engine.sources, as in scripts/bench_sources.py (MMG: Hessian of the Mach number norm(f1)/f4 on
the fluid only, ``--domain f6``: the file also meshes the aerofoil's inside;
SU2: Hessian of the derived Mach number; the portrait: Hessian of its grey levels; smoothing
by Eq. 14 with ω = 0.1). Pseudo-meshes are traced by ``engine.placement.trace`` with its default
parameters and seed 0. Adapted meshes come from scripts/figures/meshers.py (MMG triangles,
Gmsh quadrilaterals), each adapted to the metric its figure's pseudo-mesh draws. Results are
kept for the run (Figs. 8, 9 and 12 share traces).

``size_scale`` > 1 (``--quick``) multiplies every target size: the same metric structure with
fewer lines, for small test renders.
"""

import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
from shared_data import shared_data_dir  # noqa: E402

from . import meshers  # noqa: E402

DATA = str(shared_data_dir())

REAL_CASES = {  # name: (path below DATA, engine.sources options, short description)
    "mmg": (
        "mmg_naca_supersonic/naca-multiSols.mesh",
        dict(hessian_of="norm(f1)/f4", domain="f6"),
        "MMG supersonic NACA 0012, Hessian of Mach = |f1|/f4, fluid only (--domain f6)",
    ),
    "su2": ("su2_naca0012_transonic/mesh_NACA0012_inv.su2", dict(), "SU2 transonic NACA 0012 (M 0.8), Hessian of Mach"),
    "laminar": (
        "su2_naca0012_laminar/mesh_NACA0012_lam_hybrid_v1.su2",
        dict(),
        "SU2 laminar NACA 0012 (M 0.5, Re 5000), Hessian of Mach",
    ),
    "riemann": (
        "riemann_portrait/Georg_Friedrich_Bernhard_Riemann.jpeg",
        dict(),
        "Riemann portrait, Hessian of the grey levels",
    ),
}
RELAX = 0.1
SEED = 0

_engine = None
_memo = {}
LOG = []  # (what, seconds) of the expensive steps of this run


def set_engine(engine_module):
    """``engine_module(name)`` returns the engine submodule ``name`` (the add-on's numba_setup.engine)."""
    global _engine
    _engine = engine_module


def eng(name):
    if _engine is None:
        raise RuntimeError("figures.cases.set_engine() was not called")
    return _engine(name)


def _timed(key, what, fn):
    if key not in _memo:
        t0 = time.perf_counter()
        _memo[key] = fn()
        dt = time.perf_counter() - t0
        LOG.append((what, dt))
        print(f"  {what}: {dt:.1f} s", flush=True)
    return _memo[key]


def data_path(case):
    return os.path.join(DATA, REAL_CASES[case][0])


# ------------------------------------------------------------------------------ metrics
def source(case, smooth=0):
    """engine.sources.MetricSource of a real case after ``smooth`` Eq. 14 iterations (ω = 0.1)."""
    path, options, _ = REAL_CASES[case]
    opts = dict(options)
    if smooth:
        opts.update(smooth=int(smooth), relax=RELAX)
    return _timed(
        ("source", case, smooth),
        f"{case} metric (smooth {smooth})",
        lambda: eng("sources").load_source(data_path(case), **opts),
    )


def real_field(case, smooth=0, size_scale=1.0):
    return source(case, smooth).to_field(size_scale=size_scale)


def analytic_field(name, eps=0.01, size_scale=1.0):
    return eng("fields").AnalyticField(name, eps=eps, size_scale=size_scale)


def pseudomesh(key, field_fn, **params):
    """engine.placement.trace(field_fn(), seed=0, **params) once per ``key`` (a tuple naming the field)."""
    key = tuple(key) + tuple(sorted(params.items()))
    return _timed(
        ("trace",) + key,
        f"trace {' '.join(str(k) for k in key)}",
        lambda: eng("placement").trace(field_fn(), seed=SEED, **params),
    )


def real_pseudomesh(case, smooth=0, size_scale=1.0, **params):
    return pseudomesh((case, smooth, size_scale), lambda: real_field(case, smooth, size_scale), **params)


def analytic_pseudomesh(name, eps=0.01, size_scale=1.0):
    return pseudomesh((name, eps, size_scale), lambda: analytic_field(name, eps, size_scale))


# ------------------------------------------------------------------------------ grids and meshes
def grid_points(bbox, spacing):
    """Vertices (N, 2) of a regular grid over bbox (about ``spacing`` apart, Euclidean), its
    triangles (T, 3) (two per cell) and its shape (ny, nx)."""
    xmin, ymin, xmax, ymax = bbox
    nx = max(2, int(round((xmax - xmin) / spacing)) + 1)
    ny = max(2, int(round((ymax - ymin) / spacing)) + 1)
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny))
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    j, i = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    a = (j * nx + i).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + nx + 1], 1), np.stack([a, a + nx + 1, a + nx], 1)])
    return xy, tris.astype(np.int64), (ny, nx)


def mmg_available():
    """True if mmgpy imports (and METRIC_PSEUDOMESH_NO_MMG is not set: tests of the fallback)."""
    return meshers.mmg_available()


def gmsh_available():
    """True if gmsh is installed (and METRIC_PSEUDOMESH_NO_GMSH is not set: tests of the fallback)."""
    return meshers.gmsh_available()


def mmg_adapt(key, vertices, triangles, tensors):
    """MMG2D adaptation of the mesh to the metric rows (m11, m12, m22) at its vertices, no
    gradation (meshers.mmg_triangles), once per ``key``. (vertices, triangles) or None without mmgpy."""
    if not mmg_available():
        return None
    return _timed(
        ("mmg",) + tuple(key),
        f"MMG {' '.join(str(k) for k in key)}",
        lambda: meshers.mmg_triangles(vertices, triangles, tensors),
    )


def gmsh_adapt(key, bbox, vertices, triangles, tensors):
    """Gmsh quadrilateral mesh of the rectangle ``bbox`` adapted to the metric rows at the
    vertices of the background mesh (meshers.gmsh_quads), once per ``key``.
    (vertices, quads, triangles) or None without gmsh."""
    if not gmsh_available():
        return None
    return _timed(
        ("gmsh",) + tuple(key),
        f"Gmsh {' '.join(str(k) for k in key)}",
        lambda: meshers.gmsh_quads(bbox, vertices, triangles, tensors),
    )


def _analytic_background(name, eps, size_scale):
    field = analytic_field(name, eps, size_scale)
    xy, tris, _ = grid_points(field.bbox, 0.05 * size_scale)
    return field, xy, tris, field.metric(xy)


def analytic_mmg(name, eps, size_scale=1.0):
    """MMG mesh of an analytic metric, from a grid 1/4 of its smallest size apart."""
    _, xy, tris, tensors = _analytic_background(name, eps, size_scale)
    return mmg_adapt((name, eps, size_scale), xy, tris, tensors)


def analytic_gmsh(name, eps, size_scale=1.0):
    """Gmsh quadrilateral mesh of an analytic metric over its domain, the same background grid as MMG's."""
    field, xy, tris, tensors = _analytic_background(name, eps, size_scale)
    return gmsh_adapt((name, eps, size_scale), field.bbox, xy, tris, tensors)


def real_mmg(case, size_scale=1.0):
    """MMG mesh of a real case's unsmoothed metric, adapted from the case's own mesh."""
    ms = source(case, 0)
    return mmg_adapt((case, size_scale), ms.vertices, ms.triangles, ms.metric / size_scale**2)


def image_background(case, size_scale=1.0):
    """An image case's unsmoothed metric with sizes × ``size_scale`` (the field its first
    pseudo-mesh draws) on a grid ``size_scale`` pixels apart over the image (at least 1; the
    smallest sizes are about 2 × ``size_scale`` pixels; the pixel grid itself, 1.8 million
    triangles, is too much for the meshers): (field, vertices, triangles, tensors)."""
    field = real_field(case, 0, size_scale)
    xy, tris, _ = grid_points(field.bbox, max(1.0, float(size_scale)))
    return field, xy, tris, field.metric(xy)


def image_mmg(case, size_scale=1.0):
    """MMG mesh of an image case's unsmoothed metric (image_background)."""
    _, xy, tris, tensors = image_background(case, size_scale)
    return mmg_adapt((case, "image", size_scale), xy, tris, tensors)


def image_gmsh(case, size_scale=1.0):
    """Gmsh quadrilateral mesh of an image case's unsmoothed metric over the image (image_background)."""
    field, xy, tris, tensors = image_background(case, size_scale)
    return gmsh_adapt((case, "image", size_scale), field.bbox, xy, tris, tensors)


def metric_edge_median(mesh, field):
    """Median metric length (in ``field``) of the edges of a mesh the adapters return, or None."""
    if mesh is None:
        return None
    return float(np.median(meshers.mesh_edge_lengths(mesh, field.metric, field.bbox)))


# ------------------------------------------------------------------------------ solutions
def mach(case):
    """The Mach number at the vertices of a real case (MMG: |f1|/f4, SU2: the derived mach)."""
    ms = source(case, 0)
    if "mach" in ms.fields:
        return np.asarray(ms.fields["mach"], np.float64)
    return np.hypot(ms.fields["f1"][:, 0], ms.fields["f1"][:, 1]) / ms.fields["f4"]


def iso_lines(vertices, triangles, values, levels):
    """Iso-value lines of a P1 field (values at the vertices) as two-point polylines (points,
    offsets): one segment per triangle and level, by linear interpolation on its edges (numpy
    only, so it runs in Blender's own Python, which has no matplotlib)."""
    from .geometry import segments_as_polylines

    tri = np.asarray(triangles, np.int64)
    val = np.asarray(values, np.float64)[tri]  # (T, 3)
    pos = np.asarray(vertices, np.float64)[tri]  # (T, 3, 2)
    rows = np.arange(len(tri))
    edges = ((0, 1), (1, 2), (2, 0))
    out_a, out_b = [], []
    for level in levels:
        d = val - float(level)
        neg = d < 0
        cross = np.stack([neg[:, i] != neg[:, j] for i, j in edges], axis=1)  # (T, 3)
        pts = []
        for i, j in edges:
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(neg[:, i] != neg[:, j], d[:, i] / (d[:, i] - d[:, j]), 0.0)
            pts.append(pos[:, i] + t[:, None] * (pos[:, j] - pos[:, i]))
        pts = np.stack(pts, axis=1)  # (T, 3, 2)
        hit = cross.sum(axis=1) == 2  # a sign split crosses exactly two edges
        first = np.argsort(~cross, axis=1, kind="stable")[:, :2]
        out_a.append(pts[rows, first[:, 0]][hit])
        out_b.append(pts[rows, first[:, 1]][hit])
    if not out_a:
        return np.zeros((0, 2)), np.zeros(1, np.int64)
    return segments_as_polylines(np.concatenate(out_a), np.concatenate(out_b))


def drop_specks(points, offsets, min_length):
    """Iso-line segments (two-point polylines) grouped into connected pieces (segments sharing an
    end point); pieces shorter in total than ``min_length`` are dropped. Noise in the solution
    (near an aerofoil's wall) makes a speckle of tiny closed iso-lines that says nothing."""
    pts = np.asarray(points, np.float64)
    if len(pts) == 0:
        return pts, np.asarray(offsets)
    a, b = pts[0::2], pts[1::2]
    scale = max(float(np.abs(pts).max()), 1e-300) * 1e-9
    keys = np.round(np.concatenate([a, b]) / scale).astype(np.int64)
    _, node = np.unique(keys, axis=0, return_inverse=True)
    node = node.reshape(-1)
    n = len(a)
    parent = np.arange(node.max() + 1)

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for u, v in zip(node[:n], node[n:]):
        ru, rv = find(u), find(v)
        if ru != rv:
            parent[max(ru, rv)] = min(ru, rv)
    root = np.array([find(u) for u in node[:n]])
    length = np.hypot(*(b - a).T)
    total = np.bincount(root, weights=length, minlength=len(parent))
    keep = total[root] >= min_length
    from .geometry import segments_as_polylines

    return segments_as_polylines(a[keep], b[keep])


def isotropic_cells(field, window, step, tau=1e-3):
    """Where ``field`` is isotropic ((λ1 − λ2)/(λ1 + λ2) < τ at the cell centre) on a grid of
    ``step`` over ``window``: the cells as closed squares (points, offsets), to fill. (The
    topology's isotropic-region polygons can pinch where degenerate curves meet, and an n-gon
    that touches itself does not fill.)"""
    x0, y0, x1, y1 = window
    xs = np.arange(x0 + 0.5 * step, x1, step)
    ys = np.arange(y0 + 0.5 * step, y1, step)
    X, Y = np.meshgrid(xs, ys)
    c = np.stack([X.ravel(), Y.ravel()], axis=1)
    t = field.metric(c)
    tr = t[:, 0] + t[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        an = np.hypot(t[:, 0] - t[:, 2], 2.0 * t[:, 1]) / tr
    c = c[np.isfinite(an) & (an < tau)]
    h = 0.5 * step
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
    pts = (c[:, None, :] + corners[None]).reshape(-1, 2)
    return pts, np.arange(0, 5 * len(c) + 1, 5, dtype=np.int64)


SPECK = 0.03  # iso-Mach pieces shorter than this share of the window's diagonal are noise
SOLID_MACH = 1e-6  # relative to the largest Mach: vertices at rest (a meshed solid body)
MACH_LEVELS = 24


def mach_levels(mach, n=MACH_LEVELS):
    lo, hi = np.percentile(mach, [1, 99.5])
    return np.linspace(lo, hi, n)


def iso_mach_lines(case, window):
    """Iso-Mach lines of a real case, in the fluid only: the MMG case also meshes the aerofoil's
    inside, at rest (Mach ~1e-12 with noise), whose contours were a speckle along the wall.
    Triangles with a vertex at rest are left out and the levels come from the fluid's values;
    pieces shorter than SPECK of the window's diagonal are dropped (:func:`drop_specks`)."""
    ms = source(case, 0)
    m = mach(case)
    tris = np.asarray(ms.triangles, np.int64)
    fluid = m > SOLID_MACH * float(m.max())
    tris = tris[fluid[tris].all(axis=1)]
    pts, off = iso_lines(ms.vertices, tris, m, mach_levels(m[fluid]))
    x0, y0, x1, y1 = window
    return drop_specks(pts, off, SPECK * float(np.hypot(x1 - x0, y1 - y0)))


def wall_lines(case, radius=5.0):
    """The solid wall of an aerofoil case as two-point polylines (points, offsets).

    A case traced on part of its mesh (``domain``, e.g. the MMG case's signed wall distance f6)
    has its wall where that field is 0: its iso-line over the whole file's triangles (the
    domain's own boundary is a staircase of edges, and the triangles it keeps do not all
    straddle the wall). Otherwise the wall is the mesh's
    boundary edges within ``radius`` (Euclidean) of the origin (the far field is further)."""
    from .geometry import segments_as_polylines

    domain = REAL_CASES[case][1].get("domain")
    if domain:
        data = _timed(("file", case), f"read {case}", lambda: eng("io").read_source(data_path(case)))
        values = eng("expressions").evaluate(domain, data.fields, option="--domain")
        return iso_lines(data.vertices, np.asarray(data.triangles, np.int64), np.asarray(values, np.float64), [0.0])
    ms = source(case, 0)
    t = np.asarray(ms.triangles, np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    b = uniq[count == 1]
    v = ms.vertices
    near = (np.hypot(*v[b[:, 0]].T) < radius) & (np.hypot(*v[b[:, 1]].T) < radius)
    b = b[near]
    return segments_as_polylines(v[b[:, 0]], v[b[:, 1]])


def addon():
    """The loaded add-on's Blender package (``metric_pseudomesh.addon``)."""
    import sys

    return sys.modules["metric_pseudomesh"].addon


def run_operator(op, **kw):
    """Call a Blender operator; raise RuntimeError naming it unless it FINISHED."""
    res = op(**kw)
    if res != {"FINISHED"}:
        raise RuntimeError(f"{op.idname_py()} returned {res}")
    return res
