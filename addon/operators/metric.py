"""Operators that put a metric on a mesh or take it off: Add Analytic Metric, Import Metric
(Medit, SU2, Gmsh, VTK, images), Export Metric (Medit), Smooth Metric (Eq. 14), Build Hessian
Metric (Eq. 5), and their File menu entries."""

import os

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import attributes, tracing
from ..numba_setup import engine
from ..props import settings as scene_settings
from .common import link_new_object, mesh_from_arrays, notice_compile, reported


class METRIC_PSEUDOMESH_OT_add_analytic_metric(bpy.types.Operator):
    """Add a grid mesh over [0, 7] × [0, 9] with a `metric` attribute sampled from a paper metric"""

    bl_idname = "metric_pseudomesh.add_analytic_metric"
    bl_label = "Add Analytic Metric"
    bl_options = {"REGISTER", "UNDO"}

    metric: EnumProperty(
        name="Metric",
        default="eq13",
        items=[
            ("eq11", "Eq. 11", "Isotropic, size h(y) from 1 to 0.05"),
            ("eq12", "Eq. 12", "Eq. 11 made slightly anisotropic (ε)"),
            ("eq13", "Eq. 13", "Anisotropic diagonal metric diag(h1(x)⁻², h2(y)⁻²)"),
        ],
    )
    eps: FloatProperty(name="ε", default=0.01, min=-0.99, soft_max=1.0, description="Anisotropy of Eq. 12")
    cells_per_unit: IntProperty(
        name="Cells per Unit",
        default=10,
        min=1,
        soft_max=100,
        description="Grid resolution (the grid spans 7 × 9 units)",
    )

    @reported
    def execute(self, context):
        fields = engine("fields")
        notice_compile(self, waits=False)
        field = fields.AnalyticField(self.metric, eps=self.eps)
        xy, (ny, nx), tens = fields.sample_on_grid(field, self.cells_per_unit)
        mesh = mesh_from_arrays(self.metric, xy, grid_shape=(ny, nx))
        attributes.write_vector_attribute(mesh, attributes.METRIC_ATTRIBUTE, tens)
        obj = bpy.data.objects.new(self.metric, mesh)
        link_new_object(context, obj)
        self.report({"INFO"}, f"{obj.name}: {nx} × {ny} vertices with attribute 'metric' ({self.metric})")
        return {"FINISHED"}


def _attribute_data(kind, arr):
    """(Blender data type, values) for an engine field of kind scalar/vector/tensor."""
    a = np.asarray(arr, np.float64)
    if kind == "scalar" or a.ndim == 1:
        return "FLOAT", a.reshape(-1)
    a = a.reshape(len(a), -1)
    if a.shape[1] == 2 and kind == "vector":
        return "FLOAT2", a
    out = np.zeros((len(a), 3))
    k = min(3, a.shape[1])
    out[:, :k] = a[:, :k]
    return "FLOAT_VECTOR", out


def _write_attribute(mesh, name, data_type, values):
    """Write a point attribute, renaming it ``field_<name>`` if Blender reserves ``name``."""
    existing = mesh.attributes.get(name)
    if existing is not None:
        name = f"field_{name}"
    try:
        attr = mesh.attributes.new(name, data_type, "POINT")
    except RuntimeError:
        name = f"field_{name}"
        attr = mesh.attributes.new(name, data_type, "POINT")
    key = "value" if data_type == "FLOAT" else "vector"
    attr.data.foreach_set(key, np.ascontiguousarray(values, np.float32).reshape(-1))
    return attr.name


class METRIC_PSEUDOMESH_OT_import_metric(bpy.types.Operator, ImportHelper):
    """Import a metric or solution file (Medit .mesh/.sol, SU2, Gmsh, VTK, images) as a mesh with point attributes"""

    bl_idname = "metric_pseudomesh.import_metric"
    bl_label = "Import Metric"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(
        default="*.mesh;*.meshb;*.su2;*.msh;*.pos;*.vtu;*.vtk;*.png;*.jpg;*.jpeg", options={"HIDDEN"}
    )
    metric_field: StringProperty(
        name="Metric Field", default="", description="Tensor field to use as the `metric` attribute"
    )
    hessian_of: StringProperty(
        name="Hessian of",
        default="",
        description="Field or expression (e.g. norm(f1)/f4) whose Hessian metric (Eq. 5) "
        "becomes the `metric` attribute; empty with no metric field: the "
        "engine's default choice (SU2: mach, images: grey)",
    )
    domain: StringProperty(
        name="Domain",
        default="",
        description="Keep only the triangles where this field or expression is > 0 (mean of their "
        "corners), e.g. a signed wall distance to drop a solid body the mesh also covers "
        "(MMG supersonic: f6); empty: the whole file",
    )
    solution_name: StringProperty(
        name="Solution Attribute",
        default="solution",
        description="Name of the attribute holding an evaluated 'Hessian of' expression",
    )

    @reported
    def execute(self, context):
        io = engine("io")
        sources = engine("sources")
        data = sources.restrict_domain(io.read_source(self.filepath), self.domain)
        options = dict(metric_field=self.metric_field or None, hessian_of=self.hessian_of or None)
        metric, desc, notes = sources.build_metric(data, **options)
        solution = None
        if self.hessian_of and self.hessian_of not in data.fields:
            solution = engine("expressions").evaluate(self.hessian_of, data.fields)
        name = os.path.splitext(os.path.basename(self.filepath))[0]
        mesh = mesh_from_arrays(
            name, data.vertices, data.triangles if data.grid_shape is None else None, grid_shape=data.grid_shape
        )
        written = []
        if metric is not None:
            attributes.write_vector_attribute(mesh, attributes.METRIC_ATTRIBUTE, metric)
            written.append("metric")
        for field_name, arr in data.fields.items():
            if field_name == attributes.METRIC_ATTRIBUTE:
                continue
            dtype, vals = _attribute_data(data.kinds.get(field_name, "scalar"), arr)
            written.append(_write_attribute(mesh, field_name, dtype, vals))
        if solution is not None:
            written.append(_write_attribute(mesh, self.solution_name, "FLOAT", solution))
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
        link_new_object(context, obj)
        s = scene_settings(context)
        s.source_kind = "METRIC"
        s.metric_attribute = attributes.METRIC_ATTRIBUTE
        if metric is None:
            listing = ", ".join(f"{k} ({data.kinds[k]})" for k in data.fields) or "(none)"
            self.report(
                {"WARNING"},
                f"{obj.name}: no metric chosen; set Metric Field or Hessian of "
                f"(fields: {listing}), or use Build Hessian Metric",
            )
        extra = f" ({'; '.join(notes)})" if notes else ""
        self.report(
            {"INFO"}, f"{obj.name}: {len(data.vertices)} vertices, attributes: {', '.join(written) or 'none'}{extra}"
        )
        return {"FINISHED"}


class METRIC_PSEUDOMESH_OT_export_metric(bpy.types.Operator, ExportHelper):
    """Export the source's metric attribute as Medit .sol (and the mesh as .mesh beside it)"""

    bl_idname = "metric_pseudomesh.export_metric"
    bl_label = "Export Metric"
    bl_options = {"REGISTER"}

    filename_ext = ".sol"
    check_extension = None  # keep a .solb the user typed (execute adds .sol to a bare name)
    filter_glob: StringProperty(default="*.sol;*.solb", options={"HIDDEN"})
    write_mesh: BoolProperty(
        name="Write .mesh", default=True, description="Also write the mesh (.mesh of the same stem)"
    )

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s)
        mm = attributes.read_metric(obj, s.metric_attribute, clamp=s.clamp_spd)
        medit = engine("io.medit")
        path = self.filepath if self.filepath.lower().endswith((".sol", ".solb")) else self.filepath + ".sol"
        b = "b" if path.lower().endswith(".solb") else ""  # binary .solb, with a .meshb beside it
        if self.write_mesh:
            getattr(medit, "write_mesh" + b)(os.path.splitext(path)[0] + ".mesh" + b, mm.vertices, mm.triangles)
        getattr(medit, "write_sol" + b)(path, [(s.metric_attribute, "tensor", mm.tensors)])
        self.report({"INFO"}, f"wrote {path}" + (" and its .mesh" if self.write_mesh else ""))
        return {"FINISHED"}


class METRIC_PSEUDOMESH_OT_smooth_metric(bpy.types.Operator):
    """Smooth the metric attribute by Eq. 14 into a new attribute (the original is kept)"""

    bl_idname = "metric_pseudomesh.smooth_metric"
    bl_label = "Smooth Metric"
    bl_options = {"REGISTER", "UNDO"}

    iterations: IntProperty(name="Iterations", default=10, min=1, soft_max=500)
    relax: FloatProperty(name="ω", default=0.1, min=0.0, max=1.0, description="Relaxation of Eq. 14")
    output: StringProperty(name="Output Attribute", default="", description="Empty: <attribute>_smooth")

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s)
        mm = attributes.read_metric(obj, s.metric_attribute, clamp=s.clamp_spd)
        tens = tracing.smooth_tensors(mm.vertices, mm.triangles, mm.tensors, self.iterations, self.relax)
        out = self.output or f"{s.metric_attribute}_smooth"
        if out == s.metric_attribute:
            raise attributes.MeshInputError("the output attribute must differ from the input (the original is kept)")
        attributes.write_vector_attribute(obj.data, out, tens)
        self.report({"INFO"}, f"{obj.name}: wrote attribute {out!r} ({self.iterations} iterations, ω = {self.relax:g})")
        return {"FINISHED"}


class METRIC_PSEUDOMESH_OT_hessian_metric(bpy.types.Operator):
    """Build a metric attribute (Eq. 5) from the Hessian of the panel's solution attribute"""

    bl_idname = "metric_pseudomesh.hessian_metric"
    bl_label = "Build Hessian Metric"
    bl_options = {"REGISTER", "UNDO"}

    output: StringProperty(name="Output Attribute", default="metric")

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s)
        xy, tris, values, _z = attributes.read_solution(obj, s.solution_attribute)
        tens, notes = tracing.hessian_tensors(
            xy, tris, values, s.hessian_c, s.hessian_hmin, s.hessian_hmax, name=s.solution_attribute
        )
        if self.output == s.solution_attribute:
            raise attributes.MeshInputError("the output attribute must differ from the solution attribute")
        attributes.write_vector_attribute(obj.data, self.output, tens)
        self.report(
            {"INFO"},
            f"{obj.name}: wrote attribute {self.output!r} from the Hessian of "
            f"{s.solution_attribute!r} ({'; '.join(notes)})",
        )
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(METRIC_PSEUDOMESH_OT_import_metric.bl_idname, text="Metric (Medit, SU2, Gmsh, VTK, image)")


def menu_export(self, context):
    self.layout.operator(METRIC_PSEUDOMESH_OT_export_metric.bl_idname, text="Metric (Medit .sol)")


MENUS = [(bpy.types.TOPBAR_MT_file_import, menu_import), (bpy.types.TOPBAR_MT_file_export, menu_export)]


CLASSES = [
    METRIC_PSEUDOMESH_OT_add_analytic_metric,
    METRIC_PSEUDOMESH_OT_import_metric,
    METRIC_PSEUDOMESH_OT_export_metric,
    METRIC_PSEUDOMESH_OT_smooth_metric,
    METRIC_PSEUDOMESH_OT_hessian_metric,
]
