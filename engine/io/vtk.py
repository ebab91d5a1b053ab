"""VTK ``.vtu`` (XML) and legacy ``.vtk`` unstructured grids, read and written via meshio.

Point arrays become fields; a tensor array (9 components = 3×3 row-major, 4 = 2×2, 6 = VTK's
symmetric order xx yy zz xy yz xz) gives the metric from its upper-left 2×2 block. The writer
stores the metric as a 9-component point tensor named ``metric`` (ParaView reads it as a tensor).
"""

import os
import tempfile

import numpy as np

from ..errors import EngineError
from ._meshio import meshio_read, planar_cells, point_arrays


def read_vtk(path):
    """(vertices, triangles, quadrilaterals, polygons, point arrays dict) of a .vtu/.vtk file."""
    path = str(path)
    fmt = "vtu" if path.lower().endswith(".vtu") else "vtk"
    mesh = meshio_read(path, fmt)
    v, t, q, p = planar_cells(mesh, path)
    return v, t, q, p, point_arrays(mesh)


def tensor_3x3(metric):
    """(N, 3, 3) tensors with the 2-D metric rows (m11, m12, m22) in the upper-left block, 1 at zz."""
    m = np.asarray(metric, dtype=np.float64)
    out = np.zeros((len(m), 3, 3))
    out[:, 0, 0] = m[:, 0]
    out[:, 0, 1] = out[:, 1, 0] = m[:, 1]
    out[:, 1, 1] = m[:, 2]
    out[:, 2, 2] = 1.0
    return out


def write_vtu(path, vertices, triangles, point_data=None, metric=None):
    """Write a ``.vtu`` atomically: triangles, scalar/vector point arrays and the metric tensor."""
    import meshio

    path = str(path)
    v = np.asarray(vertices, dtype=np.float64)[:, :2]
    pts = np.column_stack([v, np.zeros(len(v))])
    data = {}
    for name, arr in (point_data or {}).items():
        a = np.asarray(arr, dtype=np.float64)
        if a.ndim == 2 and a.shape[1] == 2:
            a = np.column_stack([a, np.zeros(len(a))])
        data[name] = a
    if metric is not None:
        data["metric"] = tensor_3x3(metric).reshape(len(v), 9)
    mesh = meshio.Mesh(pts, [("triangle", np.asarray(triangles, np.int64))], point_data=data)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise EngineError(f"{path}: cannot write output: directory {directory} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".vtu", dir=directory)
    os.close(fd)
    try:
        meshio.write(tmp, mesh, file_format="vtu")
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise EngineError(f"{path}: cannot write output ({exc.strerror or exc})") from None
        raise
