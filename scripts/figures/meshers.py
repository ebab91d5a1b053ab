"""The adapted meshes of the figures: one adapter per mesher, each given the metric a pseudo-mesh draws.

The metric is given as rows (m11, m12, m22) at the vertices of a triangle mesh (the background:
a grid over an analytic domain, a real case's own mesh, a coarser grid of the portrait's pixels).

- :func:`mmg_triangles`: MMG2D (PyPI ``mmgpy`` 0.17.1) adapts that mesh to the metric, no
  gradation (``hgrad=-1``): triangles of unit metric edges.
- :func:`gmsh_quads`: Gmsh (PyPI ``gmsh`` 4.15.2) meshes the rectangle ``bbox`` with BAMG
  (``Mesh.Algorithm = 7``, the 2-D algorithm that honours an anisotropic background metric),
  the metric as a tensor background view (list data of type "TT": the 3 × 3 tensor
  [[m11, m12, 0], [m12, m22, 0], [0, 0, 1]] at each corner of each background triangle, the
  metric itself, not sizes; BAMG's own metric gradation off, ``Mesh.SmoothRatio = 0``), then
  recombines the triangles into quadrilaterals with the Blossom full-quad algorithm
  (``Mesh.RecombineAll = 1``, ``Mesh.RecombinationAlgorithm = 3``): all quadrilaterals, edges
  about one metric unit long (:func:`metric_edge_lengths` measures them).

Gmsh runs in a child process (this file as a script, arrays in and out through ``.npz`` files):
its BAMG driver orders the mesh vertices by their memory addresses (a ``std::set`` of
pointers), so the mesh changes from run to run with address-space randomisation. The child is
started with randomisation off (Linux ``personality(ADDR_NO_RANDOMIZE)``) in a small fixed
environment (``PYTHONHASHSEED=0``, no inherited variables), so the same metric gives the same
mesh every time on one installation (elsewhere, or with another Python or Gmsh, the mesh is
valid but may differ). It also keeps Gmsh's global state out of Blender.

Both adapters return None when their mesher is not installed (the panels then say so) and set
the environment variables ``METRIC_PSEUDOMESH_NO_MMG`` / ``METRIC_PSEUDOMESH_NO_GMSH`` to
pretend it is not (tests of the fallback).
"""

import importlib.util
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

MMG_VERSION = "0.17.1"
GMSH_VERSION = "4.15.2"
MMG_MISSING = f"MMG not available (pip install --no-deps mmgpy=={MMG_VERSION} rich)"
GMSH_MISSING = f"Gmsh not available (pip install gmsh=={GMSH_VERSION})"
GMSH_OPTIONS = {  # Gmsh options of gmsh_quads (see the module docstring)
    "Mesh.Algorithm": 7,  # BAMG: anisotropic, follows the background metric
    "Mesh.SmoothRatio": 0,  # BAMG's metric gradation off: the metric as given
    "Mesh.AnisoMax": 1e6,  # no clamp on the anisotropy
    "Mesh.RecombineAll": 1,
    "Mesh.RecombinationAlgorithm": 3,  # Blossom full-quad: all quadrilaterals
    "Mesh.MeshSizeFromPoints": 0,  # sizes from the background metric only
    "Mesh.MeshSizeFromCurvature": 0,
    "Mesh.MeshSizeExtendFromBoundary": 0,
}
GMSH_TIMEOUT = 900  # seconds for one Gmsh run (the portrait at full size takes well under that)
ADDR_NO_RANDOMIZE = 0x0040000  # Linux personality flag


def mmg_available():
    """True if mmgpy imports (and METRIC_PSEUDOMESH_NO_MMG is not set)."""
    if os.environ.get("METRIC_PSEUDOMESH_NO_MMG"):
        return False
    try:
        import mmgpy  # noqa: F401
    except ImportError:
        return False
    return True


def gmsh_available():
    """True if this Python has the ``gmsh`` module (and METRIC_PSEUDOMESH_NO_GMSH is not set).
    Only looked up, not imported: Gmsh runs in a child process (module docstring)."""
    if os.environ.get("METRIC_PSEUDOMESH_NO_GMSH"):
        return False
    return importlib.util.find_spec("gmsh") is not None


# ------------------------------------------------------------------------------ MMG: triangles
def mmg_triangles(vertices, triangles, tensors):
    """MMG2D adaptation of the mesh (vertices (N, 2), triangles (T, 3)) to the metric rows
    (m11, m12, m22) at its vertices, no gradation. (vertices (N', 2), triangles (T', 3)) or None."""
    if not mmg_available():
        return None
    import mmgpy

    mesh = mmgpy.MmgMesh2D(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(triangles, np.int32))
    mesh.set_field("tensor", np.ascontiguousarray(tensors, np.float64))
    mesh.remesh(verbose=-1, hgrad=-1)
    return np.asarray(mesh.get_vertices(), np.float64)[:, :2], np.asarray(mesh.get_triangles(), np.int64)


# ------------------------------------------------------------------------------ Gmsh: quadrilaterals
def gmsh_quads(bbox, vertices, triangles, tensors, options=None, timeout=GMSH_TIMEOUT):
    """Gmsh quadrilateral mesh of the rectangle ``bbox`` (xmin, ymin, xmax, ymax) adapted to the
    metric rows (m11, m12, m22) at the vertices of the background mesh (vertices, triangles),
    which must cover ``bbox``. Returns (vertices (N, 2), quads (Q, 4), triangles (T, 3): the
    elements Gmsh left as triangles, none with the full-quad recombination), or None when Gmsh
    is not installed. ``options``: Gmsh options (name: number) instead of GMSH_OPTIONS' (the
    others stay). Raises RuntimeError naming Gmsh's message if it fails."""
    if not gmsh_available():
        return None
    with tempfile.TemporaryDirectory(prefix="mpm-gmsh-") as tmp:
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(
            src,
            bbox=np.asarray(bbox, np.float64),
            vertices=np.asarray(vertices, np.float64)[:, :2],
            triangles=np.asarray(triangles, np.int64),
            tensors=np.asarray(tensors, np.float64),
            options=np.array(json.dumps(dict(GMSH_OPTIONS, **(options or {})))),
        )
        proc = subprocess.run(
            [sys.executable, os.path.abspath(__file__), src, dst],
            env=_child_environment(),
            capture_output=True,
            text=True,
            timeout=timeout,
            preexec_fn=_no_aslr if sys.platform.startswith("linux") else None,
        )
        if proc.returncode != 0 or not os.path.isfile(dst):
            tail = (proc.stderr or proc.stdout or "").strip().splitlines()[-5:]
            raise RuntimeError(f"Gmsh failed (exit {proc.returncode}): {' / '.join(tail)}")
        with np.load(dst) as out:
            return out["vertices"], out["quads"], out["triangles"]


def _child_environment():
    """A small fixed environment for the Gmsh child (its memory layout, hence its mesh, depends on
    what Python allocates at start-up): fixed hash seed, C locale, and gmsh's and numpy's folders
    as the only additions to the interpreter's own path."""
    dirs = []
    for name in ("gmsh", "numpy"):
        spec = importlib.util.find_spec(name)
        origin = os.path.dirname(spec.origin) if spec and spec.origin else None
        if origin and name == "numpy":
            origin = os.path.dirname(origin)  # numpy is a package: its parent folder
        if origin and origin not in dirs:
            dirs.append(origin)
    return {"PYTHONHASHSEED": "0", "LC_ALL": "C", "PYTHONNOUSERSITE": "1", "PYTHONPATH": os.pathsep.join(dirs)}


def _no_aslr():
    """In the child before exec: address-space randomisation off (module docstring)."""
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        libc.personality(ADDR_NO_RANDOMIZE)
    except (OSError, AttributeError):
        pass  # the mesh is still valid, only perhaps not the same from run to run


def _gmsh_mesh(bbox, vertices, triangles, tensors, options):
    """In the child: the Gmsh run of :func:`gmsh_quads`."""
    import gmsh

    x0, y0, x1, y1 = (float(v) for v in bbox)
    gmsh.initialize(["gmsh", "-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("adapted")
        gmsh.model.geo.addPoint(x0, y0, 0.0, tag=1)
        gmsh.model.geo.addPoint(x1, y0, 0.0, tag=2)
        gmsh.model.geo.addPoint(x1, y1, 0.0, tag=3)
        gmsh.model.geo.addPoint(x0, y1, 0.0, tag=4)
        for k in range(4):
            gmsh.model.geo.addLine(k + 1, (k + 1) % 4 + 1, tag=k + 1)
        gmsh.model.geo.addCurveLoop([1, 2, 3, 4], tag=1)
        gmsh.model.geo.addPlaneSurface([1], tag=1)
        gmsh.model.geo.synchronize()
        # the background metric: one TT element per background triangle, 9 coordinates
        # (x1 x2 x3 y1 y2 y3 z1 z2 z3) then the 3 × 3 tensor at each corner, row-major
        tri = np.asarray(triangles, np.int64)
        xy = np.asarray(vertices, np.float64)[tri]  # (T, 3, 2)
        m = np.asarray(tensors, np.float64)
        t9 = np.zeros((len(m), 9))
        t9[:, 0], t9[:, 1], t9[:, 3], t9[:, 4], t9[:, 8] = m[:, 0], m[:, 1], m[:, 1], m[:, 2], 1.0
        n = len(tri)
        data = np.concatenate([xy[:, :, 0], xy[:, :, 1], np.zeros((n, 3)), t9[tri].reshape(n, 27)], axis=1)
        view = gmsh.view.add("metric")
        gmsh.view.addListData(view, "TT", n, data.ravel())
        field = gmsh.model.mesh.field.add("PostView")
        gmsh.model.mesh.field.setNumber(field, "ViewTag", view)
        gmsh.model.mesh.field.setAsBackgroundMesh(field)
        for name, value in options.items():
            gmsh.option.setNumber(name, value)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        order = np.argsort(tags)
        tags, coords = tags[order], coords.reshape(-1, 3)[order, :2]
        out = {"vertices": coords, "quads": np.zeros((0, 4), np.int64), "triangles": np.zeros((0, 3), np.int64)}
        types, _, nodes = gmsh.model.mesh.getElements(2)
        for etype, en in zip(types, nodes):
            key, k = {2: ("triangles", 3), 3: ("quads", 4)}.get(int(etype), (None, 0))
            if key is None:
                raise RuntimeError(f"Gmsh made elements of type {etype}")
            out[key] = np.searchsorted(tags, np.asarray(en)).reshape(-1, k).astype(np.int64)
        out["version"] = np.array(gmsh.__version__)
        return out
    finally:
        gmsh.finalize()


# ------------------------------------------------------------------------------ checks
def _edge_instances(element_arrays):
    """Every element's edges, (n, 2) sorted vertex pairs, and the index of the element each
    comes from (numbered across the arrays, in order)."""
    parts, owners, first = [], [], 0
    for el in element_arrays:
        el = np.asarray(el, np.int64)
        if el.size == 0:
            continue
        k = el.shape[1]
        parts += [el[:, [i, (i + 1) % k]] for i in range(k)]
        owners += [first + np.arange(len(el))] * k
        first += len(el)
    if not parts:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    e = np.concatenate(parts)
    e.sort(axis=1)
    return e, np.concatenate(owners)


def element_edges(*element_arrays):
    """Unique undirected edges (E, 2) of element arrays (K, k) (triangles, quads; k may differ)."""
    e, _ = _edge_instances(element_arrays)
    return np.unique(e, axis=0) if len(e) else e


def element_widths(vertices, *element_arrays):
    """Each element's width across its longest edge, area / longest edge (Euclidean, the units of
    ``vertices`` (N, 2)): the altitude of a triangle is twice that, a rectangle's short side is
    exactly that; a polygon's area by the shoelace formula (k-gons, k may differ by array)."""
    v = np.asarray(vertices, np.float64)[:, :2]
    out = []
    for el in element_arrays:
        el = np.asarray(el, np.int64)
        if el.size == 0:
            continue
        p = v[el]  # (K, k, 2)
        q = np.roll(p, -1, axis=1)
        area = 0.5 * np.abs((p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1]).sum(axis=1))
        longest = np.hypot(*(q - p).transpose(2, 0, 1)).max(axis=1)
        scale = 2.0 if el.shape[1] == 3 else 1.0
        out.append(scale * area / np.maximum(longest, 1e-300))
    return np.concatenate(out) if out else np.zeros(0)


def edges_and_spacing(vertices, *element_arrays):
    """Unique edges (E, 2), as :func:`element_edges`, and for each the smallest
    :func:`element_widths` of the elements it bounds: how far apart the mesh's lines are there
    (Euclidean), what a figure thins its lines by."""
    e, owner = _edge_instances(element_arrays)
    if not len(e):
        return e, np.zeros(0)
    edges, inverse = np.unique(e, axis=0, return_inverse=True)
    spacing = np.full(len(edges), np.inf)
    np.minimum.at(spacing, inverse.reshape(-1), element_widths(vertices, *element_arrays)[owner])
    return edges, spacing


def metric_edge_lengths(a, b, metric, bbox=None, samples=9):
    """Metric lengths (paper Eq. 2) of the segments a[k]→b[k]: ∫ √(dᵀ M(p(t)) d) dt by Simpson's
    rule on ``samples`` (odd) points; ``metric(points (n, 2))`` gives rows (m11, m12, m22) (NaN
    outside the field's domain: the sample points are clipped into ``bbox`` when it is given,
    meshers round boundary vertices a hair outside)."""
    a = np.asarray(a, np.float64)
    d = np.asarray(b, np.float64) - a
    t = np.linspace(0.0, 1.0, samples)
    w = np.ones(samples)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    w /= w.sum()
    total = np.zeros(len(a))
    for wi, ti in zip(w, t):
        p = a + ti * d
        if bbox is not None:
            p = np.clip(p, np.asarray(bbox[:2], np.float64), np.asarray(bbox[2:], np.float64))
        m = np.asarray(metric(p), np.float64)
        q = m[:, 0] * d[:, 0] ** 2 + 2.0 * m[:, 1] * d[:, 0] * d[:, 1] + m[:, 2] * d[:, 1] ** 2
        total += wi * np.sqrt(np.maximum(q, 0.0))
    return total


def mesh_edge_lengths(mesh, metric, bbox=None):
    """Metric lengths of every edge of a mesh (vertices, elements...) as the adapters return."""
    verts = mesh[0]
    e = element_edges(*mesh[1:])
    return metric_edge_lengths(verts[e[:, 0]], verts[e[:, 1]], metric, bbox)


def _child(argv):
    """``python meshers.py IN.npz OUT.npz``: the Gmsh child process."""
    src, dst = argv
    with np.load(src) as inp:
        options = json.loads(str(inp["options"]))
        out = _gmsh_mesh(inp["bbox"], inp["vertices"], inp["triangles"], inp["tensors"], options)
    np.savez(dst, **out)
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
