"""Registration: register, unregister, register again; operators, panels and settings exist."""

import bpy

OPERATORS = [
    "METRIC_PSEUDOMESH_OT_trace",
    "METRIC_PSEUDOMESH_OT_clear",
    "METRIC_PSEUDOMESH_OT_add_analytic_metric",
    "METRIC_PSEUDOMESH_OT_import_metric",
    "METRIC_PSEUDOMESH_OT_export_metric",
    "METRIC_PSEUDOMESH_OT_smooth_metric",
    "METRIC_PSEUDOMESH_OT_hessian_metric",
    "METRIC_PSEUDOMESH_OT_add_glyphs",
    "METRIC_PSEUDOMESH_OT_report",
    "METRIC_PSEUDOMESH_OT_tensor_surfaces",
    "METRIC_PSEUDOMESH_OT_frame_for_render",
    "METRIC_PSEUDOMESH_OT_clear_numba_cache",
]
PANELS = [
    "METRIC_PSEUDOMESH_PT_main",
    "METRIC_PSEUDOMESH_PT_metric",
    "METRIC_PSEUDOMESH_PT_engine",
    "METRIC_PSEUDOMESH_PT_glyphs",
    "METRIC_PSEUDOMESH_PT_stats",
]


def _registered():
    return {name: hasattr(bpy.types, name) for name in OPERATORS + PANELS}


def test_register_unregister_register_again(addon):
    assert all(_registered().values()), _registered()
    assert hasattr(bpy.types.Scene, "metric_pseudomesh")
    addon.register()  # second register: harmless
    addon.unregister()
    assert not any(_registered().values()), _registered()
    assert not hasattr(bpy.types.Scene, "metric_pseudomesh")
    addon.unregister()  # second unregister: harmless
    addon.register()
    assert all(_registered().values()), _registered()
    assert bpy.context.scene.metric_pseudomesh.metric_attribute == "metric"


def test_one_class_prefix_and_no_duplicates(addon):
    """Every class is named after the extension (METRIC_PSEUDOMESH_OT_/PT_/...), operators'
    idnames match their class names, as Blender itself names them."""
    names = [cls.__name__ for cls in addon.addon.classes()]
    assert len(names) == len(set(names))
    assert all(n.startswith("METRIC_PSEUDOMESH_") or n == "MetricPseudoMeshSettings" for n in names), names
    for cls in addon.addon.classes():
        if issubclass(cls, bpy.types.Operator):
            assert cls.__name__ == "METRIC_PSEUDOMESH_OT_" + cls.bl_idname.split(".")[1], cls
        if issubclass(cls, bpy.types.Panel):
            assert cls.__name__ == cls.bl_idname, cls


def test_clear_and_frame_for_render(addon, eq13_grid):
    scene = bpy.context.scene
    scene.metric_pseudomesh.compute_quality = False
    curves = addon.addon.curves
    pm = addon.addon.numba_setup.engine("pseudomesh").PseudoMesh([[0, 0], [1, 1]], [0, 2], [0], bbox=(0, 0, 7, 9))
    curves.write_pseudomesh(scene, eq13_grid, pm)
    assert "eq13 pseudo-mesh" in bpy.data.collections
    assert bpy.ops.metric_pseudomesh.clear() == {"FINISHED"}
    assert "eq13 pseudo-mesh" not in bpy.data.collections
    assert [o.name for o in bpy.data.objects] == ["eq13"]
    assert bpy.ops.metric_pseudomesh.frame_for_render(resolution=300, samples=2) == {"FINISHED"}
    cam = scene.camera
    assert cam.data.type == "ORTHO" and scene.render.engine == "CYCLES"
    # 7 × 9 plus a margin of 4% of 9 on each side: 300 · 7.72 / 9.72 = 238.3
    assert (scene.render.resolution_x, scene.render.resolution_y) == (238, 300)
    assert abs(cam.location.x - 3.5) < 1e-6 and abs(cam.location.y - 4.5) < 1e-6


def test_import_and_export_menus_are_added_once(addon):
    draw_funcs = [f.__name__ for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()]
    assert draw_funcs.count("menu_import") == 1
    draw_funcs = [f.__name__ for f in bpy.types.TOPBAR_MT_file_export._dyn_ui_initialize()]
    assert draw_funcs.count("menu_export") == 1


class RecordingLayout:
    """A stand-in for bpy.types.UILayout that checks every prop/operator the panels draw."""

    def __init__(self, log):
        self.log = log
        self.enabled = True
        self.scale_y = 1.0

    def column(self, **_kw):
        return RecordingLayout(self.log)

    row = column

    def prop(self, data, name, **_kw):
        assert name in data.bl_rna.properties, f"panel draws unknown property {name!r}"
        self.log.append(("prop", name))

    def operator(self, idname, **_kw):
        module, _, name = idname.partition(".")
        assert hasattr(bpy.types, f"{module.upper()}_OT_{name}"), f"panel draws unknown operator {idname}"
        self.log.append(("operator", idname))

    def label(self, text="", **_kw):
        self.log.append(("label", text))


def test_panels_draw_known_properties_and_operators(addon, eq13_grid):
    panel = addon.addon.panel
    settings = bpy.context.scene.metric_pseudomesh
    for kind in ("METRIC", "HESSIAN"):
        settings.source_kind = kind
        log = []
        for fn in (panel.draw_source, panel.draw_metric_ops, panel.draw_engine, panel.draw_glyphs, panel.draw_stats):
            fn(RecordingLayout(log), bpy.context)
        ops = {name for what, name in log if what == "operator"}
        assert {
            "metric_pseudomesh.trace",
            "metric_pseudomesh.add_glyphs",
            "metric_pseudomesh.import_metric",
            "metric_pseudomesh.add_analytic_metric",
            "metric_pseudomesh.smooth_metric",
            "metric_pseudomesh.export_metric",
        } <= ops
        props = {name for what, name in log if what == "prop"}
        assert {
            "theta_p",
            "d_p",
            "d_s",
            "seed",
            "min_anisotropy",
            "size_scale",
            "smooth_iterations",
            "gradation",
        } <= props
        assert ("metric_attribute" in props) == (kind == "METRIC")
        assert ("solution_attribute" in props) == (kind == "HESSIAN")
    assert ("label", "No run yet") in log


def test_the_last_run_panel_shows_the_band_where_sizes_grow_slowly(addon, eq13_grid):
    panel = addon.addon.panel
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale, settings.compute_quality = 3.0, True
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    log = []
    panel.draw_stats(RecordingLayout(log), bpy.context)
    labels = [text for what, text in log if what == "label"]
    want = (
        f"Where sizes grow ≤ 1.3/unit ({100 * settings.last_slow_growth_share:.0f}% of samples): "
        f"{100 * settings.last_band_slow_growth:.0f}% in band"
    )
    assert settings.last_band_slow_growth >= 0 and want in labels
    for cls in panel.CLASSES:
        assert cls.bl_space_type == "VIEW_3D" and cls.bl_region_type == "UI" and cls.bl_category == "Metric"


def test_preferences_cope_without_an_addon_entry(addon):
    assert addon.addon.pref.preferences(bpy.context) is None
