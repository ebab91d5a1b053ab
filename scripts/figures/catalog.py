"""One function per figure of the paper (Figs. 5–13): which panels, which data, which window.

Each ``figN(opts)`` builds a :class:`figures.scene.Figure` and returns it (camera and render
settings done). ``opts`` carries ``resolution`` (longer image side, px), ``samples`` (Cycles)
and ``size_scale`` (1 normally; > 1 with ``--quick``: every target size multiplied, so the same
metric structure with fewer lines). Windows are in the data's Euclidean units (the analytic
domain [0, 7] × [0, 9], chord units for the aerofoils, pixels for the portrait).
"""

import numpy as np

from . import cases
from .geometry import clip_polylines, clip_segments
from .meshers import GMSH_MISSING, MMG_MISSING, edges_and_spacing
from .scene import COLORS, Figure

LINE_PX = 1.5  # pseudo-mesh, mesh and iso-line width (pixels at the figure's resolution)
# Where a pseudo-mesh's (or a mesh's) lines are closer than LINE_PX / DENSE_COVERAGE pixels, each
# is drawn DENSE_COVERAGE times their spacing wide (never under MIN_LINE_PX): a dense band shows
# its lines as a tint of their colour, not a solid band of ink.
DENSE_COVERAGE = 0.4
MIN_LINE_PX = 0.3
ANALYTIC_WINDOW = (0.0, 0.0, 7.0, 9.0)
WINDOWS = {  # data windows of the real cases (Euclidean, file units)
    "mmg": (-0.9, -1.3, 2.1, 1.3),  # bow shock ahead of the nose, shocks off the trailing edge
    "mmg_nose": (-0.26, -0.2, 0.08, 0.2),  # zoom: the bow shock's apex and the leading edge
    "mmg_wake": (0.8, -0.2, 1.14, 0.2),  # zoom: the trailing edge, its shocks and the wake
    "su2": (-0.6, -0.9, 1.8, 0.9),  # the upper-surface shock near x = 0.62
    "su2_nose": (-0.12, -0.15, 0.18, 0.15),  # zoom: the leading edge
    "su2_shock": (0.45, 0.03, 0.75, 0.33),  # zoom: the upper-surface shock and its foot
    "laminar_le": (-0.04, -0.06, 0.10, 0.06),  # leading edge
    "laminar_bl": (0.40, 0.045, 0.60, 0.115),  # boundary layer on the upper surface at mid-chord
}
ZOOMS = {  # the zoomed windows of a flow triptych's second row: (window key, what it shows)
    "mmg": (("mmg_nose", "bow shock and leading edge"), ("mmg_wake", "trailing edge and wake")),
    "su2": (("su2_nose", "leading edge"), ("su2_shock", "shock on the upper surface")),
}
MISSING = {"MMG": MMG_MISSING, "Gmsh": GMSH_MISSING}  # the note of a mesh panel whose mesher is not installed


# ------------------------------------------------------------------------------ drawing helpers
def spacing_widths(panel, spacing):
    """Line widths (pixels) for lines ``spacing`` apart (Euclidean data units, per point or
    segment): LINE_PX where they are far apart on the panel, DENSE_COVERAGE × their spacing in
    pixels where they are closer, never under MIN_LINE_PX (a spacing that is not finite and
    positive: LINE_PX)."""
    px = np.asarray(spacing, np.float64) / panel.width_local(1.0)
    ok = np.isfinite(px) & (px > 0)
    return np.where(ok, np.clip(DENSE_COVERAGE * np.where(ok, px, 0.0), MIN_LINE_PX, LINE_PX), LINE_PX)


def draw_pseudomesh(panel, pm, width_px=LINE_PX, colors=("major", "minor"), layer=1, thin=True):
    """Both families of ``pm`` clipped to the panel's window, in the two family colours.

    ``thin``: each point's width follows the spacing of its family's lines there
    (:func:`spacing_widths`, ``width_px`` at most): a line of the major family (family 0, along
    the smaller size h1) has its neighbours h2 away, a minor one h1 (``pm.sizes``)."""
    counts = np.diff(pm.offsets)
    drawn = 0
    for family, colour in enumerate(colors):
        sel = np.flatnonzero(pm.family == family)
        if not len(sel):
            continue
        starts, stops = pm.offsets[sel], pm.offsets[sel + 1]
        idx = np.concatenate([np.arange(a, b) for a, b in zip(starts, stops)])
        off = np.concatenate([[0], np.cumsum(counts[sel])])
        pts, off, _, src = clip_polylines(pm.points[idx], off, panel.window)
        if len(off) > 1:
            width = width_px
            if thin:
                width = np.minimum(spacing_widths(panel, pm.sizes[idx[src], 1 - family]), width_px)
            panel.lines(f"{panel.label} family {family}", pts, off, COLORS[colour], width, layer + family)
            drawn += len(off) - 1
    panel.families = tuple(colors)
    return drawn


def draw_mesh(panel, mesh, width_px=LINE_PX, mesher="MMG", thin=True):
    """Edges of a mesh (vertices, elements...: triangles (T, 3), quads (Q, 4)) clipped to the
    window; or, when ``mesh`` is None, the note that ``mesher`` is not installed.

    ``thin``: each edge as wide as :func:`spacing_widths` gives for the narrowest width of its
    elements (meshers.edges_and_spacing), ``width_px`` at most, so that a dense mesh and a dense
    pseudo-mesh look alike."""
    if mesh is None:
        panel.kind = "missing"
        panel.note(MISSING[mesher])
        return 0
    verts = mesh[0]
    e, spacing = edges_and_spacing(verts, *mesh[1:])
    a, b, kept = clip_segments(verts[e[:, 0]], verts[e[:, 1]], panel.window)
    if len(a):
        width = np.repeat(np.minimum(spacing_widths(panel, spacing[kept]), width_px), 2) if thin else width_px
        panel.segments(f"{panel.label} edges", a, b, COLORS["ink"], width)
    return len(a)


def draw_window(panel, window, colour="frame", width_px=LINE_PX):
    """The outline of ``window`` (data units) in ``panel``: where a zoomed panel looks."""
    x0, y0, x1, y1 = window
    pts = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
    return draw_polylines(panel, (pts, np.array([0, 5])), colour, width_px, layer=6)


def draw_polylines(panel, pts_off, colour="ink", width_px=LINE_PX, layer=1):
    pts, off = pts_off
    pts, off, _, _ = clip_polylines(pts, off, panel.window)
    if len(off) > 1:
        panel.lines(f"{panel.label} lines", pts, off, COLORS[colour], width_px, layer)
    return len(off) - 1


def new_figure(number, opts, columns=None):
    return Figure(
        f"fig{number}" if isinstance(number, int) else str(number), opts["resolution"], opts["samples"], columns=columns
    )


GLYPH_SPACING = 0.5  # Euclidean distance between glyph centres (analytic domain units)


def glyph_panel(panel, name, eps, opts):
    """The add-on's Metric Glyphs (Add Glyphs operator) at the centres of a grid of cells
    GLYPH_SPACING wide over an analytic metric's domain; half-axes h_i / 4, so circles touch
    where h = 1 (one glyph per cell, none straddling the domain's border)."""
    import bpy

    addon = cases.addon()
    field = cases.analytic_field(name, eps, 1.0)
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    gx, gy = np.meshgrid(
        np.arange(x0 + GLYPH_SPACING / 2, x1, GLYPH_SPACING), np.arange(y0 + GLYPH_SPACING / 2, y1, GLYPH_SPACING)
    )
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    mesh = addon.operators.common.mesh_from_arrays(f"{name} glyph centres", xy, np.zeros((0, 3), np.int64))
    addon.attributes.write_vector_attribute(mesh, addon.attributes.METRIC_ATTRIBUTE, field.metric(xy))
    grid = bpy.data.objects.new(f"{name} glyph centres", mesh)
    bpy.context.scene.collection.objects.link(grid)
    bpy.context.view_layer.objects.active = grid
    s = bpy.context.scene.metric_pseudomesh
    s.source = grid
    s.glyph_scale = 0.5
    s.glyph_resolution = 32
    s.glyph_density = 1
    s.glyph_line_width = panel.width_local(LINE_PX)
    cases.run_operator(bpy.ops.metric_pseudomesh.add_glyphs)
    glyph_obj = bpy.data.objects[f"{grid.name} glyphs"]  # parented to the grid by the operator
    grid.hide_render = True
    panel.adopt(grid, layer=0)
    for coll in list(glyph_obj.users_collection):
        coll.objects.unlink(glyph_obj)
    panel.figure.collection.objects.link(glyph_obj)


# ------------------------------------------------------------------------------ Figs. 5 and 6
def mesh_counts(fig, field, tri_mesh, quad_mesh):
    """What the adapted-mesh panels hold, in the figure's JSON (``counts``): element counts and
    the median metric length (in ``field``, the metric they are adapted to) of their edges."""
    counts = {}
    if tri_mesh is not None:
        counts.update(
            mmg_triangles=len(tri_mesh[1]), mmg_edge_median=round(cases.metric_edge_median(tri_mesh, field), 3)
        )
    if quad_mesh is not None:
        counts.update(
            gmsh_quads=len(quad_mesh[1]),
            gmsh_triangles=len(quad_mesh[2]),
            gmsh_edge_median=round(cases.metric_edge_median(quad_mesh, field), 3),
        )
    fig.counts = counts
    for what, value in counts.items():
        print(f"  {fig.name} {what}: {value}", flush=True)


def _analytic_quartet(number, name, eps, glyph_label, opts):
    """Glyphs | MMG triangles | Gmsh quadrilaterals | pseudo-mesh (the paper's order)."""
    ss = opts["size_scale"]
    fig = new_figure(number, opts)
    labels = (
        f"ellipse glyphs ({glyph_label})",
        f"MMG triangles ({glyph_label})",
        f"Gmsh quadrilaterals ({glyph_label})",
        f"pseudo-mesh ({'eq12, ε = %g' % eps if name == 'eq12' else 'eq13'})",
    )
    pg, pmmg, pquad, ppm = (fig.add_panel(lab, ANALYTIC_WINDOW) for lab in labels)
    fig.layout()
    mesh_metric = "eq11" if name == "eq12" else name  # the paper's icons and meshes use ε = 0
    glyph_panel(pg, mesh_metric, 0.0, opts)
    tri_mesh = cases.analytic_mmg(mesh_metric, 0.0, ss)
    quad_mesh = cases.analytic_gmsh(mesh_metric, 0.0, ss)
    draw_mesh(pmmg, tri_mesh)
    draw_mesh(pquad, quad_mesh, mesher="Gmsh")
    mesh_counts(fig, cases.analytic_field(mesh_metric, 0.0, ss), tri_mesh, quad_mesh)
    draw_pseudomesh(ppm, cases.analytic_pseudomesh(name, eps, ss))
    fig.finish()
    return fig


def fig5(opts):
    """Eq. 12 (ε = 0.01): glyphs | MMG mesh | Gmsh quad mesh | pseudo-mesh (glyphs and meshes for ε = 0, as the paper)."""
    return _analytic_quartet(5, "eq12", 0.01, "eq11, ε = 0", opts)


def fig6(opts):
    """Eq. 13: glyphs | MMG mesh | Gmsh quad mesh | pseudo-mesh."""
    return _analytic_quartet(6, "eq13", 0.0, "eq13", opts)


def fig7(opts):
    """Eq. 13: the degenerate curves h1 = h2 alone, then over the pseudo-mesh (faint)."""
    pm = cases.analytic_pseudomesh("eq13", 0.0, opts["size_scale"])
    ex = pm.extras
    if "degenerate_curves_points" not in ex or not len(ex["degenerate_curves_points"]):
        raise RuntimeError("eq13 pseudo-mesh has no degenerate curves (engine.topology missing?)")
    curves = (ex["degenerate_curves_points"], ex["degenerate_curves_offsets"])
    fig = new_figure(7, opts)
    alone = fig.add_panel("degenerate curves h1 = h2 (eq13)", ANALYTIC_WINDOW)
    over = fig.add_panel("over the pseudo-mesh", ANALYTIC_WINDOW)
    fig.layout()
    draw_polylines(alone, curves, "degenerate", 2.0 * LINE_PX)
    draw_pseudomesh(over, pm, colors=("faint_major", "faint_minor"))
    draw_polylines(over, curves, "degenerate", 2.5 * LINE_PX, layer=5)
    fig.finish()
    return fig


# ------------------------------------------------------------------------------ Figs. 8–10
SMOOTH_LABEL = "10 it., ω = 0.1"  # the smoothing of Figs. 8–10 (cases.RELAX)


def iso_mach(case):
    """Iso-Mach lines of a real case in its window (cases.iso_mach_lines: fluid only, no speckle)."""
    return cases.iso_mach_lines(case, WINDOWS[case])


def _flow_triptych(number, case, title, opts):
    """First row: iso-Mach lines | pseudo-mesh of the smoothed metric | MMG's mesh of the raw one,
    over the case's window (the zoomed windows outlined on the pseudo-mesh); second row: each
    zoom of ZOOMS[case] as pseudo-mesh | MMG mesh, side by side. Every panel draws the wall."""
    ss = opts["size_scale"]
    fig = new_figure(number, opts, columns=(3, 2 * len(ZOOMS[case])))
    w = WINDOWS[case]
    piso = fig.add_panel(f"iso-Mach lines ({title})", w)
    ppm = fig.add_panel("pseudo-mesh, smoothed metric (10 it., ω = 0.1)", w)
    pmmg = fig.add_panel("MMG adapted mesh (unsmoothed metric)", w)
    zooms = []
    for key, what in ZOOMS[case]:
        zooms.append(
            (
                key,
                fig.add_panel(f"{what}: pseudo-mesh", WINDOWS[key]),
                fig.add_panel(f"{what}: MMG mesh", WINDOWS[key]),
            )
        )
    fig.layout()
    pm = cases.real_pseudomesh(case, 10, ss)
    mesh = cases.real_mmg(case, ss)
    draw_polylines(piso, iso_mach(case))
    draw_pseudomesh(ppm, pm)
    draw_mesh(pmmg, mesh)
    for key, zpm, zmmg in zooms:
        draw_window(ppm, WINDOWS[key])
        draw_pseudomesh(zpm, pm)
        draw_mesh(zmmg, mesh)
    wall = cases.wall_lines(case)
    for p in fig.panels:
        draw_polylines(p, wall, "ink", LINE_PX, layer=5)
    fig.finish()
    return fig


def fig8(opts):
    """MMG supersonic NACA 0012: iso-Mach | pseudo-mesh (smoothed) | MMG-adapted mesh."""
    return _flow_triptych(8, "mmg", "MMG supersonic NACA 0012", opts)


def fig9(opts):
    """MMG supersonic NACA 0012: the original metric traced as the paper (isotropic regions blank) |
    the smoothed metric, as the paper (blank too) | the original metric with its isotropic regions
    filled (lines along the engine's cross field, the default ``isotropic="fill"``).

    The paper's point: the raw Hessian metric is isotropic (clamped at h_max) upstream of the bow
    shock, so its pseudo-mesh is blank there, and smoothing spreads enough anisotropy for lines
    to appear. The third panel is this project's answer to the same problem.

    On this data (M ≈ 1.5 at 0°) the smoothed panel stays nearly empty upwind: the region is
    isotropic at h_max = 1.98 chords (0.14 unit cells in x ∈ [−0.9, −0.35], |y| < 0.5), and 10
    iterations carry anisotropy ≥ 1e-3 only three mesh edges (≈ 0.12 chords) upwind of the
    shock; 100 iterations reach all of it (measurements: docs/figures/README.md)."""
    ss = opts["size_scale"]
    fig = new_figure(9, opts)
    w = WINDOWS["mmg"]
    raw = fig.add_panel("original metric, isotropic regions blank (paper)", w)
    smooth = fig.add_panel(f"smoothed metric ({SMOOTH_LABEL}), blank (paper)", w)
    filled = fig.add_panel("original metric, isotropic regions filled (cross field)", w)
    fig.layout()
    draw_pseudomesh(raw, cases.real_pseudomesh("mmg", 0, ss, isotropic="blank"))
    draw_pseudomesh(smooth, cases.real_pseudomesh("mmg", 10, ss, isotropic="blank"))
    draw_pseudomesh(filled, cases.real_pseudomesh("mmg", 0, ss, isotropic="fill"))
    wall = cases.wall_lines("mmg")
    for p in fig.panels:
        draw_polylines(p, wall, "ink", LINE_PX, layer=5)
    fig.finish()
    return fig


def fig10(opts):
    """SU2 transonic NACA 0012: iso-Mach | pseudo-mesh (smoothed) | MMG-adapted mesh."""
    return _flow_triptych(10, "su2", "SU2 transonic NACA 0012", opts)


# ------------------------------------------------------------------------------ Fig. 11
RIEMANN_SIZE_SCALE = 2.0


def fig11(opts):
    """Riemann portrait: photo | MMG triangles | Gmsh quadrilaterals (first row), pseudo-mesh
    without smoothing | after 10 | after 100 iterations (second row), as the paper.

    Both meshes are adapted to the metric the first pseudo-mesh draws (unsmoothed, sizes × 2),
    sampled on a grid of 2 pixels (6 with ``--quick``; cases.image_background).

    The unsmoothed metric has about 115 000 degenerate points (the paper counts 140 000) and half
    a million separatrix seeds. All three pseudo-meshes here are seeded by the saturation probes
    only (``separatrices=False``, said in the labels), the same seeding for the three smoothing
    levels. Seeding from the separatrices was tried (2026-12-15): at the default size it takes
    17 + 3 + 2 s, but in the unsmoothed panel the separatrices of the nearly isotropic white
    background run as long axis-parallel lines along the borders (clutter, not information);
    at the ``--quick`` size the three would take about 40 s (half a million separatrix seeds
    to try), over the quick budget.
    Target sizes are doubled (RIEMANN_SIZE_SCALE): a panel shows the 903-pixel-wide photo on
    about 480 screen pixels, where the finest cells (2 photo pixels) would be sub-pixel.
    """
    ss = opts["size_scale"] * RIEMANN_SIZE_SCALE
    ms = cases.source("riemann", 0)
    ny, nx = ms.grid_shape
    w = (-0.5, -0.5, nx - 0.5, ny - 0.5)
    fig = new_figure(11, opts, columns=3)
    photo = fig.add_panel("photo (all panels: sizes × 2)", w, kind="image")
    pmmg = fig.add_panel("MMG triangles (no smoothing)", w)
    pquad = fig.add_panel("Gmsh quadrilaterals (no smoothing)", w)
    labels = ("pseudo-mesh, no smoothing (probe seeds)", "10 iterations (ω = 0.1)", "100 iterations (ω = 0.1)")
    panels = [fig.add_panel(lab, w) for lab in labels]
    fig.layout()
    photo.image(cases.data_path("riemann"), (nx, ny), origin=(-0.5, -0.5))
    tri_mesh = cases.image_mmg("riemann", ss)
    quad_mesh = cases.image_gmsh("riemann", ss)
    draw_mesh(pmmg, tri_mesh)
    draw_mesh(pquad, quad_mesh, mesher="Gmsh")
    mesh_counts(fig, cases.real_field("riemann", 0, ss), tri_mesh, quad_mesh)
    for p, it in zip(panels, (0, 10, 100)):
        draw_pseudomesh(p, cases.real_pseudomesh("riemann", it, ss, separatrices=False))
    fig.finish()
    return fig


# ------------------------------------------------------------------------------ Fig. 12
def fig12(opts):
    """SU2 laminar NACA 0012, smoothed metric: close-ups of the leading edge and the boundary layer."""
    ss = opts["size_scale"]
    fig = new_figure(12, opts)
    le = fig.add_panel("leading edge (SU2 laminar NACA 0012)", WINDOWS["laminar_le"])
    bl = fig.add_panel("boundary layer, upper surface, x = 0.4–0.6", WINDOWS["laminar_bl"])
    fig.layout()
    pm = cases.real_pseudomesh("laminar", 10, ss)
    for p in (le, bl):
        draw_pseudomesh(p, pm)
        draw_polylines(p, cases.wall_lines("laminar"), "ink", 1.5 * LINE_PX, layer=5)
    fig.finish()
    return fig


# ------------------------------------------------------------------------------ Fig. 13
def fig13(opts):
    """The tensor surfaces of the spherical metric (all three families, one octant cut away)."""
    from . import scene3d

    field, result = scene3d.spherical_surfaces(opts["size_scale"] > 1)
    meshes = scene3d.cut_meshes(field, result)
    rot = scene3d.view_rotation()
    # one shaded panel: 0.6 of the resolution and half the samples keep it in time and ≤ 300 kB
    fig = Figure("fig13", max(64, int(0.6 * opts["resolution"])), max(1, opts["samples"] // 2))
    fig.lit = True
    fig.world_light = 0.0  # lit by two suns only (scene3d.surfaces_panel): no sampling noise
    panel = fig.add_panel(
        "tensor surfaces, spherical metric (octant cut away)", scene3d.view_window(meshes, rot), kind="surfaces"
    )
    fig.layout()
    scene3d.surfaces_panel(panel, meshes, rot)
    fig.finish(frame_panels=False)
    return fig


# ------------------------------------------------------------------------------ the README's hero image
LEGEND = (  # (kind, colour, text): what the hero image shows, in its legend panel
    ("line", "major", "major family (along the smaller size h1)"),
    ("line", "minor", "minor family (along the larger size h2)"),
    ("curve", "curve", "degenerate curves h1 = h2 (lines end there)"),
    ("fill", "isotropic", "isotropic region (anisotropy < 0.001: no direction)"),
    ("ring", "ink", "glyph: ellipse of half-axes h1/4, h2/4"),
)
LEGEND_WINDOW = (0.0, 0.0, 9.0, 9.0)
ISOTROPIC_STEP = 0.01  # grid on which the hero fills the isotropic regions (eq13 units)
LEGEND_TEXT = 1.0  # × LABEL_SIZE


def legend_panel(panel, items=LEGEND):
    """Swatches (data coordinates of ``panel``) and left-aligned texts, top to bottom."""
    from .scene import LABEL_SIZE, fit_width

    x0, y0, x1, y1 = panel.window
    wx0, wy0, wx1, wy1 = panel.world_rect
    s = panel.scale
    step = (y1 - y0) / (len(items) + 1)
    for k, (kind, colour, text) in enumerate(items):
        y = y1 - (k + 1) * step
        if kind in ("line", "curve"):
            width = 2.5 * LINE_PX if kind == "curve" else 2.0 * LINE_PX
            panel.lines(f"legend {k}", np.array([[0.3, y], [1.3, y]]), [0, 2], COLORS[colour], width, layer=2)
        elif kind == "fill":
            sq = np.array([[0.4, y - 0.3], [1.2, y - 0.3], [1.2, y + 0.3], [0.4, y + 0.3], [0.4, y - 0.3]])
            panel.polygons(f"legend {k}", sq, [0, 5], COLORS[colour])
        elif kind == "ring":
            t = np.linspace(0.0, 2.0 * np.pi, 49)
            ring = np.stack([0.8 + 0.5 * np.cos(t), y + 0.3 * np.sin(t)], axis=1)
            panel.lines(f"legend {k}", ring, [0, len(ring)], COLORS[colour], LINE_PX, layer=2)
        obj = panel.figure.text(
            text, (wx0 + (1.6 - x0) * s, wy0 + (y - y0) * s), LEGEND_TEXT * LABEL_SIZE, align_y="CENTER"
        )
        obj.data.align_x = "LEFT"
        fit_width(obj, wx1 - (wx0 + (1.6 - x0) * s) - 0.02)
    panel.kind = "legend"


def hero(opts):
    """eq13: the pseudo-mesh with its degenerate curves and isotropic regions | Metric Glyphs | legend."""
    pm = cases.analytic_pseudomesh("eq13", 0.0, opts["size_scale"])
    ex = pm.extras
    fig = new_figure("hero", opts)
    ppm = fig.add_panel("pseudo-mesh of eq13 (paper Eq. 13)", ANALYTIC_WINDOW)
    pgl = fig.add_panel("Metric Glyphs of the same metric", ANALYTIC_WINDOW)
    leg = fig.add_panel("", LEGEND_WINDOW, kind="legend")
    fig.layout()
    tau = float(pm.params.get("min_anisotropy", 1e-3))
    cells = cases.isotropic_cells(cases.analytic_field("eq13", 0.0, 1.0), ANALYTIC_WINDOW, ISOTROPIC_STEP, tau)
    if len(cells[1]) > 1:
        ppm.polygons("isotropic regions", *cells, COLORS["isotropic"])
    fig.counts = {"isotropic_cells": len(cells[1]) - 1}
    draw_pseudomesh(ppm, pm)
    draw_polylines(
        ppm, (ex["degenerate_curves_points"], ex["degenerate_curves_offsets"]), "curve", 2.5 * LINE_PX, layer=5
    )
    glyph_panel(pgl, "eq13", 0.0, opts)
    legend_panel(leg)
    fig.legend = [text for _, _, text in LEGEND]
    for p in (ppm, pgl):
        p.frame()
    fig.finish(frame_panels=False)
    return fig


# ------------------------------------------------------------------------------ the README's eq11 | eq12
def eq11_eq12(opts):
    """eq11 (isotropic, h varying with y) traced directly, its isotropic domain filled along a
    cross field | eq12 with ε = 0.01, the 1 % anisotropy the paper needed to draw it at all (its
    Fig. 5). Both with the engine's defaults (``isotropic="fill"``: eq12 is anisotropic
    everywhere, so the fill changes nothing there)."""
    ss = opts["size_scale"]
    fig = new_figure("eq11_eq12", opts)
    p11 = fig.add_panel("eq11 (isotropic), traced directly (cross field)", ANALYTIC_WINDOW)
    p12 = fig.add_panel("eq12, ε = 0.01 (the paper's way, Fig. 5)", ANALYTIC_WINDOW)
    fig.layout()
    draw_pseudomesh(p11, cases.analytic_pseudomesh("eq11", 0.0, ss))
    draw_pseudomesh(p12, cases.analytic_pseudomesh("eq12", 0.01, ss))
    fig.finish()
    return fig


FIGURES = {5: fig5, 6: fig6, 7: fig7, 8: fig8, 9: fig9, 10: fig10, 11: fig11, 12: fig12, 13: fig13}
# not figures of the paper, for the README: rendered with --figure all or by name (--figure hero)
EXTRAS = {"hero": hero, "eq11_eq12": eq11_eq12}
