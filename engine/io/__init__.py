"""Readers and writers of metric / solution files, one module per format.

:func:`read_source` returns a :class:`SourceData` for any supported file: the mesh (vertices,
triangles; quadrilaterals and polygons split into triangles, holes kept), every point field by
name and its kind (scalar, vector, tensor). The Blender add-on imports these fields as point
attributes; :mod:`engine.sources` builds metrics from them.

=============================  ===========================================  ==================
extension                      module                                       field names
=============================  ===========================================  ==================
``.mesh`` (+ ``.sol``)         :mod:`engine.io.medit`                       ``f0``, ``f1``, ...
``.meshb`` (+ ``.solb``)       :mod:`engine.io.meshb` (libMeshb binary)     ``f0``, ``f1``, ...
``.su2`` (+ CSV/tab restart)   :mod:`engine.io.su2` (mesh via meshio)       restart columns, ``mach``
``.msh`` / ``.pos``            :mod:`engine.io.gmsh`                        NodeData / view names
``.vtu`` / ``.vtk``            :mod:`engine.io.vtk` (meshio)                point array names
``.png`` ``.jpg`` ...          :mod:`engine.io.image`                       ``grey``
=============================  ===========================================  ==================

Images are grids: ``SourceData.grid_shape = (ny, nx)``, vertex k = node (k % nx, k // nx) at
(x, y) = (k % nx, k // nx) pixels, y up.
"""

import os

import numpy as np

from ..errors import SourceError

KINDS = ("scalar", "vector", "tensor")


class SourceData:
    """A mesh (or pixel grid) with its point fields, as read from a file.

    Attributes
    ----------
    path : str                 the file read (and ``sol_path``, the solution file, if separate)
    format : str               "medit", "su2", "gmsh", "pos", "vtk" or "image"
    vertices : (N, 2) float    Euclidean positions (file units; pixels for images)
    triangles : (T, 3) int64   0-based (images: two per pixel cell, built on first access)
    fields : dict              name -> (N,) scalar or (N, k) array, in file order
    kinds : dict               name -> "scalar" | "vector" | "tensor"
    grid_shape : (ny, nx) | None   set for images (fields are row-major over the grid, y up)
    notes : list of str        what was derived or converted (quads split, Mach derived, ...)
    index_base : int           the number the file gives its first vertex (Medit 1; SU2, VTK 0),
                               so that messages count as the file does
    vertex_ids : (N,) | None   the file's 0-based number of each vertex when only part of the
                               file is kept (engine.sources.restrict_domain); None: vertex k is k
    """

    def __init__(
        self, path, format, vertices, triangles, fields, kinds, grid_shape=None, notes=None, sol_path=None, index_base=0
    ):
        self.path = str(path)
        self.index_base = int(index_base)
        self.sol_path = sol_path
        self.format = format
        self.vertices = vertices
        self._triangles = triangles
        self.fields = fields
        self.kinds = kinds
        self.grid_shape = grid_shape
        self.notes = list(notes or [])
        self.vertex_ids = None

    @property
    def triangles(self):
        if self._triangles is None and self.grid_shape is not None:
            self._triangles = grid_triangles(*self.grid_shape)
        return self._triangles

    @property
    def n_vertices(self):
        return len(self.vertices)

    def vertex_name(self, i):
        """Vertex i (0-based) as the file counts it: "vertex 12" or, for images, "pixel (x, y)"."""
        if self.grid_shape is not None:
            nx = self.grid_shape[1]
            return f"pixel (x, y) = ({int(i) % nx}, {int(i) // nx})"
        k = int(i) if self.vertex_ids is None else int(self.vertex_ids[int(i)])
        return f"vertex {k + self.index_base}"

    def field(self, name):
        """The array of field ``name``; the error lists the available fields."""
        if name not in self.fields:
            raise SourceError(
                f"{self.path}: unknown field {name!r}; available fields: {', '.join(self.fields) or '(none)'}"
            )
        return self.fields[name]

    def describe(self):
        d = {
            "path": self.path,
            "format": self.format,
            "vertices": int(self.n_vertices),
            "fields": {k: self.kinds[k] for k in self.fields},
        }
        if self.sol_path:
            d["solution"] = self.sol_path
        if self.grid_shape is not None:
            d["grid_shape"] = list(self.grid_shape)
        else:
            d["triangles"] = int(len(self.triangles))
        if self.notes:
            d["notes"] = self.notes
        return d


def grid_triangles(ny, nx):
    """Two counter-clockwise triangles per cell of an (ny, nx) node grid (row-major nodes)."""
    j, i = np.mgrid[0 : ny - 1, 0 : nx - 1]
    k = (j * nx + i).ravel().astype(np.int64)
    a, b, c, d = k, k + 1, k + nx + 1, k + nx
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def grid_vertices(ny, nx, origin=(0.0, 0.0), spacing=(1.0, 1.0)):
    """(ny·nx, 2) node positions of a grid, row-major (x fastest), y up."""
    j, i = np.mgrid[0:ny, 0:nx]
    return np.column_stack([origin[0] + spacing[0] * i.ravel(), origin[1] + spacing[1] * j.ravel()]).astype(np.float64)


def split_quadrilaterals(vertices, quads):
    """Two triangles per quadrilateral, cut along its shorter diagonal."""
    q = np.asarray(quads, np.int64).reshape(-1, 4)
    if len(q) == 0:
        return np.zeros((0, 3), np.int64)
    p = vertices
    d02 = ((p[q[:, 0]] - p[q[:, 2]]) ** 2).sum(1)
    d13 = ((p[q[:, 1]] - p[q[:, 3]]) ** 2).sum(1)
    use02 = d02 <= d13
    t02 = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    t13 = np.concatenate([q[:, [0, 1, 3]], q[:, [1, 2, 3]]])
    m = np.concatenate([use02, use02])
    return np.where(m[:, None], t02, t13)


def fan_triangles(polygons):
    """Fan triangulation of (convex) polygons given as vertex index lists."""
    out = []
    for poly in polygons:
        poly = list(poly)
        for k in range(1, len(poly) - 1):
            out.append((poly[0], poly[k], poly[k + 1]))
    return np.array(out, np.int64).reshape(-1, 3)


def _triangulate(vertices, tris, quads, polys, notes):
    parts = [np.asarray(tris, np.int64).reshape(-1, 3)]
    if len(quads):
        parts.append(split_quadrilaterals(vertices, quads))
        notes.append(f"{len(quads)} quadrilaterals split into {2 * len(quads)} triangles")
    if len(polys):
        parts.append(fan_triangles(polys))
        notes.append(f"{len(polys)} polygons split into triangles (fans)")
    return np.ascontiguousarray(np.concatenate(parts))


def array_kind(arr):
    """ "scalar" (N,), "vector" (N, 2|3) or "tensor" (N, 4|6|9) from an array's shape."""
    a = np.asarray(arr)
    if a.ndim == 1:
        return "scalar"
    k = a.shape[1]
    if k in (2, 3):
        return "vector"
    if k in (4, 6, 9):
        return "tensor"
    return f"{k}-component"


def metric_rows(name, kind, arr, path=""):
    """A field as 2-D metric rows (N, 3) = (m11, m12, m22).

    Accepted: Medit tensors (m11, m12, m22); 3×3 row-major (9), 2×2 (4), VTK symmetric
    (xx, yy, zz, xy, yz, xz) (6): upper-left 2×2 block, off-diagonal averaged; a 3-component
    array is read as (m11, m12, m22).
    """
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2:
        raise SourceError(
            f"{path}: field {name!r} is a {kind}, not a tensor; it cannot be a metric (use --hessian-of {name})"
        )
    k = a.shape[1]
    if k == 3:
        return np.ascontiguousarray(a)
    if k == 9:
        return np.column_stack([a[:, 0], 0.5 * (a[:, 1] + a[:, 3]), a[:, 4]])
    if k == 4:
        return np.column_stack([a[:, 0], 0.5 * (a[:, 1] + a[:, 2]), a[:, 3]])
    if k == 6:
        return np.column_stack([a[:, 0], a[:, 3], a[:, 1]])
    raise SourceError(f"{path}: field {name!r} has {k} components; a metric needs 3 (m11 m12 m22), 4, 6 or 9")


def _from_arrays(path, fmt, v, t, q, polys, arrays, notes=None):
    notes = list(notes or [])
    tris = _triangulate(v, t, q, polys, notes)
    if len(tris) and (tris.min() < 0 or tris.max() >= len(v)):
        k = int(np.flatnonzero(((tris < 0) | (tris >= len(v))).any(axis=1))[0])
        bad = [int(i) for i in tris[k] if not 0 <= i < len(v)][0]
        raise SourceError(f"{path}: a cell uses point {bad} (counted from 0), but the file has {len(v)} points")
    fields = {}
    kinds = {}
    for name, arr in arrays.items():
        a = np.asarray(arr, dtype=np.float64)
        if len(a) != len(v):
            raise SourceError(f"{path}: field {name!r} has {len(a)} values but the mesh has {len(v)} points")
        fields[name] = a
        kinds[name] = array_kind(a)
    return SourceData(path, fmt, v, tris, fields, kinds, notes=notes)


MEDIT_MESH = (".mesh", ".meshb")
MEDIT_SOL = (".sol", ".solb")


def default_sol_path(mesh_path):
    """The solution of the same stem as a ``.mesh``/``.meshb``: ``.sol`` or ``.solb``, the one of
    the mesh's kind first (None if there is none)."""
    stem, ext = os.path.splitext(mesh_path)
    order = (".solb", ".sol") if ext.lower() == ".meshb" else (".sol", ".solb")
    for e in order:
        if os.path.isfile(stem + e):
            return stem + e
    return None


def input_files(source, sol=None):
    """The files a source reads: the file itself and its solution companion (``--sol``, the
    ``.sol`` of a ``.mesh``'s stem, an SU2 restart beside the mesh); only those that exist."""
    if source is None:
        return []
    path = os.fspath(source)
    files = [path] if os.path.isfile(path) else []
    ext = os.path.splitext(path)[1].lower()
    companion = sol
    if companion is None and files:
        if ext in MEDIT_MESH:
            companion = default_sol_path(path)
        elif ext == ".su2":
            from .su2 import find_restart

            companion = find_restart(path)
    if companion is not None and os.path.isfile(companion):
        files.append(os.fspath(companion))
    return files


def check_not_inputs(outputs, inputs):
    """Refuse (:class:`ParameterError`) an output that is one of the input files: the same path,
    or the same file through a symbolic or hard link (compared by device and inode)."""
    from ..errors import ParameterError

    for out in outputs:
        out = os.fspath(out)
        for inp in inputs:
            same = os.path.abspath(out) == os.path.abspath(inp)
            if not same and os.path.exists(out):
                try:
                    same = os.path.samefile(out, inp)
                except OSError:
                    same = False
            if same:
                raise ParameterError(
                    f"{out}: this output is the input file {inp}; writing it would overwrite the "
                    "input. Choose another output name"
                )


def read_source(path, sol=None, max_pixels=None):
    """Read any supported file into a :class:`SourceData` (see the module table).

    ``sol``: the solution file (``.sol`` for ``.mesh``, restart for ``.su2``); by default the
    ``.sol`` of the same stem, or ``solution_flow``/``restart_flow`` ``.csv``/``.dat`` next to the
    SU2 mesh. ``max_pixels``: largest image accepted (checked from its header before decoding;
    default ``engine.params.LIMITS["max_pixels"]``). Raises :class:`SourceError` naming the
    file (and line) on any problem.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise SourceError(f"{path}: no such file")
    if os.path.isdir(path):
        raise SourceError(f"{path}: is a directory, not a file")
    ext = os.path.splitext(path)[1].lower()
    if ext in MEDIT_MESH:
        from .medit import read_mesh, read_sol

        m = read_mesh(path)
        sol_path = sol or default_sol_path(path)
        arrays, kinds = {}, {}
        if sol_path:
            for name, kind, arr in read_sol(sol_path, len(m.vertices)):
                arrays[name] = arr
                kinds[name] = kind
        data = _from_arrays(path, "medit", m.vertices, m.triangles, m.quadrilaterals, [], arrays)
        data.index_base = 1
        data.kinds.update(kinds)
        data.sol_path = sol_path
        return data
    if ext in MEDIT_SOL:
        raise SourceError(
            f"{path}: give the .mesh/.meshb file (its {ext} of the same stem is read with it, or pass --sol {path})"
        )
    if ext == ".su2":
        from .su2 import find_restart, read_restart, read_su2_mesh

        v, t, q = read_su2_mesh(path)
        sol_path = sol or find_restart(path)
        arrays, notes = {}, []
        if sol_path:
            arrays, notes = read_restart(sol_path, len(v))
            for axis, k in (("x", 0), ("y", 1)):
                if axis in arrays:
                    err = np.abs(arrays[axis] - v[:, k]).max()
                    if err > 1e-6 * max(1.0, np.abs(v).max()):
                        notes.append(f"restart column {axis} differs from the mesh points by up to {err:.3g}")
        data = _from_arrays(path, "su2", v, t, q, [], arrays, notes)
        data.sol_path = sol_path
        return data
    if ext == ".msh":
        from .gmsh import read_msh

        return _from_arrays(path, "gmsh", *read_msh(path))
    if ext == ".pos":
        from .gmsh import read_pos

        v, t, q, p, arrays = read_pos(path)
        return _from_arrays(path, "pos", v, t, q, p, arrays)
    if ext in (".vtu", ".vtk"):
        from .vtk import read_vtk

        return _from_arrays(path, "vtk", *read_vtk(path))
    from .image import IMAGE_EXTENSIONS, read_grey

    if ext in IMAGE_EXTENSIONS:
        from ..placement import limit_value

        grey = read_grey(path, limit_value("max_pixels", max_pixels))
        ny, nx = grey.shape
        return SourceData(
            path,
            "image",
            grid_vertices(ny, nx),
            None,
            {"grey": grey.ravel()},
            {"grey": "scalar"},
            grid_shape=(ny, nx),
            notes=[f"{nx}x{ny} pixels; grey levels in [0, 1], 1 unit = 1 pixel, y up"],
        )
    raise SourceError(
        f"{path}: unknown file type {ext!r}; supported: .mesh (+.sol), .meshb (+.solb), .su2 (+restart .csv/.dat), .msh, .pos, .vtu, .vtk, "
        + ", ".join(IMAGE_EXTENSIONS)
    )
