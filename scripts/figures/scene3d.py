"""Fig. 13 in Blender: the tensor surfaces of a spherical metric, shaded, seen obliquely.

The surfaces come from engine.surfaces (through the add-on, as its Tensor Surfaces operator),
one octant cut away about the metric's centre, in the add-on's family colours. The panel's data
coordinates are the *view* coordinates of :func:`view_rotation` (x right, y up, z towards the
camera), so the figure's top orthographic camera sees the surfaces from the direction ``VIEW``.
"""

import importlib

import bpy
import numpy as np
from mathutils import Matrix

from . import cases

VIEW = (1.0, 0.8, 0.7)  # direction (3-D metric coordinates) the camera looks from: into the cut octant
RESOLUTION = 64  # analysis grid of engine.surfaces (nodes along the box's longest side)
QUICK_RESOLUTION = 32


def view_rotation(view=VIEW, up=(0.0, 0.0, 1.0)):
    """3×3 rotation taking ``view`` to +z and ``up`` to the +y side of the image plane."""
    w = np.asarray(view, np.float64)
    w /= np.linalg.norm(w)
    u = np.asarray(up, np.float64) - np.dot(up, w) * w
    u /= np.linalg.norm(u)
    return np.stack([np.cross(u, w), u, w])


def spherical_surfaces(quick):
    """(field, engine.surfaces.SurfaceSet) of the add-on's default spherical metric, once per run."""
    res = QUICK_RESOLUTION if quick else RESOLUTION
    field = cases.eng("fields3d").SphericalField()
    result = cases._timed(
        ("surfaces", res),
        f"tensor surfaces {res}³",
        lambda: cases.eng("surfaces").tensor_surfaces(field, resolution=res, seed=cases.SEED),
    )
    return field, result


SUN_ENERGY = 3.2
SUN_ROTATION = (0.35, -0.3, 0.0)  # radians about x, y: tilted from the camera's axis towards the upper left
BALL = 0.92  # the surfaces are clipped to a ball of this × the box's half-width about the centre


def split_by_sphere(verts, faces, surface_id, center, radius):
    """Split the triangles crossing the sphere |x − center| = radius so that each lies on one side;
    the new vertices (on the cut edges, shared by both sides) are put exactly on the sphere.
    Returns (verts, faces, surface_id)."""
    verts = np.asarray(verts, np.float64)
    faces = np.asarray(faces, np.int64)
    surface_id = np.asarray(surface_id)
    if len(faces) == 0:
        return verts, faces, surface_id
    d = np.linalg.norm(verts - center, axis=1) - radius
    pos = d > 0
    npos = pos[faces].sum(axis=1)
    cross = (npos == 1) | (npos == 2)
    if not cross.any():
        return verts, faces, surface_id
    f = faces[cross]
    p = pos[f]
    lone = np.where(npos[cross] == 1, np.argmax(p, axis=1), np.argmin(p, axis=1))
    f = np.take_along_axis(f, (lone[:, None] + np.arange(3)) % 3, axis=1)
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    key = np.sort(np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)]), axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    u0, u1 = uniq[:, 0], uniq[:, 1]
    t = d[u0] / (d[u0] - d[u1])
    nv = verts[u0] + t[:, None] * (verts[u1] - verts[u0])
    r = nv - center
    nv = center + radius * r / np.maximum(np.linalg.norm(r, axis=1), 1e-300)[:, None]
    base = len(verts)
    pab, pac = base + inverse[: len(a)], base + inverse[len(a) :]
    pieces = np.concatenate([np.stack([a, pab, pac], 1), np.stack([pab, b, c], 1), np.stack([pab, c, pac], 1)])
    sid_c = surface_id[cross]
    return (
        np.concatenate([verts, nv]),
        np.concatenate([faces[~cross], pieces]),
        np.concatenate([surface_id[~cross], sid_c, sid_c, sid_c]),
    )


def clip_to_ball(verts, faces, surface_id, center, radius):
    """Keep the parts of the surfaces inside the ball (cut exactly on its sphere)."""
    surfaces = cases.eng("surfaces")
    v, f, sid = split_by_sphere(verts, faces, surface_id, center, radius)
    inside = np.linalg.norm(v[f].mean(axis=1) - center, axis=1) < radius
    v, f = surfaces.compact_mesh(v, f, inside)
    return v, f, sid[inside]


def cut_meshes(field, result):
    """Per family: (family, verts (V, 3), faces (F, 3), surface_id (F,)) clipped to a ball about
    the metric's centre (no ragged ends where the surfaces meet the analysis box), the octant
    cut away."""
    surfaces = cases.eng("surfaces")
    origin = np.asarray(field.center, np.float64)
    box = np.asarray(field.bbox, np.float64)
    radius = BALL * 0.5 * float(np.min(box[3:] - box[:3]))
    out = []
    for fam in result.families:
        v, f, sid = clip_to_ball(fam.verts, fam.faces, fam.surface_id, origin, radius)
        v, f, sid = surfaces.cut_away(v, f, sid, "octant", origin, "x", (1.0, 1.0, 1.0))
        out.append((fam.family, np.asarray(v, np.float64), f, sid))
    return out


def view_window(meshes, rotation, margin=0.04):
    """The (xmin, ymin, xmax, ymax) of the rotated vertices, padded by ``margin`` of the larger side."""
    pts = np.concatenate([v for _, v, _, _ in meshes]) @ rotation.T
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    pad = margin * float(np.max(hi - lo))
    return (lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)


AMBIENT = 0.3  # emission strength in the family colour: light in the shadows that needs no sampling


def _with_ambient(mat):
    """The add-on's family material with a faint emission of its own colour (a noise-free ambient
    term: the shadowed interior is dim, not black and not grainy)."""
    bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None) if mat.node_tree else None
    if bsdf is not None and "Emission Color" in bsdf.inputs:
        bsdf.inputs["Emission Color"].default_value = bsdf.inputs["Base Color"].default_value
        bsdf.inputs["Emission Strength"].default_value = AMBIENT
    return mat


def surfaces_panel(panel, meshes, rotation):
    """Write the cut surfaces into ``panel`` (rotated into view coordinates) and add a sun."""
    ops_s = importlib.import_module("metric_pseudomesh.addon.operators.surfaces")
    rot4 = Matrix([list(r) + [0.0] for r in rotation] + [[0.0, 0.0, 0.0, 1.0]])
    for family, v, f, sid in meshes:
        name = f"{panel.figure.name} surfaces {family}"
        mesh = ops_s.surface_mesh(name, v, f, sid)
        mesh.materials.append(_with_ambient(ops_s.family_material(family)))
        obj = bpy.data.objects.new(name, mesh)
        panel._link(obj, layer=0)
        obj.matrix_basis = rot4
    # light without sampling noise: one point-like sun (Cycles picks one light per sample, so a
    # second light or the world's soft light leave grain, worst in the shadowed interior), from
    # the upper left, close enough to the view direction to light the inside of the cut octant
    data = bpy.data.lights.new(f"{panel.figure.name} sun", "SUN")
    data.energy = SUN_ENERGY
    data.angle = 0.0
    sun = bpy.data.objects.new(f"{panel.figure.name} sun", data)
    sun.rotation_euler = SUN_ROTATION
    panel.figure.collection.objects.link(sun)
