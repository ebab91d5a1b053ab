"""Frame Metric for Render: an orthographic top camera over the source, Cycles on the CPU."""

import bpy

from ..render import setup_top_view


class METRIC_PSEUDOMESH_OT_frame_for_render(bpy.types.Operator):
    """Add an orthographic top camera framing the source and set Cycles (CPU) with a white world"""

    bl_idname = "metric_pseudomesh.frame_for_render"
    bl_label = "Frame Metric for Render"
    bl_options = {"REGISTER", "UNDO"}

    resolution: bpy.props.IntProperty(name="Resolution", default=1200, min=16, max=16384)
    samples: bpy.props.IntProperty(name="Samples", default=16, min=1, max=4096)

    def execute(self, context):
        obj = context.scene.metric_pseudomesh.source or context.active_object
        if obj is None:
            self.report({"ERROR"}, "no source object: make a mesh object active or pick one in the Metric panel")
            return {"CANCELLED"}
        setup_top_view(context.scene, obj, self.resolution, self.samples)
        return {"FINISHED"}


CLASSES = [METRIC_PSEUDOMESH_OT_frame_for_render]
