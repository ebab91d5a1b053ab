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

VIEW = (1.0, 0.8, 0.7)     # direction (3-D metric coordinates) the camera looks from: into the cut octant
RESOLUTION = 64            # analysis grid of engine.surfaces (nodes along the box's longest side)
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
    result = cases._timed(("surfaces", res), f"tensor surfaces {res}³",
                          lambda: cases.eng("surfaces").tensor_surfaces(field, resolution=res, seed=cases.SEED))
    return field, result


def cut_meshes(field, result):
    """Per family: (family, verts (V, 3), faces (F, 3), surface_id (F,)) with the octant cut away."""
    surfaces = cases.eng("surfaces")
    origin = np.asarray(field.center, np.float64)
    out = []
    for fam in result.families:
        v, f, sid = surfaces.cut_away(fam.verts, fam.faces, fam.surface_id, "octant", origin, "x", (1.0, 1.0, 1.0))
        out.append((fam.family, np.asarray(v, np.float64), f, sid))
    return out


def view_window(meshes, rotation, margin=0.04):
    """The (xmin, ymin, xmax, ymax) of the rotated vertices, padded by ``margin`` of the larger side."""
    pts = np.concatenate([v for _, v, _, _ in meshes]) @ rotation.T
    lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    pad = margin * float(np.max(hi - lo))
    return (lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)


def surfaces_panel(panel, meshes, rotation):
    """Write the cut surfaces into ``panel`` (rotated into view coordinates) and add a sun."""
    ops_s = importlib.import_module("metric_pseudomesh.addon.operators.surfaces")
    rot4 = Matrix([list(r) + [0.0] for r in rotation] + [[0.0, 0.0, 0.0, 1.0]])
    for family, v, f, sid in meshes:
        name = f"{panel.figure.name} surfaces {family}"
        mesh = ops_s.surface_mesh(name, v, f, sid)
        mesh.materials.append(ops_s.family_material(family))
        obj = bpy.data.objects.new(name, mesh)
        panel._link(obj, layer=0)
        obj.matrix_basis = rot4
    sun_data = bpy.data.lights.new(f"{panel.figure.name} sun", "SUN")
    sun_data.energy = 3.0
    sun_data.angle = 0.2
    sun = bpy.data.objects.new(f"{panel.figure.name} sun", sun_data)
    sun.rotation_euler = (0.6, -0.5, 0.0)     # from the upper left, in front
    panel.figure.collection.objects.link(sun)
