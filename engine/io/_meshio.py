"""Reading through meshio (VTK, Gmsh ``.msh``, SU2), with its chatter silenced and its errors
turned into :class:`SourceError`."""

import contextlib
import io as _io
import os

import numpy as np

from ..errors import SourceError


def meshio_read(path, file_format=None):
    """``meshio.read`` that raises :class:`SourceError` naming the file on any failure."""
    import meshio

    path = str(path)
    if not os.path.isfile(path):
        raise SourceError(f"{path}: no such file")
    sink = _io.StringIO()
    try:
        with quiet_meshio(sink):
            return meshio.read(path, file_format=file_format)
    except (Exception, SystemExit) as exc:  # ReadError, ValueError, IndexError, ...; sys.exit(1) on some
        msg = failure_reason(exc, sink)
        raise SourceError(
            f"{path}: cannot be read as {file_format or 'a mesh'} ({msg}; truncated or not this format?)"
        ) from None


@contextlib.contextmanager
def quiet_meshio(sink):
    """Send meshio's prints and log records to ``sink`` while reading."""
    import logging

    handler = logging.StreamHandler(sink)
    loggers = [logging.getLogger(), logging.getLogger("meshio")]
    saved = [(lg, lg.handlers[:], lg.propagate) for lg in loggers]
    try:
        for lg in loggers:
            lg.handlers = [handler]
        loggers[1].propagate = False
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            yield
    finally:
        for lg, handlers, propagate in saved:
            lg.handlers = handlers
            lg.propagate = propagate


def failure_reason(exc, sink):
    """What went wrong, for a message: the exception's text, or (meshio calls sys.exit after
    printing its reason) the last meaningful line it printed."""
    if not isinstance(exc, SystemExit):
        text = str(exc).strip()
        if text:
            return text.splitlines()[0][:200]
    lines = [ln.strip() for ln in sink.getvalue().splitlines() if ln.strip()]
    # the reader's own reason comes before meshio's "Error: Couldn't read file ..." (which rich
    # may wrap over several lines)
    cut = next((k for k, ln in enumerate(lines) if ln.startswith("Error:")), len(lines))
    if lines[:cut]:
        return lines[cut - 1][:200]
    return type(exc).__name__ if not isinstance(exc, SystemExit) else "no valid data found"


def planar_cells(mesh, path):
    """(vertices (N, 2), triangles (T, 3), quadrilaterals (Q, 4), polygons list) of a meshio mesh."""
    pts = np.asarray(mesh.points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise SourceError(f"{path}: no 2-D points")
    if pts.shape[1] == 3 and len(pts) and np.ptp(pts[:, 2]) > 1e-9 * max(1.0, np.abs(pts[:, :2]).max()):
        raise SourceError(f"{path}: points are not in a plane z = const; 2-D meshes only")
    tris, quads, polys = [], [], []
    for block in mesh.cells:
        data = np.asarray(block.data, np.int64) if not isinstance(block.data, list) else block.data
        if block.type == "triangle":
            tris.append(data)
        elif block.type == "quad":
            quads.append(data)
        elif block.type == "polygon" or block.type.startswith("polygon"):
            polys.extend(list(np.atleast_2d(data)))
        elif block.type in ("tetra", "hexahedron", "wedge", "pyramid", "tetra10", "hexahedron20"):
            raise SourceError(f"{path}: {block.type} cells: 3-D meshes are not supported")
        elif block.type in ("triangle6", "triangle7", "quad8", "quad9"):
            nodes = {"triangle6": 3, "triangle7": 3, "quad8": 4, "quad9": 4}[block.type]
            (tris if nodes == 3 else quads).append(data[:, :nodes])
    t = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    q = np.concatenate(quads) if quads else np.zeros((0, 4), np.int64)
    if len(t) + len(q) + len(polys) == 0:
        raise SourceError(f"{path}: no triangles, quadrilaterals or polygons")
    return np.ascontiguousarray(pts[:, :2]), t, q, polys


def point_arrays(mesh):
    """meshio point_data as dict name -> (N, k) or (N,) float64 arrays (tensors flattened)."""
    out = {}
    for name, arr in mesh.point_data.items():
        a = np.asarray(arr, dtype=np.float64)
        if a.ndim > 2:
            a = a.reshape(len(a), -1)
        if a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        out[str(name)] = np.ascontiguousarray(a)
    return out
