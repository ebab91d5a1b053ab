"""The cut-away of the tensor surfaces (against occlusion, paper Fig. 13).

Part of :mod:`engine.surfaces` (see its docstring for the conventions and the products)."""

import numpy as np

from ..errors import ParameterError
from .extraction import compact_mesh

# ----------------------------------------------------------------------------------------------
# cut-away (against occlusion, paper Fig. 13)
# ----------------------------------------------------------------------------------------------
CUT_MODES = ("none", "half", "octant")
AXES = {"x": 0, "y": 1, "z": 2}


def split_by_plane(verts, faces, surface_id, axis, offset):
    """Split the triangles crossing the plane x_axis = offset so that every triangle lies on one
    side of it (new vertices on the cut edges are shared by both sides; orientation kept).

    Returns (verts, faces, surface_id).
    """
    verts = np.asarray(verts, np.float64)
    faces = np.asarray(faces, np.int64)
    surface_id = np.asarray(surface_id)
    if len(faces) == 0:
        return verts, faces, surface_id
    d = verts[:, axis] - float(offset)
    pos = d > 0
    npos = pos[faces].sum(axis=1)
    cross = (npos == 1) | (npos == 2)
    if not cross.any():
        return verts, faces, surface_id
    f = faces[cross]
    p = pos[f]
    # rotate each crossing triangle so that its lone vertex (the one alone on its side) is first
    lone = np.where(npos[cross] == 1, np.argmax(p, axis=1), np.argmin(p, axis=1))
    idx = (lone[:, None] + np.arange(3)) % 3
    f = np.take_along_axis(f, idx, axis=1)
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    # new vertices on edges a-b and a-c, welded per edge
    ea = np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)])
    key = np.sort(ea, axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    u0, u1 = uniq[:, 0], uniq[:, 1]
    t = d[u0] / (d[u0] - d[u1])
    new_verts = verts[u0] + t[:, None] * (verts[u1] - verts[u0])
    base = len(verts)
    pab = base + inverse[: len(a)]
    pac = base + inverse[len(a) :]
    pieces = np.concatenate([np.stack([a, pab, pac], 1), np.stack([pab, b, c], 1), np.stack([pab, c, pac], 1)])
    sid_c = surface_id[cross]
    out_faces = np.concatenate([faces[~cross], pieces])
    out_sid = np.concatenate([surface_id[~cross], sid_c, sid_c, sid_c])
    out_verts = np.concatenate([verts, new_verts])
    tri = out_verts[out_faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area2 > 1e-14 * max(1.0, float(np.abs(verts).max())) ** 2
    return out_verts, out_faces[keep], out_sid[keep]


def cut_away(verts, faces, surface_id, mode="octant", origin=(0.0, 0.0, 0.0), axis="x", signs=(1, 1, 1)):
    """Clip away a half-space or an octant; returns (verts, faces, surface_id).

    mode "half": removes the half-space signs[a]·(x_a − origin_a) > 0 with a = ``axis``;
    "octant": removes the octant where signs[d]·(x_d − origin_d) > 0 for d = x, y, z; "none":
    keeps all. Triangles crossing the cut planes are split on them, so the cut is exact.
    Surface ids are kept (a cut surface keeps its id even if it falls apart).
    """
    if mode not in CUT_MODES:
        raise ParameterError(f"cut mode must be one of {', '.join(CUT_MODES)}, got {mode!r}")
    if axis not in AXES:
        raise ParameterError(f"cut axis must be x, y or z, got {axis!r}")
    s = np.sign(np.asarray(signs, np.float64).reshape(-1))
    if s.shape != (3,) or (s == 0).any():
        raise ParameterError(f"cut signs must be 3 non-zero numbers, got {signs!r}")
    o = np.asarray(origin, np.float64).reshape(-1)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ParameterError(f"cut origin must be 3 finite numbers, got {origin!r}")
    verts, faces, surface_id = np.asarray(verts, np.float64), np.asarray(faces, np.int64), np.asarray(surface_id)
    if mode == "none" or len(faces) == 0:
        return verts, faces, surface_id
    planes = (AXES[axis],) if mode == "half" else (0, 1, 2)
    for d in planes:
        verts, faces, surface_id = split_by_plane(verts, faces, surface_id, d, o[d])
    c = verts[faces].mean(axis=1) - o
    side = s * c > 0
    removed = side[:, AXES[axis]] if mode == "half" else side.all(axis=1)
    v, f = compact_mesh(verts, faces, ~removed)
    return v, f, surface_id[~removed]
