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
from ._text import Fallback, parse_numbers, read_text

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


# inside a view: a record, a text annotation (T2/T3, skipped) or the view's closing "};"
_RECORD = re.compile(
    r"\s*(?:([SVT])([PLTQ])\s*\(([^(){};\"]*)\)\s*\{([^(){};\"]*)\}\s*;"
    r"|(T[23]\s*\([^)]*\)\s*\{[^}]*\}\s*;)|(\}\s*;))"
)
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def _blank(m):
    """A comment replaced by spaces, its newlines kept (line numbers stay right)."""
    return re.sub(r"[^\n]", " ", m.group(0))


def _line(text, offset):
    return text.count("\n", 0, offset) + 1


def _view_records(text, path, name, start):
    """The records of the view whose body starts at ``start``: (list of (kind, shape, xyz
    text, values text, offset), offset after the closing "};"). A view not closed by "};", or
    text that is no record, is a :class:`SourceError` naming the line."""
    recs = []
    pos = start
    match = _RECORD.match
    while True:
        m = match(text, pos)
        if m is None:
            rest = text[pos:].lstrip()
            at = len(text) - len(rest)
            if not rest or rest.startswith("View"):
                raise SourceError(f"{path}:{_line(text, at)}: view {name!r} is not closed by '}};' (truncated file?)")
            if "};" not in rest:
                raise SourceError(
                    f"{path}:{_line(text, at)}: view {name!r}: the file ends inside a record, and the "
                    "view is not closed by '};' (truncated file?)"
                )
            snippet = rest[:40].splitlines()[0]
            raise SourceError(
                f"{path}:{_line(text, at)}: view {name!r}: unexpected {snippet!r} (expected a record "
                "such as TT(x1,y1,z1,...){v1,...}; or the view's closing '};'; truncated file?)"
            )
        pos = m.end()
        if m.group(6):
            return recs, pos
        if m.group(1):
            recs.append((m.group(1), m.group(2), m.group(3), m.group(4), m.start(1)))


def _parse_group(recs, text, path, kind, shape):
    """(xy (R, nn, 2), values (R, nn, nc)) of records of one kind and shape, numbers parsed by
    numpy in one go; errors (per record, by the slow path) name the line."""
    nn, nc = _NODES[shape], _COMPS[kind]
    xyz_text = ",".join(r[2] for r in recs)
    val_text = ",".join(r[3] for r in recs)
    ncoord = np.array([r[2].count(",") + 1 for r in recs])
    nval = np.array([r[3].count(",") + 1 for r in recs])
    xyz = vals = None
    if (ncoord == 3 * nn).all():
        try:
            xyz = parse_numbers(xyz_text.replace(",", " ").encode("latin-1"))
            vals = parse_numbers(val_text.replace(",", " ").encode("latin-1"))
        except Fallback:
            pass
    if (
        xyz is None
        or vals is None
        or len(xyz) != 3 * nn * len(recs)
        or len(vals) != nval.sum()
        or ((nval < nn * nc) | (nval % (nn * nc) != 0)).any()
    ):
        # something to report (or unusual spacing, empty items): the per-record reader says what
        out_xy, out_v = [], []
        for _kind, _shape, ctext, vtext, at in recs:
            line = _line(text, at)
            c = _numbers(ctext, path, at, text, f"{kind}{shape} coordinates")
            v = _numbers(vtext, path, at, text, f"{kind}{shape} values")
            if len(c) != 3 * nn:
                raise SourceError(f"{path}:{line}: {kind}{shape} needs {3 * nn} coordinates, got {len(c)}")
            if len(v) < nn * nc or len(v) % (nn * nc):
                raise SourceError(f"{path}:{line}: {kind}{shape} needs {nn * nc} values per time step, got {len(v)}")
            out_xy.append(c.reshape(nn, 3)[:, :2])
            out_v.append(v[: nn * nc].reshape(nn, nc))
        return np.array(out_xy).reshape(-1, nn, 2), np.array(out_v).reshape(-1, nn, nc)
    xy = xyz.reshape(len(recs), nn, 3)[:, :, :2]
    first = np.concatenate([[0], np.cumsum(nval)[:-1]])  # first value of each record
    take = first[:, None] + np.arange(nn * nc)[None, :]  # the first time step only
    return xy, vals[take].reshape(len(recs), nn, nc)


def read_pos(path):
    """(vertices, triangles, quadrilaterals, polygons, fields dict) of a Gmsh ``.pos`` file.

    Comments (``//``, ``/* */``) and text annotations (T2, T3) are skipped. A view not closed
    by ``};`` (a truncated file) or text in a view that is no record is an error naming the line.
    """
    path = str(path)
    text = read_text(path)
    if "/" in text:
        text = _COMMENTS.sub(_blank, text)
    views = []
    pos = 0
    while True:
        vm = _VIEW.search(text, pos)
        if vm is None:
            break
        name = vm.group(1) or f"view{len(views)}"
        recs, pos = _view_records(text, path, name, vm.end())
        views.append((name, recs, vm.start()))
    if not views:
        raise SourceError(f'{path}: no View "name" {{ ... }} block (not a Gmsh .pos list view?)')
    per_view = []
    for name, recs, at in views:
        if not recs:
            raise SourceError(f"{path}:{_line(text, at)}: view {name!r} has no elements (truncated file?)")
        kinds = {r[0] for r in recs}
        if len(kinds) > 1:
            raise SourceError(f"{path}: view {name!r} mixes scalar, vector and tensor elements")
        # group the records by shape, keeping each record's place in the view
        shapes = np.array([r[1] for r in recs])
        order, xy_parts, val_parts = [], [], []
        for shape in sorted(set(shapes.tolist())):
            idx = np.flatnonzero(shapes == shape)
            xy, vals = _parse_group([recs[i] for i in idx], text, path, recs[0][0], shape)
            order.append(np.repeat(idx, _NODES[shape]) * 4 + np.tile(np.arange(_NODES[shape]), len(idx)))
            xy_parts.append(xy.reshape(-1, 2))
            val_parts.append(vals.reshape(len(xy.reshape(-1, 2)), -1))
        perm = np.argsort(np.concatenate(order), kind="stable")  # nodes back in file order
        per_view.append((name, shapes, np.concatenate(xy_parts)[perm], np.concatenate(val_parts)[perm]))
    allxy = np.concatenate([v[2] for v in per_view])
    nodes, inverse = np.unique(allxy, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    fields = {}
    cells = {"T": [], "Q": []}
    pos = 0
    for name, shapes, xy, vals in per_view:
        nnodes = np.array([_NODES[sh] for sh in shapes])
        ids = inverse[pos : pos + len(xy)]
        pos += len(xy)
        arr = np.full((len(nodes), vals.shape[1]), np.nan)
        arr[ids] = vals  # later records win, as in the file
        starts = np.concatenate([[0], np.cumsum(nnodes)[:-1]])
        for shape in "TQ":
            sel = starts[shapes == shape]
            if len(sel):
                cells[shape].append(ids[sel[:, None] + np.arange(_NODES[shape])[None, :]])
        fields[name] = arr[:, 0] if vals.shape[1] == 1 else arr
    out = {}
    for shape in "TQ":
        c = np.concatenate(cells[shape]) if cells[shape] else np.zeros((0, _NODES[shape]), np.int64)
        if len(c):
            _, first = np.unique(np.sort(c, axis=1), axis=0, return_index=True)  # each cell once, first kept
            c = c[np.sort(first)]
        out[shape] = c.astype(np.int64)
    if len(out["T"]) or len(out["Q"]):
        t, q = out["T"].reshape(-1, 3), out["Q"].reshape(-1, 4)
    else:
        if len(nodes) < 3:
            raise SourceError(f"{path}: fewer than 3 distinct points; cannot make a mesh")
        try:
            t = delaunay(nodes)
        except DelaunayError:
            raise SourceError(f"{path}: all points are collinear; cannot make a mesh") from None
        q = np.zeros((0, 4), np.int64)
    return np.ascontiguousarray(nodes), t, q, [], fields
