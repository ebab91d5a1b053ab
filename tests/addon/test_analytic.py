"""Add Analytic Metric and the attribute reader (float32 storage, SPD check, clamping)."""

import bpy
import numpy as np
import pytest
from conftest import engine_module


@pytest.mark.parametrize("name", ["eq11", "eq12", "eq13"])
def test_grid_samples_the_analytic_metric(addon, scene, name):
    assert bpy.ops.metric_pseudomesh.add_analytic_metric(metric=name, cells_per_unit=4, eps=0.05) == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.name == name and obj.type == "MESH"
    mesh = obj.data
    assert len(mesh.vertices) == (7 * 4 + 1) * (9 * 4 + 1) and len(mesh.polygons) == 28 * 36
    attr = mesh.attributes["metric"]
    assert attr.domain == "POINT" and attr.data_type == "FLOAT_VECTOR"
    mm = addon.addon.attributes.read_metric(obj)
    field = engine_module("fields").AnalyticField(name, eps=0.05)
    np.testing.assert_allclose(mm.tensors, field.metric(mm.vertices), rtol=1e-6)
    assert mm.triangles.shape == (2 * 28 * 36, 3)
    xmin, ymin = mm.vertices.min(axis=0)
    xmax, ymax = mm.vertices.max(axis=0)
    assert (xmin, ymin, xmax, ymax) == (0, 0, 7, 9)


def test_clamping_repairs_float32_round_off(addon, scene):
    """A tensor with h2/h1 = 1e5 stored in float32 is not SPD any more; clamping restores it."""
    attributes = addon.addon.attributes
    l1, l2 = 1e10, 1.0
    broken = None
    for phi in np.linspace(0.1, 1.4, 50):
        c, s = np.cos(phi), np.sin(phi)
        t = np.array([[l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c]])
        assert not attributes.non_spd_rows(t).any()
        t32 = t.astype(np.float32).astype(np.float64)
        if attributes.non_spd_rows(t32).all():
            broken = t32
            break
    assert broken is not None, "float32 storage should break some h2/h1 = 1e5 tensor"
    t32 = broken
    fixed, n = attributes.clamp_spd(t32)
    assert n == 1 and not attributes.non_spd_rows(fixed).any()
    lam = np.linalg.eigvalsh([[fixed[0, 0], fixed[0, 1]], [fixed[0, 1], fixed[0, 2]]])
    assert lam[0] == pytest.approx(attributes.CLAMP_RATIO * lam[1], rel=1e-6)
    np.testing.assert_allclose(lam[1], l1, rtol=1e-6)


def test_clamp_option_lets_trace_read_the_metric(addon, scene):
    bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=2)
    obj = bpy.context.active_object
    vals = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.attributes["metric"].data.foreach_get("vector", vals)
    vals = vals.reshape(-1, 3)
    vals[5] = (1.0, 1.0, 1.0)  # singular: det = 0
    obj.data.attributes["metric"].data.foreach_set("vector", vals.ravel())
    attributes = addon.addon.attributes
    with pytest.raises(attributes.MeshInputError, match="1 of .* tensors"):
        attributes.read_metric(obj)
    mm = attributes.read_metric(obj, clamp=True)
    assert mm.n_clamped == 1 and not attributes.non_spd_rows(mm.tensors).any()
