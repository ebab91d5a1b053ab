"""3D View > Sidebar > "Metric": source, engine parameters, operators, last run's stats.

Panels draw through plain functions ``draw_*(layout, context)`` so the same pieces can be reused.
"""

import bpy

from . import warmup
from .props import settings as scene_settings


def draw_compile_status(layout):
    """ "Compiling engine… 40%" with a bar while the background warm-up runs (addon/warmup.py)."""
    text = warmup.status_text()
    if not text:
        return
    if warmup.running() and hasattr(layout, "progress"):
        layout.progress(factor=warmup.status()[0], type="BAR", text=text)
    else:
        layout.label(text=text, icon="TIME" if warmup.running() else "ERROR")


def draw_source(layout, context):
    s = scene_settings(context)
    col = layout.column(align=True)
    col.prop(s, "source", text="Source")
    obj = s.source or context.active_object
    if s.source is None:
        col.label(text=f"Active: {obj.name if obj else '(none)'}", icon="OBJECT_DATA")
    layout.prop(s, "source_kind", expand=True)
    if s.source_kind == "METRIC":
        layout.prop(s, "metric_attribute")
        layout.prop(s, "clamp_spd")
    else:
        layout.prop(s, "solution_attribute")
        col = layout.column(align=True)
        col.prop(s, "hessian_c")
        col.prop(s, "hessian_hmin")
        col.prop(s, "hessian_hmax")
        layout.operator("metric_pseudomesh.hessian_metric", icon="MOD_SMOOTH")
    layout.prop(s, "interpolation")
    row = layout.row(align=True)
    row.prop(s, "smooth_iterations")
    row.prop(s, "smooth_relax")
    layout.prop(s, "gradation")


def draw_metric_ops(layout, context):
    col = layout.column(align=True)
    col.operator("metric_pseudomesh.add_analytic_metric", icon="MESH_GRID")
    col.operator("metric_pseudomesh.import_metric", icon="IMPORT")
    col.operator("metric_pseudomesh.smooth_metric", icon="MOD_SMOOTH")
    col.operator("metric_pseudomesh.export_metric", icon="EXPORT")
    layout.operator("metric_pseudomesh.tensor_surfaces", icon="MESH_UVSPHERE")


def draw_engine(layout, context):
    s = scene_settings(context)
    layout.prop(s, "preset")
    col = layout.column(align=True)
    col.prop(s, "theta_p")
    col.prop(s, "override_distances")
    sub = col.column(align=True)
    sub.enabled = s.override_distances
    sub.prop(s, "d_p")
    sub.prop(s, "d_s")
    col = layout.column(align=True)
    col.prop(s, "seed")
    col.prop(s, "min_anisotropy")
    col.prop(s, "isotropic")
    col.prop(s, "size_scale")
    col.prop(s, "line_width")
    col.prop(s, "thin_lines")
    col.prop(s, "compute_quality")
    row = layout.row(align=True)
    row.scale_y = 1.4
    row.operator("metric_pseudomesh.trace", icon="CURVES")
    row.operator("metric_pseudomesh.clear", text="", icon="TRASH")


def draw_glyphs(layout, context):
    s = scene_settings(context)
    col = layout.column(align=True)
    col.prop(s, "glyph_scale")
    col.prop(s, "glyph_resolution")
    col.prop(s, "glyph_density")
    col.prop(s, "glyph_line_width")
    layout.operator("metric_pseudomesh.add_glyphs", icon="MESH_CIRCLE")
    layout.operator("metric_pseudomesh.frame_for_render", icon="CAMERA_DATA")


def draw_stats(layout, context):
    s = scene_settings(context)
    if not s.last_source:
        layout.label(text="No run yet")
        return
    col = layout.column(align=True)
    col.label(text=f"Source: {s.last_source}")
    col.label(text=f"Lines: {s.last_lines:,}   Points: {s.last_points:,}")
    col.label(text=f"Engine: {s.last_time:.2f} s   Total: {s.last_total_time:.2f} s")
    if s.last_spacing >= 0:
        col.label(text=f"Spacing median: {s.last_spacing:.3f}   in unit band: {100 * s.last_spacing_band:.0f}%")
    if s.last_band_slow_growth >= 0:
        col.label(
            text=f"Where sizes grow ≤ 1.3/unit ({100 * s.last_slow_growth_share:.0f}% of samples): "
            f"{100 * s.last_band_slow_growth:.0f}% in band"
        )
    if s.last_coverage_major >= 0:
        col.label(text=f"Coverage: major {100 * s.last_coverage_major:.1f}%, minor {100 * s.last_coverage_minor:.1f}%")
    if s.last_message:
        for part in s.last_message.split("; "):
            col.label(text=part, icon="INFO")
    layout.operator("metric_pseudomesh.report", icon="GRAPH")


class _MetricPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Metric"


class METRIC_PSEUDOMESH_PT_main(_MetricPanel, bpy.types.Panel):
    bl_idname = "METRIC_PSEUDOMESH_PT_main"
    bl_label = "Metric Pseudo-Mesh"

    def draw(self, context):
        if not bpy.app.background:
            warmup.start()  # no-op once started (normally by a timer at enable)
        draw_compile_status(self.layout)
        draw_source(self.layout, context)


class METRIC_PSEUDOMESH_PT_metric(_MetricPanel, bpy.types.Panel):
    bl_idname = "METRIC_PSEUDOMESH_PT_metric"
    bl_label = "Metric Operations"
    bl_parent_id = "METRIC_PSEUDOMESH_PT_main"

    def draw(self, context):
        draw_metric_ops(self.layout, context)


class METRIC_PSEUDOMESH_PT_engine(_MetricPanel, bpy.types.Panel):
    bl_idname = "METRIC_PSEUDOMESH_PT_engine"
    bl_label = "Pseudo-Mesh"
    bl_parent_id = "METRIC_PSEUDOMESH_PT_main"

    def draw(self, context):
        draw_engine(self.layout, context)


class METRIC_PSEUDOMESH_PT_glyphs(_MetricPanel, bpy.types.Panel):
    bl_idname = "METRIC_PSEUDOMESH_PT_glyphs"
    bl_label = "Glyphs"
    bl_parent_id = "METRIC_PSEUDOMESH_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        draw_glyphs(self.layout, context)


class METRIC_PSEUDOMESH_PT_stats(_MetricPanel, bpy.types.Panel):
    bl_idname = "METRIC_PSEUDOMESH_PT_stats"
    bl_label = "Last Run"
    bl_parent_id = "METRIC_PSEUDOMESH_PT_main"

    def draw(self, context):
        draw_stats(self.layout, context)


CLASSES = [
    METRIC_PSEUDOMESH_PT_main,
    METRIC_PSEUDOMESH_PT_metric,
    METRIC_PSEUDOMESH_PT_engine,
    METRIC_PSEUDOMESH_PT_glyphs,
    METRIC_PSEUDOMESH_PT_stats,
]
