"""The "Tensor Surfaces" operator (issue 6): 3-D tensor surfaces of a 3×3 metric as meshes.

``metric_pseudomesh.tensor_surfaces`` runs :func:`engine.surfaces.tensor_surfaces` on a
spherical metric (centre, h_r(r), angular sizes) or on a 3-D grid file (.npz, see
``engine.fields3d``) and creates one mesh object per family — "Tensor Surfaces <k>" in the
collection "Tensor Surfaces", each with its own material "Tensor Surfaces <k>" — replacing the
objects of an earlier run. Faces carry an INT attribute ``surface_id`` (which surface each
triangle belongs to); the objects carry the family's integrability measures as the custom
property ``tensor_surfaces_stats`` (JSON). A cut-away (a half-space or an octant, about the
metric's centre or a given point) removes the faces in front, against occlusion (paper Fig. 13).

Works in background mode (synchronous ``execute``); invoked from the UI, the engine runs in a
worker thread with progress in the status bar and Esc to cancel. Every bad input becomes an
operator report with the scene unchanged. Registered by ``addon/__init__.py`` from :data:`CLASSES`.
"""

import json

import bpy
import numpy as np
from bpy.props import (
    BoolProperty,
    BoolVectorProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    StringProperty,
)

from ..jobs import BackgroundJob, ModalJobOperator
from ..numba_setup import engine, errors
from .common import reported

COLLECTION = "Tensor Surfaces"
FAMILY_COLORS = ((0.80, 0.18, 0.15, 1.0), (0.20, 0.62, 0.25, 1.0), (0.18, 0.35, 0.80, 1.0))
FAMILY_LABELS = ("smallest sizes", "middle sizes", "largest sizes")


def object_name(family):
    return f"{COLLECTION} {family}"


def surfaces_collection(scene):
    """The "Tensor Surfaces" collection, created and linked to the scene if needed."""
    coll = bpy.data.collections.get(COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def family_material(family):
    """An opaque material of the family's colour (reused by name), also shown in solid view."""
    name = object_name(family)
    mat = bpy.data.materials.get(name)
    if mat is None:
        mat = bpy.data.materials.new(name)
    color = FAMILY_COLORS[family]
    mat.diffuse_color = color
    if mat.node_tree is None:  # Blender 4.2: new materials have no node tree yet
        mat.use_nodes = True
    bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = color
        bsdf.inputs["Roughness"].default_value = 0.6
    return mat


def surface_mesh(name, verts, faces, surface_id):
    """A triangle mesh with an INT face attribute ``surface_id``."""
    mesh = bpy.data.meshes.new(name)
    v = np.asarray(verts, np.float32).reshape(-1, 3)
    f = np.asarray(faces, np.int32).reshape(-1, 3)
    mesh.vertices.add(len(v))
    mesh.vertices.foreach_set("co", v.reshape(-1))
    mesh.loops.add(3 * len(f))
    mesh.loops.foreach_set("vertex_index", f.reshape(-1))
    mesh.polygons.add(len(f))
    mesh.polygons.foreach_set("loop_start", np.arange(len(f), dtype=np.int32) * 3)
    mesh.update(calc_edges=True)
    attr = mesh.attributes.new("surface_id", "INT", "FACE")
    attr.data.foreach_set("value", np.asarray(surface_id, np.int32))
    return mesh


def _remove_family_object(family):
    obj = bpy.data.objects.get(object_name(family))
    if obj is None:
        return
    mesh = obj.data if obj.type == "MESH" else None
    bpy.data.objects.remove(obj, do_unlink=True)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)


class METRIC_PSEUDOMESH_OT_tensor_surfaces(ModalJobOperator, bpy.types.Operator):
    """Tensor surfaces of a 3-D metric (spherical or a grid file): one mesh object per family"""

    bl_idname = "metric_pseudomesh.tensor_surfaces"
    bl_label = "Tensor Surfaces"
    bl_options = {"REGISTER", "UNDO"}

    source: EnumProperty(
        name="Source",
        default="SPHERICAL",
        items=[
            ("SPHERICAL", "Spherical", "Spherical metric M = R diag(h_r⁻², h_θ⁻², h_φ⁻²) Rᵀ about a centre"),
            ("FILE", "Grid File", "A 3-D metric grid file (.npz: tensors, origin, spacing; see engine.fields3d)"),
        ],
    )
    filepath: StringProperty(
        name="Grid File",
        default="",
        subtype="FILE_PATH",
        description="3-D metric grid file (.npz) when Source is Grid File",
    )
    center: FloatVectorProperty(
        name="Centre", size=3, default=(0.0, 0.0, 0.0), subtype="XYZ", description="Centre of the spherical metric"
    )
    hr: StringProperty(
        name="h_r(r)",
        default="0.08+0.06*r",
        description="Radial size as an expression of the distance r to the centre (Euclidean)",
    )
    h_theta: FloatProperty(
        name="Δθ", default=15.0, min=0.1, max=180.0, description="Polar angular size in degrees: h_θ = r·Δθ"
    )
    h_phi: FloatProperty(
        name="Δφ", default=24.0, min=0.1, max=180.0, description="Azimuthal angular size in degrees: h_φ = r·sin θ·Δφ"
    )
    box_min: FloatVectorProperty(
        name="Box Min",
        size=3,
        default=(-1.0, -1.0, -1.0),
        subtype="XYZ",
        description="Lower corner of the spherical metric's domain",
    )
    box_max: FloatVectorProperty(
        name="Box Max",
        size=3,
        default=(1.0, 1.0, 1.0),
        subtype="XYZ",
        description="Upper corner of the spherical metric's domain",
    )
    size_scale: FloatProperty(
        name="Size Scale",
        default=1.0,
        min=1e-3,
        soft_max=10.0,
        description="Multiply every target size by this (M / s²)",
    )
    resolution: IntProperty(
        name="Resolution",
        default=64,
        min=4,
        soft_max=128,
        description="Analysis-grid nodes along the longest side of the box",
    )
    families: BoolVectorProperty(
        name="Families",
        size=3,
        default=(True, True, True),
        description="Families to build (0: smallest sizes ... 2: largest)",
    )
    seed: IntProperty(name="Seed", default=0, min=0, description="Random seed of the phase fit")
    cut: EnumProperty(
        name="Cut Away",
        default="OCTANT",
        items=[
            ("NONE", "None", "Keep every face"),
            ("HALF", "Half-Space", "Remove the faces on one side of a plane through the cut origin"),
            ("OCTANT", "Octant", "Remove the faces in one octant about the cut origin"),
        ],
    )
    cut_axis: EnumProperty(
        name="Axis",
        default="X",
        items=[("X", "X", ""), ("Y", "Y", ""), ("Z", "Z", "")],
        description="Normal axis of the half-space cut",
    )
    cut_negative: BoolVectorProperty(
        name="Negative Side",
        size=3,
        default=(False, False, False),
        description="Per axis: cut away the negative side instead of the positive one",
    )
    cut_at_center: BoolProperty(
        name="Cut at Centre",
        default=True,
        description="Cut about the metric's centre (spherical) or the box centre (grid file)",
    )
    cut_origin: FloatVectorProperty(
        name="Cut Origin",
        size=3,
        default=(0.0, 0.0, 0.0),
        subtype="XYZ",
        description="Corner of the cut when Cut at Centre is off",
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "source")
        if self.source == "FILE":
            layout.prop(self, "filepath")
        else:
            for name in ("center", "hr", "h_theta", "h_phi", "box_min", "box_max"):
                layout.prop(self, name)
        for name in ("size_scale", "resolution", "families", "seed", "cut"):
            layout.prop(self, name)
        if self.cut != "NONE":
            if self.cut == "HALF":
                layout.prop(self, "cut_axis")
            layout.prop(self, "cut_negative")
            layout.prop(self, "cut_at_center")
            if not self.cut_at_center:
                layout.prop(self, "cut_origin")

    def _field(self):
        fields3d = engine("fields3d")
        if self.source == "FILE":
            path = bpy.path.abspath(self.filepath) if self.filepath else ""
            if not path:
                raise errors().SourceError("Tensor Surfaces: choose a 3-D grid file (.npz)")
            return fields3d.load_grid3d(path, size_scale=self.size_scale)
        return fields3d.SphericalField(
            center=tuple(self.center),
            hr=self.hr,
            h_theta=self.h_theta,
            h_phi=self.h_phi,
            bbox=tuple(self.box_min) + tuple(self.box_max),
            size_scale=self.size_scale,
        )

    def _cut_origin(self, field):
        if not self.cut_at_center:
            return np.array(self.cut_origin, np.float64)
        centre = getattr(field, "center", None)
        if centre is not None:
            return np.asarray(centre, np.float64)
        return 0.5 * (np.asarray(field.bbox[:3]) + np.asarray(field.bbox[3:]))

    def _prepare(self):
        """The field and the engine call's options; raises EngineError on bad input."""
        fams = tuple(k for k in range(3) if self.families[k])
        if not fams:
            raise errors().ParameterError("Tensor Surfaces: select at least one family")
        return self._field(), dict(resolution=self.resolution, families=fams, seed=self.seed)

    def _build(self, context, field, result):
        """Write the result into the scene (only called once the engine has succeeded)."""
        surfaces = engine("surfaces")
        origin = self._cut_origin(field)
        signs = tuple(-1.0 if neg else 1.0 for neg in self.cut_negative)
        coll = surfaces_collection(context.scene)
        made = []
        for fam in result.families:
            verts, faces, sid = surfaces.cut_away(
                fam.verts, fam.faces, fam.surface_id, self.cut.lower(), origin, self.cut_axis.lower(), signs
            )
            _remove_family_object(fam.family)
            name = object_name(fam.family)
            mesh = surface_mesh(name, verts, faces, sid)
            mesh.materials.append(family_material(fam.family))
            obj = bpy.data.objects.new(name, mesh)
            obj["tensor_surfaces_family"] = fam.family
            obj["tensor_surfaces_stats"] = json.dumps(fam.stats)
            obj["tensor_surfaces_source"] = json.dumps(result.source)
            coll.objects.link(obj)
            made.append((obj, fam))
        view_layer = context.view_layer
        for other in view_layer.objects.selected:
            if other is not None:
                other.select_set(False)
        if made:
            view_layer.objects.active = made[0][0]
            for obj, _ in made:
                obj.select_set(True)
        parts = [
            f"{fam.family}: {fam.n_surfaces} surfaces (twist {_fmt(fam.stats['twist']['median'])})" for _, fam in made
        ]
        self.report({"INFO"}, f"Tensor Surfaces in {result.timings['total']:.1f} s — " + "; ".join(parts))
        return {"FINISHED"}

    @reported
    def execute(self, context):
        field, options = self._prepare()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            result = engine("surfaces").tensor_surfaces(
                field, progress=lambda f, _m: wm.progress_update(int(100 * f)), **options
            )
        finally:
            wm.progress_end()
        return self._build(context, field, result)

    # interactive: the engine runs in a worker thread (jobs.py), progress in the status bar, Esc cancels
    @reported
    def start_job(self, context):
        field, options = self._prepare()
        surfaces = engine("surfaces")
        self._field_obj = field

        def work(progress, cancel):
            return surfaces.tensor_surfaces(field, progress=progress, cancel=cancel, **options)

        return BackgroundJob(work, label="Tensor surfaces", name="metric-pseudomesh-surfaces").start()

    @reported
    def finish_job(self, context, job):
        if job.error is not None:
            raise job.error
        return self._build(context, self._field_obj, job.result)


def _fmt(v):
    return "n/a" if v is None else f"{v:.2g}"


CLASSES = [METRIC_PSEUDOMESH_OT_tensor_surfaces]
