"""A small Cycles (CPU) render of a traced metric shows line pixels where the lines are.

Workbench and EEVEE abort the process without EGL, so only Cycles is rendered in-process.
"""

import bpy
import numpy as np
from conftest import curve_positions
from PIL import Image


def test_cycles_render_shows_the_lines(addon, eq13_grid, tmp_path):
    scene = bpy.context.scene
    s = scene.metric_pseudomesh
    s.size_scale = 3.0
    s.line_width = 0.06
    s.compute_quality = False
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    eq13_grid.hide_render = True
    addon.addon.render.setup_top_view(scene, eq13_grid, resolution=180, samples=4)
    scene.render.filepath = str(tmp_path / "render.png")
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)
    img = np.asarray(Image.open(tmp_path / "render.png").convert("RGB")).astype(float) / 255
    h, w, _ = img.shape
    assert (w, h) == (scene.render.resolution_x, scene.render.resolution_y)
    is_line = img.min(axis=2) < 0.8  # the world is white, lines are coloured
    on_line = []
    for label in ("major", "minor"):
        pos, _ = curve_positions(bpy.data.objects[f"eq13 {label}"])
        col, row = addon.addon.render.world_to_pixel(scene, pos[:, :2])
        c = np.clip(col.astype(int), 0, w - 1)
        r = np.clip(row.astype(int), 0, h - 1)
        on_line.append(is_line[r, c].mean())
    assert min(on_line) > 0.8, on_line
    # not everything is ink: a good share of the picture is background
    assert 0.05 < is_line.mean() < 0.8, is_line.mean()
    # major lines are blue, minor red (the two materials)
    blue = (img[..., 2] > img[..., 0] + 0.2) & is_line
    red = (img[..., 0] > img[..., 2] + 0.2) & is_line
    assert blue.sum() > 50 and red.sum() > 50
