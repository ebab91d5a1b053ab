"""The Report button: one page (PNG or HTML) of the source's pseudo-mesh, from engine.report."""

import bpy
import numpy as np
import pytest
from conftest import scene_state


@pytest.fixture
def traced(addon, eq13_grid):
    s = bpy.context.scene.metric_pseudomesh
    s.size_scale = 3.0
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    return eq13_grid


def test_report_png_of_the_last_trace(addon, traced, tmp_path):
    path = tmp_path / "eq13_report.png"
    pm, _field = addon.addon.tracing.last_result("eq13", bpy.context.scene.metric_pseudomesh.last_points)
    assert bpy.ops.metric_pseudomesh.report(filepath=str(path)) == {"FINISHED"}
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = bpy.data.images[path.name]
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    assert w > 500 and h > 300 and pixels.reshape(-1, 4)[:, :3].std() > 0.05  # not blank
    assert pm.n_lines == bpy.context.scene.metric_pseudomesh.last_lines


def test_report_html_traces_again_when_the_session_has_no_result(addon, traced, tmp_path):
    addon.addon.tracing.LAST_RESULTS.clear()
    path = tmp_path / "eq13_report.html"
    assert bpy.ops.metric_pseudomesh.report(filepath=str(path)) == {"FINISHED"}
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>") or "<html" in text[:200]
    assert f"{bpy.context.scene.metric_pseudomesh.last_lines}" in text


def test_report_without_a_source_is_an_error(addon, scene, tmp_path):
    before = scene_state()
    with pytest.raises(RuntimeError, match="no source object"):
        bpy.ops.metric_pseudomesh.report(filepath=str(tmp_path / "r.png"))
    assert scene_state() == before and not (tmp_path / "r.png").exists()
