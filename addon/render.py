"""A ready-to-render view of a metric object: orthographic top camera, white world, Cycles CPU.

Used by ``make demo`` and the render test; users can call it too (``Frame Metric for Render``).
Colours are exact with the "Standard" view transform (AgX, the default, tints them).
"""

import bpy
from mathutils import Vector


def object_bbox_world(obj):
    """(xmin, ymin, xmax, ymax) of the object's bounding box in world XY."""
    corners = [obj.matrix_world @ Vector(c) for c in obj.bound_box]
    xs = [c.x for c in corners]
    ys = [c.y for c in corners]
    return min(xs), min(ys), max(xs), max(ys)


def setup_top_view(scene, obj, resolution=800, samples=16, margin=0.04, background=(1.0, 1.0, 1.0)):
    """Point an orthographic camera straight down at ``obj`` (or a list of objects, framing
    them all) and set Cycles (CPU) to render it.

    ``resolution`` is the longer image side in pixels. Returns the camera object.
    """
    objs = list(obj) if isinstance(obj, (list, tuple)) else [obj]
    boxes = [object_bbox_world(o) for o in objs]
    xmin, ymin = min(b[0] for b in boxes), min(b[1] for b in boxes)
    xmax, ymax = max(b[2] for b in boxes), max(b[3] for b in boxes)
    w, h = max(xmax - xmin, 1e-9), max(ymax - ymin, 1e-9)
    pad = margin * max(w, h)
    w, h = w + 2 * pad, h + 2 * pad
    cam_data = bpy.data.cameras.get("Metric camera") or bpy.data.cameras.new("Metric camera")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = max(w, h)
    cam = bpy.data.objects.get("Metric camera")
    if cam is None:
        cam = bpy.data.objects.new("Metric camera", cam_data)
        scene.collection.objects.link(cam)
    top = max((o.matrix_world @ Vector(c)).z for o in objs for c in o.bound_box)
    cam.location = ((xmin + xmax) / 2, (ymin + ymax) / 2, top + 10 * max(w, h))
    cam.rotation_euler = (0.0, 0.0, 0.0)
    cam_data.clip_end = 100 * max(w, h)
    scene.camera = cam
    r = scene.render
    if w >= h:
        r.resolution_x, r.resolution_y = resolution, max(1, int(round(resolution * h / w)))
    else:
        r.resolution_x, r.resolution_y = max(1, int(round(resolution * w / h))), resolution
    r.resolution_percentage = 100
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    if hasattr(scene.cycles, "use_denoising"):
        scene.cycles.use_denoising = False
    scene.view_settings.view_transform = "Standard"
    world = scene.world or bpy.data.worlds.new("Metric world")
    scene.world = world
    if world.node_tree is None:  # Blender 4.2
        world.use_nodes = True
    bg = next((n for n in world.node_tree.nodes if n.type == "BACKGROUND"), None)
    if bg is None:
        bg = world.node_tree.nodes.new("ShaderNodeBackground")
        out = next((n for n in world.node_tree.nodes if n.type == "OUTPUT_WORLD"), None) or world.node_tree.nodes.new(
            "ShaderNodeOutputWorld"
        )
        world.node_tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    bg.inputs["Color"].default_value = (*background, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    return cam


def world_to_pixel(scene, xy):
    """Pixel (column, row from the top) of world points (n, 2) for the top camera of setup_top_view."""
    import numpy as np

    cam = scene.camera
    r = scene.render
    scale = cam.data.ortho_scale
    rx, ry = r.resolution_x, r.resolution_y
    px_per_unit = max(rx, ry) / scale
    xy = np.asarray(xy, float)
    col = (xy[:, 0] - cam.location.x) * px_per_unit + rx / 2
    row = ry / 2 - (xy[:, 1] - cam.location.y) * px_per_unit
    return col, row
