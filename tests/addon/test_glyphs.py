"""The "Metric Glyphs" Geometry-Nodes group: one ellipse per selected point with the right axes."""

import bpy
import numpy as np
from conftest import make_active


def _evaluated_loops(obj, resolution):
    """Vertex positions (ellipses, resolution, 3) of the glyphs evaluated with As Mesh on."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    holder = ev
    if obj.type == "MESH":
        mesh = ev.to_mesh()
    elif hasattr(ev, "evaluated_geometry"):  # a Curves object: read its evaluated geometry set
        geometry = ev.evaluated_geometry()  # keep it alive while its mesh is read
        mesh = geometry.mesh
        holder = None
    else:  # Blender 4.2: the mesh component is an instance
        inst = next(
            i.object
            for i in dg.object_instances
            if i.is_instance and i.parent is not None and i.parent.original == obj and i.object.type == "MESH"
        )
        holder = inst
        mesh = inst.to_mesh()
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    n_edges = len(mesh.edges)
    if holder is not None:
        holder.to_mesh_clear()
    co = co.reshape(-1, resolution, 3).astype(np.float64)
    return co, n_edges


def _random_metric_points(scene, n, seed=1):
    rng = np.random.default_rng(seed)
    xy = rng.random((n, 2)) * 10
    phi = rng.random(n) * np.pi
    h1 = 0.05 + rng.random(n) * 0.2
    h2 = h1 * (1 + 4 * rng.random(n))
    c, s = np.cos(phi), np.sin(phi)
    l1, l2 = h1**-2, h2**-2
    tens = np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])
    mesh = bpy.data.meshes.new("points")
    mesh.vertices.add(n)
    co = np.zeros((n, 3), np.float32)
    co[:, :2] = xy
    mesh.vertices.foreach_set("co", co.ravel())
    attr = mesh.attributes.new("metric", "FLOAT_VECTOR", "POINT")
    attr.data.foreach_set("vector", tens.astype(np.float32).ravel())
    obj = bpy.data.objects.new("points", mesh)
    scene.collection.objects.link(obj)
    make_active(obj)
    return obj, xy, phi, h1, h2


def test_one_ellipse_per_point_with_the_eigen_axes(addon, scene):
    obj, xy, phi, h1, h2 = _random_metric_points(scene, 40)
    settings = scene.metric_pseudomesh
    settings.glyph_resolution = 64
    settings.glyph_scale = 1.5
    assert bpy.ops.metric_pseudomesh.add_glyphs() == {"FINISHED"}
    target = bpy.data.objects["points glyphs"]
    assert target.type == "CURVES" and target.parent == obj  # Cycles renders curves there
    assert target.matrix_parent_inverse == target.matrix_parent_inverse.Identity(4)
    mod = target.modifiers["Metric Glyphs"]
    assert mod.node_group.name == "Metric Glyphs"
    addon.addon.glyphs.set_inputs(mod, As_Mesh=True)
    loops, n_edges = _evaluated_loops(target, 64)
    assert loops.shape[0] == 40 and n_edges == 40 * 64
    for i in range(40):
        d = loops[i, :, :2] - xy[i]
        r = np.hypot(d[:, 0], d[:, 1])
        # half-axes 0.5·h_i·scale, the short one along the major eigenvector (angle φ)
        assert abs(r.min() - 0.75 * h1[i]) < 2e-3 * h2[i] + 1e-6
        assert abs(r.max() - 0.75 * h2[i]) < 2e-3 * h2[i] + 1e-6
        along = d @ np.array([np.cos(phi[i]), np.sin(phi[i])])
        assert abs(np.abs(along).max() - 0.75 * h1[i]) < 1e-4


def test_density_and_live_attribute_updates(addon, scene):
    obj, xy, phi, h1, h2 = _random_metric_points(scene, 30)
    scene.metric_pseudomesh.glyph_density = 4
    scene.metric_pseudomesh.glyph_resolution = 8
    assert bpy.ops.metric_pseudomesh.add_glyphs() == {"FINISHED"}
    target = bpy.data.objects["points glyphs"]
    glyphs = addon.addon.glyphs
    glyphs.set_inputs(target.modifiers["Metric Glyphs"], As_Mesh=True)
    loops, _ = _evaluated_loops(target, 8)
    assert len(loops) == 8  # indices 0, 4, ..., 28
    np.testing.assert_allclose(loops.mean(axis=1)[:, :2], xy[::4], atol=1e-5)
    # change the metric attribute: the glyphs follow (isotropic size 0.5 → radius 0.25)
    iso = np.tile([4.0, 0.0, 4.0], len(xy)).astype(np.float32)
    obj.data.attributes["metric"].data.foreach_set("vector", iso)
    obj.data.update()
    loops, _ = _evaluated_loops(target, 8)
    r = np.hypot(*(loops[:, :, :2] - xy[::4, None, :]).transpose(2, 0, 1))
    np.testing.assert_allclose(r, 0.25, atol=1e-5)


def test_non_spd_points_get_no_glyph(addon, scene):
    obj, xy, *_ = _random_metric_points(scene, 10)
    vals = np.tile([1.0, 0.0, 1.0], 10).astype(np.float32)
    vals[3 * 2 : 3 * 2 + 3] = (1.0, 2.0, 1.0)  # indefinite
    obj.data.attributes["metric"].data.foreach_set("vector", vals)
    mod = addon.addon.glyphs.add_glyphs(obj, resolution=6, as_mesh=True)
    assert mod.name == "Metric Glyphs"
    loops, _ = _evaluated_loops(obj, 6)
    assert len(loops) == 9


def test_glyph_group_is_reused(addon, scene):
    obj, *_ = _random_metric_points(scene, 5)
    g = addon.addon.glyphs
    g.add_glyphs(obj)
    g.add_glyphs(obj)
    assert len([ng for ng in bpy.data.node_groups if ng.name.startswith("Metric Glyphs")]) == 1
    assert len([m for m in obj.modifiers if m.type == "NODES"]) == 1


def _evaluated_curves(obj):
    """(point positions (P, 3), points per curve (C,), cyclic (C,)) of a Curves object's glyphs."""
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    curves = ev.data
    co = np.empty(len(curves.points) * 3, np.float32)
    curves.points.foreach_get("position", co)
    sizes = np.empty(len(curves.curves), np.int32)
    curves.curves.foreach_get("points_length", sizes)
    cyclic = curves.attributes.get("cyclic")
    flags = np.zeros(len(sizes), bool)
    if cyclic is not None:
        cyclic.data.foreach_get("value", flags)
    return co.reshape(-1, 3).astype(np.float64), sizes, flags


def test_rendered_glyph_curves_close_on_themselves(addon, scene):
    # Cycles and EEVEE draw curves as hair strands, which ignore "cyclic": a ring must end where
    # it starts, or it renders with a gap at 0° (3 o'clock)
    obj, xy, phi, h1, h2 = _random_metric_points(scene, 12)
    scene.metric_pseudomesh.glyph_resolution = 16
    assert bpy.ops.metric_pseudomesh.add_glyphs() == {"FINISHED"}
    target = bpy.data.objects["points glyphs"]
    co, sizes, cyclic = _evaluated_curves(target)
    assert len(sizes) == 12 and (sizes == 17).all() and not cyclic.any()
    rings = co.reshape(12, 17, 3)
    np.testing.assert_allclose(rings[:, 0], rings[:, -1], atol=1e-5)
    # and the ring goes once around its centre, every step less than a quarter turn
    d = rings[:, :, :2] - xy[:, None, :]
    ang = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    assert (np.abs(np.diff(ang, axis=1)) < np.pi / 2).all()
    np.testing.assert_allclose(np.abs(ang[:, -1] - ang[:, 0]), 2 * np.pi, atol=1e-4)
