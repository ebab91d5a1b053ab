"""Operators on a source's pseudo-mesh: Trace (modal with progress when invoked from the UI),
Clear, and the one-page Report."""

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ExportHelper

from .. import attributes, curves, tracing
from ..jobs import ModalJobOperator
from ..numba_setup import engine
from ..props import settings as scene_settings
from .common import notice_compile, reported


class METRIC_PSEUDOMESH_OT_trace(ModalJobOperator, bpy.types.Operator):
    """Trace the pseudo-mesh of the source's metric into "<source> pseudo-mesh" curves"""

    bl_idname = "metric_pseudomesh.trace"
    bl_label = "Trace Pseudo-Mesh"
    bl_options = {"REGISTER", "UNDO"}

    source: StringProperty(
        name="Source",
        default="",
        options={"SKIP_SAVE"},
        description="Object name (empty: the panel's source, else the active object)",
    )

    def _job(self, context):
        settings = scene_settings(context)
        obj = tracing.resolve_source(context, settings, self.source)
        return tracing.TraceJob(context, obj, settings)

    @reported
    def execute(self, context):
        job = self._job(context)
        notice_compile(self)
        job.run()
        self.report({"INFO"}, job.finish(context, scene_settings(context)))
        return {"FINISHED"}

    @reported
    def start_job(self, context):
        """Interactive: read the scene now, run the engine in a worker thread (jobs.py)."""
        job = self._job(context)
        notice_compile(self)
        return tracing.BackgroundTrace(job).start()

    @reported
    def finish_job(self, context, run):
        if run.error is not None:
            raise run.error
        self.report({"INFO"}, run.job.finish(context, scene_settings(context)))
        return {"FINISHED"}


class METRIC_PSEUDOMESH_OT_clear(bpy.types.Operator):
    """Remove the source's "<source> pseudo-mesh" collection and its objects"""

    bl_idname = "metric_pseudomesh.clear"
    bl_label = "Clear Pseudo-Mesh"
    bl_options = {"REGISTER", "UNDO"}

    @reported
    def execute(self, context):
        obj = tracing.resolve_source(context, scene_settings(context))
        attributes.mesh_of(obj)
        curves.remove_collection(obj)
        return {"FINISHED"}


class METRIC_PSEUDOMESH_OT_report(bpy.types.Operator, ExportHelper):
    """Write a one-page report of the source's pseudo-mesh (PNG or HTML): the picture, spacing and
    line-length histograms, coverage and cell-density maps, stop reasons, degenerate points"""

    bl_idname = "metric_pseudomesh.report"
    bl_label = "Pseudo-Mesh Report"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".png"
    filter_glob: StringProperty(default="*.png;*.html", options={"HIDDEN"})
    source: StringProperty(
        name="Source",
        default="",
        options={"SKIP_SAVE"},
        description="Object name (empty: the panel's source, else the active object)",
    )

    def check(self, context):
        return False  # keep a .html the user typed (ExportHelper would append .png)

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s, self.source)
        if obj is None:
            raise attributes.MeshInputError("Report: no source object (set the panel's source or select one)")
        path = bpy.path.abspath(self.filepath)
        if not path.lower().endswith((".png", ".html")):
            path += ".png"
        result = tracing.last_result(obj.name, s.last_points) if s.last_source == obj.name else None
        if result is None:  # not traced in this session: trace again (same settings, same seed)
            job = tracing.TraceJob(context, obj, s)
            job.measure_quality = False  # the report measures everything itself
            notice_compile(self)
            job.run()
            result = (job.pm, job.field)
        out = engine("report").build_report(result[0], result[1], path)
        if path.lower().endswith(".png"):
            image = bpy.data.images.load(path, check_existing=True)
            image.reload()
        self.report({"INFO"}, f"wrote {path} ({len(out['panels'])} panels)")
        return {"FINISHED"}


CLASSES = [METRIC_PSEUDOMESH_OT_trace, METRIC_PSEUDOMESH_OT_clear, METRIC_PSEUDOMESH_OT_report]
