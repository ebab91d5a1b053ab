"""The house style in Blender: panels side by side, a label under each, one orthographic camera.

Coordinate systems:

- *data*: the Euclidean coordinates of a panel's content (the metric's domain, chord units,
  image pixels); each panel shows the axis-aligned ``window`` (xmin, ymin, xmax, ymax) of it;
- *world*: Blender's; panel k is an Empty that maps its window onto a rectangle of height
  :data:`PANEL_HEIGHT` (world units) placed in a grid of ``columns`` with a gap between panels;
- *pixels*: of the rendered PNG (column, row from the top), ``resolution`` pixels along its
  longer side.

Line widths are given in pixels (at the figure's resolution) and converted to each panel's data
units, so every panel has the same thin lines whatever its data scale. Everything renders with
emission materials (exact colours under the "Standard" view transform) on a white world with
Cycles on the CPU (works headless everywhere), with a fixed seed: same inputs → same image.
"""

import math

import bpy
import numpy as np

PANEL_HEIGHT = 1.0  # world units
GAP = 0.05  # world units between panels
LABEL_BAND = 0.10  # world units under each panel for its label
LABEL_SIZE = 0.045  # world units (text height)
# world units around the figure (at 480 px, 4 px or more: the pixel filter of a frame stays off the border)
MARGIN = 0.04

COLORS = {  # display (sRGB) colours; materials get their linear values
    "major": (0.05, 0.22, 0.70),  # dark blue
    "minor": (0.78, 0.14, 0.06),  # dark red
    "ink": (0.08, 0.08, 0.08),  # near-black: meshes, iso-lines, glyphs, labels
    "frame": (0.70, 0.70, 0.70),  # light grey panel frames
    "faint_major": (0.60, 0.68, 0.92),
    "faint_minor": (0.95, 0.68, 0.62),
    "degenerate": (0.0, 0.0, 0.0),
    "curve": (0.42, 0.42, 0.42),  # grey: degenerate curves drawn over a pseudo-mesh (hero image)
    "isotropic": (0.97, 0.88, 0.42),  # pale yellow: isotropic regions (the add-on's colour, opaque)
}
INK_LEVELS = (0.35, 0.7, 1.0)  # coverage levels of each colour in the line-art palette


def srgb_to_linear(c):
    """One sRGB channel (0–1) to linear light."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def line_art_palette(grey_levels=12):
    """The fixed PNG palette of line-art figures: white, each colour of COLORS blended with white
    at INK_LEVELS, and ``grey_levels`` greys (photos); 8-bit RGB triples."""
    pal = [(255, 255, 255)]
    for c in COLORS.values():
        for a in INK_LEVELS:
            pal.append(tuple(int(round(255 * (1 - a + a * v))) for v in c))
    for k in range(grey_levels):
        g = int(round(255 * k / (grey_levels - 1)))
        pal.append((g, g, g))
    out = []
    for rgb in pal:
        if rgb not in out:
            out.append(rgb)
    return out


def _addon():
    import sys

    return sys.modules["metric_pseudomesh"].addon


class Panel:
    """One panel: an Empty mapping the data window onto its world rectangle (see module doc)."""

    def __init__(self, figure, index, label, window, kind):
        self.figure = figure
        self.index = index
        self.label = label
        self.window = tuple(float(v) for v in window)
        self.kind = kind  # "lines", "image", "missing" or "surfaces" (what the tests expect)
        self.world_rect = None  # (x0, y0, x1, y1) set by Figure.layout
        self.empty = None
        self.objects = []
        self.families = ()  # the two colour names, when the panel draws a pseudo-mesh

    @property
    def aspect(self):
        x0, y0, x1, y1 = self.window
        return (x1 - x0) / (y1 - y0)

    @property
    def scale(self):
        """World units per data unit."""
        return PANEL_HEIGHT / (self.window[3] - self.window[1])

    def width_local(self, width_px):
        """A width of ``width_px`` pixels in this panel's data units."""
        return width_px * self.figure.world_per_px / self.scale

    def _link(self, obj, layer=0):
        coll = self.figure.collection
        coll.objects.link(obj)
        obj.parent = self.empty
        obj.matrix_parent_inverse.identity()
        obj.location.z = layer * 1e-3 / self.scale  # higher layers are drawn on top (top camera)
        self.objects.append(obj)
        return obj

    # ------------------------------------------------------------------ content
    def lines(self, name, points, offsets, color, width_px=1.0, layer=1):
        """Polylines (data coordinates, CSR ``offsets``) drawn as hair curves of one colour."""
        curves_mod = _addon().curves
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        offsets = np.asarray(offsets, np.int64)
        data = curves_mod.new_curves(
            f"{self.figure.name} {name}", pts, offsets, radius=0.5 * self.width_local(width_px)
        )
        data.materials.append(flat_material(color))
        obj = bpy.data.objects.new(f"{self.figure.name} {name}", data)
        return self._link(obj, layer)

    def segments(self, name, a, b, color, width_px=1.0, layer=1):
        """Straight segments a[k]→b[k] (data coordinates) as two-point curves."""
        from .geometry import segments_as_polylines

        pts, off = segments_as_polylines(np.asarray(a, np.float64), np.asarray(b, np.float64))
        return self.lines(name, pts, off, color, width_px, layer)

    def frame(self, width_px=1.0):
        """A light grey rectangle around the window."""
        x0, y0, x1, y1 = self.window
        pts = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
        return self.lines("frame", pts, [0, 5], COLORS["frame"], width_px, layer=0)

    def image(self, path, size_xy, origin=(0.0, 0.0)):
        """A picture (file ``path``) on the data rectangle origin → origin + size_xy, unshaded."""
        img = bpy.data.images.load(path, check_existing=True)
        (ox, oy), (w, h) = origin, size_xy
        mesh = bpy.data.meshes.new(f"{self.figure.name} photo")
        mesh.from_pydata([(ox, oy, 0), (ox + w, oy, 0), (ox + w, oy + h, 0), (ox, oy + h, 0)], [], [(0, 1, 2, 3)])
        uv = mesh.uv_layers.new(name="UVMap")
        for loop, coord in zip(uv.data, ((0, 0), (1, 0), (1, 1), (0, 1))):
            loop.uv = coord
        mat = bpy.data.materials.new(f"{self.figure.name} photo")
        if mat.node_tree is None:
            mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        tex.interpolation = "Closest"
        emit = nt.nodes.new("ShaderNodeEmission")
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        nt.links.new(tex.outputs["Color"], emit.inputs["Color"])
        nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
        mesh.materials.append(mat)
        return self._link(bpy.data.objects.new(f"{self.figure.name} photo", mesh), layer=0)

    def polygons(self, name, points, offsets, color, layer=0):
        """Filled closed polygons (data coordinates, CSR ``offsets``) of one flat colour."""
        data = _addon().curves.polygons_mesh(f"{self.figure.name} {name}", points, offsets)
        data.materials.append(flat_material(color))
        return self._link(bpy.data.objects.new(f"{self.figure.name} {name}", data), layer)

    def note(self, text, size=None):
        """A text in the middle of the panel (e.g. "MMG not available")."""
        x0, y0, x1, y1 = self.world_rect
        return self.figure.text(text, (0.5 * (x0 + x1), 0.5 * (y0 + y1)), size or 0.6 * LABEL_SIZE, align_y="CENTER")

    def adopt(self, obj, layer=1):
        """Put an existing object (data coordinates as its local ones) into this panel."""
        for coll in list(obj.users_collection):
            coll.objects.unlink(obj)
        return self._link(obj, layer)


class Figure:
    """A figure: panels laid out in a grid of ``columns``, labels under them, one camera.

    ``resolution`` is the longer image side in pixels. Build with :meth:`add_panel` for every
    panel, then :meth:`layout` (before adding content: widths in pixels need the pixel size),
    then content, then :meth:`finish`.
    """

    def __init__(self, name, resolution, samples, columns=None):
        self.name = name
        self.resolution = int(resolution)
        self.samples = int(samples)
        self.columns = columns
        self.panels = []
        self.collection = bpy.data.collections.new(name)
        bpy.context.scene.collection.children.link(self.collection)
        self.world_per_px = None
        self.lit = False  # True: shaded surfaces (Fig. 13) need light bounces and a sun
        self.world_light = None  # lit figures: the world's strength as a light (None: WORLD_LIGHT)
        self.extent = None  # world (x0, y0, x1, y1) the camera frames

    def add_panel(self, label, window, kind="lines"):
        p = Panel(self, len(self.panels), label, window, kind)
        self.panels.append(p)
        return p

    def rows(self):
        """The panels row by row: ``columns`` an int (every row that many panels), a sequence
        (panels per row, in order; the last count repeats) or None (one row)."""
        counts = self.columns or len(self.panels)
        counts = [counts] if isinstance(counts, int) else list(counts)
        rows, k = [], 0
        while k < len(self.panels):
            n = counts[min(len(rows), len(counts) - 1)]
            rows.append(self.panels[k : k + n])
            k += n
        return rows

    def layout(self):
        """Place the panels (:meth:`rows`; each row as high as PANEL_HEIGHT + label band, rows
        narrower than the widest one centred)."""
        rows = self.rows()
        row_h = PANEL_HEIGHT + LABEL_BAND
        widths = [sum(PANEL_HEIGHT * p.aspect for p in row) + GAP * (len(row) - 1) for row in rows]
        width = max(widths)
        for r, (row, row_w) in enumerate(zip(rows, widths)):
            x = 0.5 * (width - row_w)
            y0 = (len(rows) - 1 - r) * (row_h + GAP) + LABEL_BAND
            for p in row:
                w = PANEL_HEIGHT * p.aspect
                p.world_rect = (x, y0, x + w, y0 + PANEL_HEIGHT)
                x += w + GAP
        height = len(rows) * row_h + (len(rows) - 1) * GAP
        self.extent = (-MARGIN, -MARGIN, width + MARGIN, height + MARGIN)
        ew, eh = self.extent[2] - self.extent[0], self.extent[3] - self.extent[1]
        self.world_per_px = max(ew, eh) / self.resolution
        for p in self.panels:
            x0, y0, _, _ = p.world_rect
            empty = bpy.data.objects.new(f"{self.name} panel {p.index + 1}", None)
            self.collection.objects.link(empty)
            s = p.scale
            empty.location = (x0 - p.window[0] * s, y0 - p.window[1] * s, 0.0)
            empty.scale = (s, s, s)
            p.empty = empty
            px0, py0, px1, _ = p.world_rect
            label = self.text(p.label, (0.5 * (px0 + px1), py0 - 0.25 * LABEL_BAND), LABEL_SIZE)
            fit_width(label, 0.96 * (px1 - px0))

    def text(self, body, xy, size, align_y="TOP"):
        """A text object (world position ``xy``, height ``size``), centred, in ink colour."""
        curve = bpy.data.curves.new(f"{self.name} text", "FONT")
        curve.body = body
        curve.size = size
        curve.align_x = "CENTER"
        curve.align_y = align_y
        curve.materials.append(flat_material(COLORS["ink"]))
        obj = bpy.data.objects.new(f"{self.name} text", curve)
        obj.location = (xy[0], xy[1], 0.01)
        self.collection.objects.link(obj)
        return obj

    def pixel_boxes(self):
        """Each panel's window in pixels: (col0, row0, col1, row1), rows from the top, exclusive ends."""
        ex0, ey0, ex1, ey1 = self.extent
        rx, ry = self.image_size()
        boxes = []
        for p in self.panels:
            x0, y0, x1, y1 = p.world_rect
            c0 = int(math.floor((x0 - ex0) / self.world_per_px))
            c1 = int(math.ceil((x1 - ex0) / self.world_per_px))
            r0 = int(math.floor((ey1 - y1) / self.world_per_px))
            r1 = int(math.ceil((ey1 - y0) / self.world_per_px))
            boxes.append((max(c0, 0), max(r0, 0), min(c1, rx), min(r1, ry)))
        return boxes

    def image_size(self):
        ex0, ey0, ex1, ey1 = self.extent
        return (int(round((ex1 - ex0) / self.world_per_px)), int(round((ey1 - ey0) / self.world_per_px)))

    def finish(self, frame_panels=True):
        """Frame every panel (``frame_panels``), then the camera over the whole figure and the
        render settings of the house style."""
        if frame_panels:
            for panel in self.panels:
                panel.frame()
        scene = bpy.context.scene
        ex0, ey0, ex1, ey1 = self.extent
        cam_data = bpy.data.cameras.new(f"{self.name} camera")
        cam_data.type = "ORTHO"
        cam_data.ortho_scale = max(ex1 - ex0, ey1 - ey0)
        cam_data.clip_start = 0.01
        cam_data.clip_end = 100.0
        cam = bpy.data.objects.new(f"{self.name} camera", cam_data)
        cam.location = (0.5 * (ex0 + ex1), 0.5 * (ey0 + ey1), 20.0)
        self.collection.objects.link(cam)
        scene.camera = cam
        rx, ry = self.image_size()
        render_settings(scene, rx, ry, self.samples, self.lit, self.world_light)


def fit_width(obj, width):
    """Scale a text object down (uniformly) so that it is at most ``width`` world units wide."""
    bpy.context.view_layer.update()
    w = obj.dimensions.x
    if w > width > 0:
        obj.scale = (width / w,) * 3


def flat_material(color):
    """The add-on's plain emission material for a display (sRGB) colour (one per colour, reused)."""
    name = "Figure " + "-".join(f"{c:.3f}" for c in color)
    return _addon().curves.flat_material(name, tuple(srgb_to_linear(c) for c in color))


def render_settings(scene, rx, ry, samples, lit=False, world_light=None):
    """Cycles on the CPU, white world, exact colours, fixed seed and no adaptive sampling.

    ``lit``: the world is white to camera rays but lights the scene at ``WORLD_LIGHT`` only (a
    sun does the rest), so shaded surfaces keep their shape on the white background."""
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = rx, ry, 100
    r.engine = "CYCLES"
    r.film_transparent = False
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.seed = 0
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.max_bounces = 1 if lit and world_light != 0 else 0  # lit by suns only: direct light, no noise
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    if hasattr(scene, "cycles_curves"):
        scene.cycles_curves.shape = "RIBBONS"
    world = scene.world or bpy.data.worlds.new("Figure world")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    nt = world.node_tree
    bg = next((n for n in nt.nodes if n.type == "BACKGROUND"), None)
    if bg is None:
        bg = nt.nodes.new("ShaderNodeBackground")
        out = next((n for n in nt.nodes if n.type == "OUTPUT_WORLD"), None) or nt.nodes.new("ShaderNodeOutputWorld")
        nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    if lit:
        _camera_white_world(nt, bg, WORLD_LIGHT if world_light is None else world_light)
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "8"
    r.image_settings.compression = 90


WORLD_LIGHT = 0.35  # strength of the world as a light in lit figures (camera rays see 1.0)


def _camera_white_world(nt, bg, strength=WORLD_LIGHT):
    """Mix: camera rays see ``bg`` (white, 1.0); other rays a dimmer white (``strength``)."""
    out = next(n for n in nt.nodes if n.type == "OUTPUT_WORLD")
    dim = nt.nodes.new("ShaderNodeBackground")
    dim.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    dim.inputs["Strength"].default_value = strength
    path = nt.nodes.new("ShaderNodeLightPath")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    nt.links.new(dim.outputs["Background"], mix.inputs[1])
    nt.links.new(bg.outputs["Background"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
