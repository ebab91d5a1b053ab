"""Operators (``metric_pseudomesh.*``): metrics onto meshes, tracing, glyphs, import/export.

Every operator acts on the active object (or the Metric panel's source, or an object named by
its ``source`` property) so scripts and batch renders can call them, works in background mode
(synchronous ``execute``), supports undo, and turns every bad input into an operator report
(``{'ERROR'}``) without changing the scene. Trace, when invoked from the UI, runs the engine in
a worker thread (its kernels release the GIL) with progress in the status bar and Esc to cancel.
"""

import functools
import os
import traceback

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import attributes, curves, glyphs, tracing, warmup
from .numba_setup import engine, errors, first_run
from .props import settings as scene_settings

COMPILE_NOTICE = "Metric Pseudo-Mesh: compiling the engine (first run, up to a minute; cached afterwards)"


def reported(method):
    """Turn engine/input errors (and unexpected ones) into operator reports; never a traceback."""
    @functools.wraps(method)
    def wrapper(self, context, *args):
        err = errors()
        try:
            return method(self, context, *args)
        except err.Cancelled:
            self.report({"WARNING"}, "cancelled: the scene is unchanged")
            return {"CANCELLED"}
        except err.EngineError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:   # a file that cannot be written or read: the user's to fix
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            self.report({"ERROR"}, f"{where}{exc.strerror or exc}")
            return {"CANCELLED"}
        except Exception as exc:  # a bug: report it, keep the traceback on the console
            traceback.print_exc()
            self.report({"ERROR"}, f"unexpected {type(exc).__name__}: {exc} (see the console)")
            return {"CANCELLED"}
    return wrapper


def _notice_compile(op, waits=True):
    """Say why the first run takes long: the engine compiles now, or ``op`` waits for it to."""
    if warmup.running():
        if waits:
            op.report({"INFO"}, "Metric Pseudo-Mesh: waiting for the engine to finish compiling")
    elif first_run():
        op.report({"INFO"}, COMPILE_NOTICE)
        print(COMPILE_NOTICE)


def _link_new_object(context, obj):
    """Link ``obj`` to the active collection, make it the only selected and the active one."""
    coll = context.collection or context.scene.collection
    coll.objects.link(obj)
    view_layer = context.view_layer
    for other in view_layer.objects.selected:
        if other is not None:
            other.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)


def mesh_from_arrays(name, vertices, faces_tris=None, grid_shape=None, z=0.0):
    """A mesh with ``vertices`` (N, 2) and triangle faces (T, 3), or grid quads for (ny, nx)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(v))
    co = np.empty((len(v), 3), np.float32)
    co[:, :2] = v
    co[:, 2] = z
    mesh.vertices.foreach_set("co", co.reshape(-1))
    if grid_shape is not None:
        ny, nx = grid_shape
        j, i = np.mgrid[0:ny - 1, 0:nx - 1]
        k = (j * nx + i).ravel()
        loops = np.stack([k, k + 1, k + nx + 1, k + nx], axis=1)
    else:
        loops = np.asarray(faces_tris, np.int64).reshape(-1, 3)
    n_faces, corners = loops.shape
    mesh.loops.add(n_faces * corners)
    mesh.loops.foreach_set("vertex_index", loops.astype(np.int32).reshape(-1))
    mesh.polygons.add(n_faces)
    mesh.polygons.foreach_set("loop_start", (np.arange(n_faces, dtype=np.int32) * corners))
    mesh.update(calc_edges=True)
    return mesh


# ---------------------------------------------------------------------------------- trace
class MPM_OT_trace(bpy.types.Operator):
    """Trace the pseudo-mesh of the source's metric into "<source> pseudo-mesh" curves"""
    bl_idname = "metric_pseudomesh.trace"
    bl_label = "Trace Pseudo-Mesh"
    bl_options = {"REGISTER", "UNDO"}

    source: StringProperty(name="Source", default="", options={"SKIP_SAVE"},
                           description="Object name (empty: the panel's source, else the active object)")

    _timer = None
    _run = None

    def _job(self, context):
        settings = scene_settings(context)
        obj = tracing.resolve_source(context, settings, self.source)
        return tracing.TraceJob(context, obj, settings)

    @reported
    def execute(self, context):
        job = self._job(context)
        _notice_compile(self)
        job.run()
        summary = job.finish(context, scene_settings(context))
        self.report({"INFO"}, summary)
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        return self._start_modal(context)

    @reported
    def _start_modal(self, context):
        job = self._job(context)
        _notice_compile(self)
        self._run = tracing.BackgroundTrace(job).start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1000)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _cleanup(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        run = self._run
        if event.type == "ESC" and event.value == "PRESS":
            run.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not run.done:
            context.window_manager.progress_update(int(1000 * run.fraction))
            if context.workspace is not None:
                context.workspace.status_text_set(run.status_text())
            return {"PASS_THROUGH"}
        run.wait()
        self._cleanup(context)
        return self._finish_modal(context)

    @reported
    def _finish_modal(self, context):
        if self._run.error is not None:
            raise self._run.error
        summary = self._run.job.finish(context, scene_settings(context))
        self.report({"INFO"}, summary)
        return {"FINISHED"}

    def cancel(self, context):
        self._run.cancel()
        self._run.wait()
        self._cleanup(context)


class MPM_OT_clear_pseudomesh(bpy.types.Operator):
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


# ---------------------------------------------------------------------------------- metrics
class MPM_OT_add_analytic_metric(bpy.types.Operator):
    """Add a grid mesh over [0, 7] × [0, 9] with a `metric` attribute sampled from a paper metric"""
    bl_idname = "metric_pseudomesh.add_analytic_metric"
    bl_label = "Add Analytic Metric"
    bl_options = {"REGISTER", "UNDO"}

    metric: EnumProperty(name="Metric", default="eq13", items=[
        ("eq11", "Eq. 11", "Isotropic, size h(y) from 1 to 0.05"),
        ("eq12", "Eq. 12", "Eq. 11 made slightly anisotropic (ε)"),
        ("eq13", "Eq. 13", "Anisotropic diagonal metric diag(h1(x)⁻², h2(y)⁻²)")])
    eps: FloatProperty(name="ε", default=0.01, min=-0.99, soft_max=1.0, description="Anisotropy of Eq. 12")
    cells_per_unit: IntProperty(name="Cells per Unit", default=10, min=1, soft_max=100,
                                description="Grid resolution (the grid spans 7 × 9 units)")

    @reported
    def execute(self, context):
        fields = engine("fields")
        _notice_compile(self, waits=False)
        field = fields.AnalyticField(self.metric, eps=self.eps)
        xmin, ymin, xmax, ymax = (float(v) for v in field.bbox)
        nx = int(round((xmax - xmin) * self.cells_per_unit)) + 1
        ny = int(round((ymax - ymin) * self.cells_per_unit)) + 1
        xs, ys = np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)
        gx, gy = np.meshgrid(xs, ys)
        xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
        tens = field.metric(xy)
        mesh = mesh_from_arrays(self.metric, xy, grid_shape=(ny, nx))
        attributes.write_vector_attribute(mesh, attributes.METRIC_ATTRIBUTE, tens)
        obj = bpy.data.objects.new(self.metric, mesh)
        _link_new_object(context, obj)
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


class MPM_OT_import_metric(bpy.types.Operator, ImportHelper):
    """Import a metric or solution file (Medit .mesh/.sol, SU2, Gmsh, VTK, images) as a mesh with point attributes"""
    bl_idname = "metric_pseudomesh.import_metric"
    bl_label = "Import Metric"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.mesh;*.meshb;*.su2;*.msh;*.pos;*.vtu;*.vtk;*.png;*.jpg;*.jpeg", options={"HIDDEN"})
    metric_field: StringProperty(name="Metric Field", default="",
                                 description="Tensor field to use as the `metric` attribute")
    hessian_of: StringProperty(name="Hessian of", default="",
                               description="Field or expression (e.g. norm(f1)/f4) whose Hessian metric (Eq. 5) "
                                           "becomes the `metric` attribute; empty with no metric field: the "
                                           "engine's default choice (SU2: mach, images: grey)")
    solution_name: StringProperty(name="Solution Attribute", default="solution",
                                  description="Name of the attribute holding an evaluated 'Hessian of' expression")

    @reported
    def execute(self, context):
        io = engine("io")
        sources = engine("sources")
        data = io.read_source(self.filepath)
        options = dict(metric_field=self.metric_field or None, hessian_of=self.hessian_of or None)
        metric, desc, notes = sources.build_metric(data, **options)
        solution = None
        if self.hessian_of and self.hessian_of not in data.fields:
            solution = engine("expressions").evaluate(self.hessian_of, data.fields)
        name = os.path.splitext(os.path.basename(self.filepath))[0]
        mesh = mesh_from_arrays(name, data.vertices, data.triangles if data.grid_shape is None else None,
                                grid_shape=data.grid_shape)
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
        _link_new_object(context, obj)
        s = scene_settings(context)
        s.source_kind = "METRIC"
        s.metric_attribute = attributes.METRIC_ATTRIBUTE
        if metric is None:
            listing = ", ".join(f"{k} ({data.kinds[k]})" for k in data.fields) or "(none)"
            self.report({"WARNING"}, f"{obj.name}: no metric chosen; set Metric Field or Hessian of "
                                     f"(fields: {listing}), or use Build Hessian Metric")
        extra = f" ({'; '.join(notes)})" if notes else ""
        self.report({"INFO"}, f"{obj.name}: {len(data.vertices)} vertices, attributes: {', '.join(written) or 'none'}{extra}")
        return {"FINISHED"}


class MPM_OT_export_metric(bpy.types.Operator, ExportHelper):
    """Export the source's metric attribute as Medit .sol (and the mesh as .mesh beside it)"""
    bl_idname = "metric_pseudomesh.export_metric"
    bl_label = "Export Metric"
    bl_options = {"REGISTER"}

    filename_ext = ".sol"
    check_extension = None          # keep a .solb the user typed (execute adds .sol to a bare name)
    filter_glob: StringProperty(default="*.sol;*.solb", options={"HIDDEN"})
    write_mesh: BoolProperty(name="Write .mesh", default=True, description="Also write the mesh (.mesh of the same stem)")

    @reported
    def execute(self, context):
        s = scene_settings(context)
        obj = tracing.resolve_source(context, s)
        mm = attributes.read_metric(obj, s.metric_attribute, clamp=s.clamp_spd)
        medit = engine("io.medit")
        path = self.filepath if self.filepath.lower().endswith((".sol", ".solb")) else self.filepath + ".sol"
        b = "b" if path.lower().endswith(".solb") else ""       # binary .solb, with a .meshb beside it
        if self.write_mesh:
            getattr(medit, "write_mesh" + b)(os.path.splitext(path)[0] + ".mesh" + b, mm.vertices, mm.triangles)
        getattr(medit, "write_sol" + b)(path, [(s.metric_attribute, "tensor", mm.tensors)])
        self.report({"INFO"}, f"wrote {path}" + (" and its .mesh" if self.write_mesh else ""))
        return {"FINISHED"}


class MPM_OT_smooth_metric(bpy.types.Operator):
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


class MPM_OT_hessian_metric(bpy.types.Operator):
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
        tens, notes = tracing.hessian_tensors(xy, tris, values, s.hessian_c, s.hessian_hmin, s.hessian_hmax,
                                              name=s.solution_attribute)
        if self.output == s.solution_attribute:
            raise attributes.MeshInputError("the output attribute must differ from the solution attribute")
        attributes.write_vector_attribute(obj.data, self.output, tens)
        self.report({"INFO"}, f"{obj.name}: wrote attribute {self.output!r} from the Hessian of "
                              f"{s.solution_attribute!r} ({'; '.join(notes)})")
        return {"FINISHED"}


# ---------------------------------------------------------------------------------- glyphs
class MPM_OT_add_glyphs(bpy.types.Operator):
    """Show the metric as ellipses (Geometry Nodes "Metric Glyphs") on a "<source> glyphs" curves object"""
    bl_idname = "metric_pseudomesh.add_glyphs"
    bl_label = "Add Glyphs"
    bl_options = {"REGISTER", "UNDO"}

    in_place: BoolProperty(name="On the Object Itself", default=False,  # undo: see docs/blender-addon.md
                           description="Add the modifier to the source object instead of a '<source> glyphs' curves object reading it")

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
        else:   # a Curves object (Cycles renders curves only there) reading the source's vertices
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
        glyphs.add_glyphs(target, attribute=s.metric_attribute, scale=s.glyph_scale,
                          resolution=s.glyph_resolution, density=s.glyph_density,
                          line_width=width, material=mat, source=source)
        self.report({"INFO"}, f"{target.name}: Metric Glyphs on attribute {s.metric_attribute!r}")
        if n_bad:
            self.report({"WARNING"}, f"mesh {obj.name!r}, attribute {s.metric_attribute!r}: {n_bad} of "
                                     f"{len(tensors)} tensors are not symmetric positive-definite; they get no glyph")
        return {"FINISHED"}


# ---------------------------------------------------------------------------------- report
class MPM_OT_report(bpy.types.Operator, ExportHelper):
    """Write a one-page report of the source's pseudo-mesh (PNG or HTML): the picture, spacing and
line-length histograms, coverage and cell-density maps, stop reasons, degenerate points"""
    bl_idname = "metric_pseudomesh.report"
    bl_label = "Pseudo-Mesh Report"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".png"
    filter_glob: StringProperty(default="*.png;*.html", options={"HIDDEN"})
    source: StringProperty(name="Source", default="", options={"SKIP_SAVE"},
                           description="Object name (empty: the panel's source, else the active object)")

    def check(self, context):
        return False        # keep a .html the user typed (ExportHelper would append .png)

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
        if result is None:          # not traced in this session: trace again (same settings, same seed)
            job = tracing.TraceJob(context, obj, s)
            _notice_compile(self)
            job.run()
            result = (job.pm, job.field)
        out = engine("report").build_report(result[0], result[1], path)
        if path.lower().endswith(".png"):
            image = bpy.data.images.load(path, check_existing=True)
            image.reload()
        self.report({"INFO"}, f"wrote {path} ({len(out['panels'])} panels)")
        return {"FINISHED"}


# ---------------------------------------------------------------------------------- menus
def menu_import(self, context):
    self.layout.operator(MPM_OT_import_metric.bl_idname, text="Metric (Medit, SU2, Gmsh, VTK, image)")


def menu_export(self, context):
    self.layout.operator(MPM_OT_export_metric.bl_idname, text="Metric (Medit .sol)")


MENUS = [(bpy.types.TOPBAR_MT_file_import, menu_import), (bpy.types.TOPBAR_MT_file_export, menu_export)]

CLASSES = [
    MPM_OT_trace,
    MPM_OT_clear_pseudomesh,
    MPM_OT_add_analytic_metric,
    MPM_OT_import_metric,
    MPM_OT_export_metric,
    MPM_OT_smooth_metric,
    MPM_OT_hessian_metric,
    MPM_OT_add_glyphs,
    MPM_OT_report,
]
