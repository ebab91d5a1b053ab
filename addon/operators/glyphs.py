"""Add Glyphs: the metric as ellipses (the "Metric Glyphs" Geometry-Nodes group of
``addon/glyphs.py``) on a curves object reading the source, or on the source itself."""

import bpy
from bpy.props import BoolProperty

from .. import attributes, curves, glyphs, tracing
from ..props import settings as scene_settings
from .common import reported


class METRIC_PSEUDOMESH_OT_add_glyphs(bpy.types.Operator):
    """Show the metric as ellipses (Geometry Nodes "Metric Glyphs") on a "<source> glyphs" curves object"""

    bl_idname = "metric_pseudomesh.add_glyphs"
    bl_label = "Add Glyphs"
    bl_options = {"REGISTER", "UNDO"}

    in_place: BoolProperty(
        name="On the Object Itself",
        default=False,  # undo: see docs/blender-addon.md
        description="Add the modifier to the source object instead of a '<source> glyphs' curves object reading it",
    )

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s)
        mesh = attributes.mesh_of(obj)
        tensors = attributes.read_vector_attribute(mesh, s.metric_attribute, obj.name)
        n_bad = int(attributes.non_spd_rows(tensors).sum())
        width = s.glyph_line_width
        if not width:
            verts = attributes.vertices_local(mesh)
            if len(verts) == 0:
                raise attributes.MeshInputError(f"mesh {obj.name!r} has no vertices")
            lo, hi = verts[:, :2].min(axis=0), verts[:, :2].max(axis=0)
            width = curves.default_line_width((lo[0], lo[1], hi[0], hi[1])) * 0.5
        source = None
        if self.in_place:
            target = obj
        else:  # a Curves object (Cycles renders curves only there) reading the source's vertices
            source = obj
            name = f"{obj.name} glyphs"
            target = bpy.data.objects.get(name)
            if target is None or target.get(curves.OWNER_KEY) != obj.name or target.type != "CURVES":
                target = bpy.data.objects.new(name, bpy.data.hair_curves.new(name))
                target[curves.OWNER_KEY] = obj.name
                for coll in obj.users_collection:
                    coll.objects.link(target)
                target.parent = obj
                target.matrix_parent_inverse.identity()
        mat = curves.flat_material("Metric glyph", (0.05, 0.05, 0.05))
        if not target.data.materials:
            target.data.materials.append(mat)
        glyphs.add_glyphs(
            target,
            attribute=s.metric_attribute,
            scale=s.glyph_scale,
            resolution=s.glyph_resolution,
            density=s.glyph_density,
            line_width=width,
            material=mat,
            source=source,
        )
        self.report({"INFO"}, f"{target.name}: Metric Glyphs on attribute {s.metric_attribute!r}")
        if n_bad:
            self.report(
                {"WARNING"},
                f"mesh {obj.name!r}, attribute {s.metric_attribute!r}: {n_bad} of "
                f"{len(tensors)} tensors are not symmetric positive-definite; they get no glyph",
            )
        return {"FINISHED"}


CLASSES = [METRIC_PSEUDOMESH_OT_add_glyphs]
