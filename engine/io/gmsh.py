"""Gmsh inputs: ``.msh`` meshes with ``$NodeData`` (via meshio) and ``.pos`` list-based views.

``.msh``: each ``$NodeData`` view is a point array; 9 components are a 3×3 tensor (row-major),
the 2-D metric being its upper-left 2×2 block; 3 components may be read as (m11, m12, m22).

``.pos`` (list views)::

    View "name" {
      TT(x1,y1,z1, x2,y2,z2, x3,y3,z3){t11,t12,...,t33 at node 1, ... at node 3};
      TP(x,y,z){t11,...,t33};   ST(...){s1,s2,s3};   VT(...){...};  TQ/SQ/VQ (quadrangles)
    };

Element records are S (scalar, 1 value per node), V (vector, 3), T (tensor, 9); shapes
P (point), L (line, ignored for the mesh), T (triangle), Q (quadrangle). Only the first time
step is read. Nodes with identical coordinates are merged; each view becomes one field
(named after the view). When the views hold points only (TP/SP/VP), the mesh is the Delaunay
triangulation of the points (:mod:`engine.delaunay`; convex: holes are not known then;
counter-clockwise triangles).
"""

import re

import numpy as np

from ..delaunay import DelaunayError, delaunay
from ..errors import SourceError
from ._meshio import meshio_read, planar_cells, point_arrays
from ._text import read_text

_NODES = {"P": 1, "L": 2, "T": 3, "Q": 4}
_COMPS = {"S": 1, "V": 3, "T": 9}
_VIEW = re.compile(r'View\s*(?:"([^"]*)")?\s*\{', re.S)
_ELEMENT = re.compile(r"\b([SVT])([PLTQ])\s*\(([^)]*)\)\s*\{([^}]*)\}\s*;", re.S)


def read_msh(path):
    """(vertices, triangles, quadrilaterals, polygons, point arrays dict) of a Gmsh ``.msh``."""
    path = str(path)
    mesh = meshio_read(path, "gmsh")
    v, t, q, p = planar_cells(mesh, path)
    arrays = point_arrays(mesh)
    arrays.pop("gmsh:dim_tags", None)
    return v, t, q, p, arrays


def _numbers(text, path, offset, source_text, what):
    try:
        return np.array([float(s) for s in text.replace("\n", " ").split(",") if s.strip()])
    except ValueError:
        line = source_text.count("\n", 0, offset) + 1
        raise SourceError(f"{path}:{line}: {what}: not a list of numbers") from None


def read_pos(path):
    """(vertices, triangles, quadrilaterals, polygons, fields dict) of a Gmsh ``.pos`` file."""
    path = str(path)
    text = read_text(path)
    views = list(_VIEW.finditer(text))
    if not views:
        raise SourceError(f'{path}: no View "name" {{ ... }} block (not a Gmsh .pos list view?)')
    coords, per_view = [], []
    for k, vm in enumerate(views):
        name = vm.group(1) or f"view{k}"
        end = views[k + 1].start() if k + 1 < len(views) else len(text)
        body_start = vm.end()
        records = []
        for em in _ELEMENT.finditer(text, body_start, end):
            kind, shape = em.group(1), em.group(2)
            nn, nc = _NODES[shape], _COMPS[kind]
            line = text.count("\n", 0, em.start()) + 1
            xyz = _numbers(em.group(3), path, em.start(), text, f"{kind}{shape} coordinates")
            vals = _numbers(em.group(4), path, em.start(), text, f"{kind}{shape} values")
            if len(xyz) != 3 * nn:
                raise SourceError(f"{path}:{line}: {kind}{shape} needs {3 * nn} coordinates, got {len(xyz)}")
            if len(vals) < nn * nc or len(vals) % (nn * nc):
                raise SourceError(f"{path}:{line}: {kind}{shape} needs {nn * nc} values per time step, got {len(vals)}")
            records.append((kind, shape, xyz.reshape(nn, 3)[:, :2], vals[: nn * nc].reshape(nn, nc)))
            coords.append(xyz.reshape(nn, 3)[:, :2])
        if not records:
            line = text.count("\n", 0, vm.start()) + 1
            raise SourceError(f"{path}:{line}: view {name!r} has no elements (truncated file?)")
        kinds = {r[0] for r in records}
        if len(kinds) > 1:
            raise SourceError(f"{path}: view {name!r} mixes scalar, vector and tensor elements")
        per_view.append((name, records))
    allxy = np.concatenate(coords)
    nodes, inverse = np.unique(allxy, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    tris, quads = [], []
    fields = {}
    pos = 0
    seen_cells = set()
    for name, records in per_view:
        nc = _COMPS[records[0][0]]
        arr = np.full((len(nodes), nc), np.nan)
        for kind, shape, xy, vals in records:
            ids = inverse[pos: pos + len(xy)]
            pos += len(xy)
            arr[ids] = vals
            key = tuple(sorted(ids))
            if shape in "TQ" and key not in seen_cells:
                seen_cells.add(key)
                (tris if shape == "T" else quads).append(ids)
        fields[name] = arr[:, 0] if nc == 1 else arr
    if tris or quads:
        t = np.array(tris, np.int64).reshape(-1, 3)
        q = np.array(quads, np.int64).reshape(-1, 4)
    else:
        if len(nodes) < 3:
            raise SourceError(f"{path}: fewer than 3 distinct points; cannot make a mesh")
        try:
            t = delaunay(nodes)
        except DelaunayError:
            raise SourceError(f"{path}: all points are collinear; cannot make a mesh") from None
        q = np.zeros((0, 4), np.int64)
    return np.ascontiguousarray(nodes), t, q, [], fields
