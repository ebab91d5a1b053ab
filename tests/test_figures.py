"""Figure production (issues 7, 16): every figure and the hero image rendered once with --quick,
in one subprocess, and compared with stored low-resolution references.

The subprocess is ``python scripts/render_figures.py --figure all --quick`` (the bpy module, as
users run it without a Blender binary). Checks that fail on a broken figure:

- each figure matches its reference in ``tests/figures_ref/`` panel by panel: the "ink"
  (255 − grey level) averaged over REF_BLOCK × REF_BLOCK pixel blocks may differ from the
  reference's by at most REF_TOLERANCE of the reference's total ink (a blank, shifted, missing
  or doubled panel is far outside it); the image size and the panel boxes must be the same;
- the panel count of every figure, the legend of the hero image (its items in figN.json and
  every swatch colour present in the legend panel), both family colours in every pseudo-mesh
  panel, no ink on the image borders;
- the contact sheet: every figure in it, rows that fill the width (no empty cells), titles
  that fit under their image;
- Fig. 13: the surfaces clipped to a ball (no ink outside the panel's inscribed circle);
- two cheap figures re-rendered in a second process give identical pixels.

The references are made by the test tooling from a quick render::

    .venv/bin/python tests/test_figures.py --update-references [DIR] [--only fig9,eq11_eq12]

(renders into DIR, default a temporary folder, unless DIR already holds the render, then writes
tests/figures_ref/*.npy; ``--only``: those images' references alone, the other files and their
entries in meta.json untouched). Do that in the same commit as a change to a figure, saying why. Also the argument handling of
``blender -b -P script -- args``, the clipping helpers and the iso-Mach speckle filter (no
Blender).
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "render_figures.py"
REF_DIR = Path(__file__).parent / "figures_ref"
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT))  # run as a script: helpers imports the engine
from helpers import pinned_environment  # noqa: E402

FIGURES = (5, 6, 7, 8, 9, 10, 11, 12, 13)
IMAGES = tuple(f"fig{n}" for n in FIGURES) + ("hero", "eq11_eq12")
PANELS = {
    "fig5": 4,
    "fig6": 4,
    "fig7": 2,
    "fig8": 7,
    "fig9": 3,
    "fig10": 7,
    "fig11": 6,
    "fig12": 2,
    "fig13": 1,
    "hero": 3,
    "eq11_eq12": 2,
}
MAX_BYTES = 300 * 1024
WHITE = 245  # a pixel is "ink" if any channel is below this
REF_BLOCK = 4  # pixels per reference block side
REF_TOLERANCE = 0.35  # block-ink L1 difference / reference ink, per panel
# Panels whose lines are not a function of the inputs alone: Gmsh's BAMG orders vertices by
# memory address, so the checkout's path (through the child process's memory layout) changes
# the quads. They are compared by mesh density (block ink summed over DENSITY_BLOCK² blocks:
# where the mesh is fine and where coarse), which the path does not change.
LAYOUT_DEPENDENT_PANELS = ("Gmsh",)
DENSITY_BLOCK = 4


def _run(out, figure, **env_extra):
    env = dict(pinned_environment(), **env_extra)  # references valid on any x86-64 CPU
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--figure", figure, "--quick", "--out", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert proc.returncode == 0, (
        f"render_figures.py --figure {figure} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    return proc.stdout, time.perf_counter() - t0


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    stdout, seconds = _run(out, "all")
    print(f"\n--figure all --quick: {seconds:.1f} s")
    return out, stdout


def _pixels(path):
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def _summary(out, name):
    with open(out / f"{name}.json") as fh:
        return json.load(fh)


def block_ink(px, block=REF_BLOCK):
    """255 − grey level, averaged over block × block pixels (edges cropped): uint8 (H/b, W/b)."""
    grey = px.astype(np.float64).mean(axis=2) if px.ndim == 3 else px.astype(np.float64)
    h, w = (grey.shape[0] // block) * block, (grey.shape[1] // block) * block
    ink = 255.0 - grey[:h, :w]
    return np.round(ink.reshape(h // block, block, w // block, block).mean(axis=(1, 3))).astype(np.uint8)


def reference_arrays(out, name):
    """What is stored for image ``name`` of a render in ``out``: block ink and its meta."""
    px = _pixels(out / f"{name}.png")
    s = _summary(out, name)
    return block_ink(px), {"size_px": [px.shape[1], px.shape[0]], "panels": [p["box_px"] for p in s["panels"]]}


def write_references(out, names=IMAGES):
    """Write the references of ``names`` from the render in ``out``; the other images' files and
    meta.json entries stay as they are (meta.json keeps its order, new images at the end)."""
    REF_DIR.mkdir(exist_ok=True)
    meta_path = REF_DIR / "meta.json"
    meta = {}
    if meta_path.is_file():
        with open(meta_path) as fh:
            meta = json.load(fh)
    for name in names:
        ink, m = reference_arrays(out, name)
        np.save(REF_DIR / f"{name}.npy", ink)
        meta[name] = m
    with open(meta_path, "w") as fh:
        json.dump(meta, fh, indent=1)
    return list(names)


# ------------------------------------------------------------------------------ every figure
@pytest.mark.parametrize("name", IMAGES)
def test_figure_files_and_panel_count(rendered, name):
    out, _ = rendered
    png = out / f"{name}.png"
    assert png.is_file() and (out / f"{name}.blend").is_file()
    s = _summary(out, name)
    assert s["bytes"] == png.stat().st_size <= MAX_BYTES
    px = _pixels(png)
    assert [px.shape[1], px.shape[0]] == s["size_px"]
    assert s["seconds"]["total"] > 0
    assert len(s["panels"]) == PANELS[name], f"{name}: {len(s['panels'])} panels, expected {PANELS[name]}"
    ink = px.min(axis=2) < WHITE
    assert not ink[:2].any() and not ink[-2:].any(), f"{name}: ink touches the top or bottom image border"


@pytest.mark.parametrize("name", IMAGES)
def test_figure_matches_its_reference(rendered, name):
    out, _ = rendered
    ref_path = REF_DIR / f"{name}.npy"
    assert ref_path.is_file(), f"no reference for {name}: run tests/test_figures.py --update-references"
    ref = np.load(ref_path).astype(np.float64)
    with open(REF_DIR / "meta.json") as fh:
        meta = json.load(fh)[name]
    got, m = reference_arrays(out, name)
    assert m["size_px"] == meta["size_px"], f"{name}: image size {m['size_px']}, reference {meta['size_px']}"
    assert m["panels"] == meta["panels"], f"{name}: panel boxes moved"
    got = got.astype(np.float64)
    labels = [p["label"] for p in _summary(out, name)["panels"]]
    exact = np.ones(ref.shape, bool)  # blocks compared line for line
    for k, (c0, r0, c1, r1) in enumerate(meta["panels"]):
        sl = (slice(r0 // REF_BLOCK, r1 // REF_BLOCK), slice(c0 // REF_BLOCK, c1 // REF_BLOCK))
        a, b = ref[sl], got[sl]
        total = a.sum()
        assert total > 0, f"{name} panel {k}: the reference panel is blank"
        if labels[k].startswith(LAYOUT_DEPENDENT_PANELS):
            exact[sl] = False
            a, b = density_map(a), density_map(b)
        diff = np.abs(a - b).sum() / total
        assert diff <= REF_TOLERANCE, (
            f"{name} panel {k}: differs from its reference by {diff:.2f} of its ink "
            f"(ink {b.sum() / total:.2f} × the reference's)"
        )
    whole = np.abs(ref - got)[exact].sum() / ref[exact].sum()
    assert whole <= REF_TOLERANCE, f"{name}: differs from its reference by {whole:.2f} of its ink"


def density_map(ink, block=DENSITY_BLOCK):
    """Block ink summed over block × block cells (edges kept): where a mesh is fine or coarse."""
    h, w = ink.shape
    H, W = -(-h // block), -(-w // block)
    padded = np.zeros((H * block, W * block))
    padded[:h, :w] = ink
    return padded.reshape(H, block, W, block).sum(axis=(1, 3))


def test_a_changed_mesh_density_fails_the_layout_dependent_check():
    """Gmsh panels are compared by mesh density: a blank panel, half the lines and a uniformly
    refined mesh are caught; the same density drawn by other lines is not. (Measured between two
    checkouts: 0.17-0.18 for the Gmsh panels of Figs. 6 and 11. That the quads follow the metric's
    directions and sizes is checked on the mesher itself: test_gmsh_adapter_makes_unit_quadrilaterals and
    the figures' edge-length medians.)"""
    ref = np.load(REF_DIR / "fig6.npy").astype(np.float64)
    with open(REF_DIR / "meta.json") as fh:
        c0, r0, c1, r1 = (v // REF_BLOCK for v in json.load(fh)["fig6"]["panels"][2])  # Gmsh quads
    a = ref[r0:r1, c0:c1]
    da, total = density_map(a), a.sum()
    half = a.copy()
    half[:, ::2] = 0
    for broken in (np.zeros_like(a), half, 2.0 * a):
        assert np.abs(da - density_map(broken)).sum() / total > REF_TOLERANCE
    jitter = np.roll(a, 1, axis=1)  # the same mesh moved by one block: other lines, same density
    assert np.abs(da - density_map(jitter)).sum() / total <= REF_TOLERANCE


def test_a_broken_figure_fails_the_reference_check():
    """The comparison itself: a blank panel, a shifted one and half the lines are all caught."""
    ref_path = REF_DIR / "fig6.npy"
    ref = np.load(ref_path).astype(np.float64)
    with open(REF_DIR / "meta.json") as fh:
        c0, r0, c1, r1 = (v // REF_BLOCK for v in json.load(fh)["fig6"]["panels"][2])
    a = ref[r0:r1, c0:c1]
    blank = np.zeros_like(a)
    shifted = np.roll(a, 3, axis=1)
    half = a.copy()
    half[:, ::2] = 0
    for broken in (blank, shifted, half):
        assert np.abs(a - broken).sum() / a.sum() > REF_TOLERANCE


def test_pseudomesh_panels_show_both_families(rendered):
    from figures.scene import COLORS

    out, _ = rendered
    checked = 0
    for name in IMAGES:
        px = _pixels(out / f"{name}.png").astype(int)
        for p in _summary(out, name)["panels"]:
            if p["families"] != ["major", "minor"]:  # a pseudo-mesh in the two family colours
                continue
            c0, r0, c1, r1 = p["box_px"]
            box = px[r0:r1, c0:c1]
            for fam in ("major", "minor"):
                target = np.round(255 * np.array(COLORS[fam])).astype(int)
                near = (np.abs(box - target).max(axis=2) < 40).sum()
                assert near >= 20, f"{name} {p['label']!r}: only {near} pixels of the {fam} colour"
            checked += 1
    assert checked >= 9


def test_dense_bands_are_not_solid_ink(rendered):
    """Issue 15 item 4: where a pseudo-mesh's lines are denser than the pixels can show (the
    bow shock, the wake), each line is thinned to a share of its spacing, so a dense band is a
    tint with its structure, not solid colour. Measured on the overview pseudo-mesh panels of
    Figs. 8–10: REF_BLOCK² blocks at least 70 % covered by the minor colour's ink. Drawn at the
    constant width of before (2026-12-17) Fig. 9's three panels had 5.4–6.9 % such blocks; thinned,
    0.7–0.8 % (the wall's outline and line crossings)."""
    from figures.scene import COLORS

    out, _ = rendered
    red = np.array(COLORS["minor"])
    solid = 0.7 * (255 - 255 * float(red @ [0.299, 0.587, 0.114]))
    for name, panels in (("fig8", (1,)), ("fig9", (0, 1, 2)), ("fig10", (1,))):
        ink = block_ink(_pixels(out / f"{name}.png"))
        for k in panels:
            p = _summary(out, name)["panels"][k]
            c0, r0, c1, r1 = (v // REF_BLOCK for v in p["box_px"])
            share = float((ink[r0 + 1 : r1 - 1, c0 + 1 : c1 - 1] > solid).mean())  # inside the frame
            assert share <= 0.02, f"{name} {p['label']!r}: {share:.1%} of its blocks are solid ink"


def test_flow_figures_zoom_in_and_outline_the_wall(rendered):
    """Figs. 8 and 10: a second row of zoomed windows, each as pseudo-mesh | MMG mesh (the same
    window, side by side), inside the first row's window; the wall drawn in ink in every panel
    of Figs. 8–10 (ink pixels along the NACA 0012 outline, y = ±0.6 (0.2969 √x − ...))."""
    from figures.catalog import WINDOWS, ZOOMS
    from figures.scene import COLORS

    out, _ = rendered
    for name, case in (("fig8", "mmg"), ("fig10", "su2")):
        panels = _summary(out, name)["panels"]
        zoomed = panels[3:]
        assert len(zoomed) == 2 * len(ZOOMS[case])
        x0, y0, x1, y1 = WINDOWS[case]
        for a, b in zip(zoomed[0::2], zoomed[1::2]):
            assert a["window"] == b["window"] and "pseudo-mesh" in a["label"] and "MMG" in b["label"]
            zx0, zy0, zx1, zy1 = a["window"]
            assert x0 <= zx0 < zx1 <= x1 and y0 <= zy0 < zy1 <= y1
            assert zx1 - zx0 < 0.2 * (x1 - x0)
    ink_rgb = np.round(255 * np.array(COLORS["ink"]))
    x = np.concatenate([[0.005, 0.02, 0.04, 0.06], np.linspace(0.1, 0.95, 18)])
    yt = 0.6 * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1015 * x**4)
    for name in ("fig8", "fig9", "fig10"):
        px = _pixels(out / f"{name}.png").astype(int)
        dark = np.abs(px - ink_rgb).max(axis=2) < 60
        for p in _summary(out, name)["panels"]:
            if p["families"] != ["major", "minor"]:  # meshes and iso-lines are ink themselves
                continue
            wx0, wy0, wx1, wy1 = p["window"]
            c0, r0, c1, r1 = p["box_px"]
            seen = missed = 0
            for xv, yv in zip(np.concatenate([x, x]), np.concatenate([yt, -yt])):
                if not (wx0 < xv < wx1 and wy0 < yv < wy1):
                    continue
                col = int(c0 + (xv - wx0) / (wx1 - wx0) * (c1 - c0))
                row = int(r1 - (yv - wy0) / (wy1 - wy0) * (r1 - r0))
                seen += 1
                missed += not dark[row - 2 : row + 3, col - 2 : col + 3].any()
            assert seen >= 4 and missed <= max(1, seen // 8), (
                f"{name} {p['label']!r}: no wall at {missed} of {seen} outline points"
            )


def test_hero_has_its_legend(rendered):
    from figures.catalog import LEGEND
    from figures.scene import COLORS

    out, _ = rendered
    s = _summary(out, "hero")
    assert [p["kind"] for p in s["panels"]] == ["lines", "lines", "legend"]
    assert s["legend"] == [text for _, _, text in LEGEND]
    assert {c for _, c, _ in LEGEND} >= {"major", "minor", "curve", "isotropic", "ink"}
    px = _pixels(out / "hero.png").astype(int)
    c0, r0, c1, r1 = s["panels"][2]["box_px"]
    box = px[r0:r1, c0:c1]
    for _, colour, text in LEGEND:
        target = np.round(255 * np.array(COLORS[colour])).astype(int)
        near = (np.abs(box - target).max(axis=2) < 40).sum()
        assert near >= 8, f"hero legend: no swatch of {colour} ({text!r})"
    # the pseudo-mesh panel shows the grey degenerate curves and the (small) isotropic region too
    c0, r0, c1, r1 = s["panels"][0]["box_px"]
    box = px[r0:r1, c0:c1]
    target = np.round(255 * np.array(COLORS["curve"])).astype(int)
    assert (np.abs(box - target).max(axis=2) < 30).sum() >= 100, "hero: no grey degenerate curves"
    # the isotropic region near (5, 7) is drawn (at --quick size the grey curves cover it)
    assert s["counts"]["isotropic_cells"] > 100


def test_fig13_surfaces_are_clipped_to_a_ball(rendered):
    out, _ = rendered
    (p,) = _summary(out, "fig13")["panels"]
    c0, r0, c1, r1 = p["box_px"]
    ink = _pixels(out / "fig13.png")[r0:r1, c0:c1].min(axis=2) < WHITE
    yy, xx = np.mgrid[r0:r1, c0:c1]
    cy, cx = np.nonzero(ink)
    centre = np.array([cx.mean() + c0, cy.mean() + r0])
    radius = 0.5 * max(cx.max() - cx.min(), cy.max() - cy.min())
    outside = np.hypot(xx - centre[0], yy - centre[1]) > radius + 3
    assert ink[outside].mean() < 0.005, "fig13: surfaces stick out of the clipping ball (fins)"
    assert ink[~outside].mean() > 0.6


def test_contact_sheet(rendered):
    from figures.contact import MIN_TITLE_PX, PAD, SHEET_WIDTH

    out, _ = rendered
    sheet = out / "contact_sheet.png"
    assert sheet.is_file() and sheet.stat().st_size <= MAX_BYTES
    px = _pixels(sheet)
    with open(out / "contact_sheet.json") as fh:
        layout = json.load(fh)
    assert px.shape[1] == SHEET_WIDTH == layout["width"] and px.shape[0] == layout["height"]
    cells = layout["cells"]
    assert sorted(c["figure"] for c in cells) == list(FIGURES)
    rows = {}
    for c in cells:
        rows.setdefault(c["image_px"][1], []).append(c)
        x0, y0, x1, y1 = c["image_px"]
        assert c["title_width"] <= x1 - x0 and c["title_px"] >= MIN_TITLE_PX, c
        assert "…" not in c["title"]
        img = px[y0:y1, x0:x1]
        assert (img.min(axis=2) < WHITE).mean() > 0.02, f"contact sheet: Fig. {c['figure']} looks empty"
    for _y, row in rows.items():  # justified: the row fills the sheet, no empty cell
        row.sort(key=lambda c: c["image_px"][0])
        assert row[0]["image_px"][0] == PAD and row[-1]["image_px"][2] == SHEET_WIDTH - PAD, row


def test_fig12_leading_edge_crop(rendered):
    out, _ = rendered
    s = _summary(out, "fig12")
    assert s["crops"] == ["fig12_leading_edge.png"]
    crop = _pixels(out / "fig12_leading_edge.png")
    c0, r0, c1, r1 = s["panels"][0]["box_px"]
    assert abs(crop.shape[1] - (c1 - c0)) <= 8 and crop.shape[0] >= r1 - r0


def test_rerender_is_identical(rendered, tmp_path):
    out, _ = rendered
    _run(tmp_path, "6,7")
    for n in (6, 7):
        a, b = _pixels(out / f"fig{n}.png"), _pixels(tmp_path / f"fig{n}.png")
        assert a.shape == b.shape and np.array_equal(a, b), (
            f"fig{n}: {np.count_nonzero((a != b).any(axis=2))} pixels differ"
        )


def test_without_mmg_and_gmsh_clear_panels(tmp_path):
    stdout, _ = _run(tmp_path, "5", METRIC_PSEUDOMESH_NO_MMG="1", METRIC_PSEUDOMESH_NO_GMSH="1")
    assert "MMG NOT available" in stdout and "Gmsh NOT available" in stdout
    s = _summary(tmp_path, "fig5")
    assert [p["kind"] for p in s["panels"]] == ["lines", "missing", "missing", "lines"]
    assert s["mmg"] is False and s["gmsh"] is False and "counts" not in s


def test_adapted_mesh_panels_report_unit_edges(rendered):
    """Figs. 5, 6 and 11: the MMG and Gmsh meshes exist, Gmsh's are all quadrilaterals, and the
    median metric length of their edges is about one (the --quick metric: sizes × 3)."""
    out, _ = rendered
    for name in ("fig5", "fig6", "fig11"):
        c = _summary(out, name)["counts"]
        assert c["mmg_triangles"] > 100 and c["gmsh_quads"] > 100 and c["gmsh_triangles"] == 0, (name, c)
        for key in ("mmg_edge_median", "gmsh_edge_median"):
            assert 0.7 <= c[key] <= 1.4, (name, key, c[key])


def test_stdout_reports_each_figure(rendered):
    _, stdout = rendered
    for name in IMAGES:
        assert f"{name}: " in stdout and "render" in stdout
    assert "contact sheet:" in stdout


# ------------------------------------------------------------------------------ no Blender needed
def test_script_args_after_double_dash():
    from render_figures import script_args

    assert script_args(["blender", "-b", "-P", "x.py", "--", "--figure", "5"]) == ["--figure", "5"]
    assert script_args(["x.py", "--figure", "all", "--quick"]) == ["--figure", "all", "--quick"]
    assert script_args(["blender", "-b", "-P", "x.py", "--"]) == []


def test_bad_figure_number_is_a_clear_error():
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--figure", "4", "--out", "/nonexistent"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "no figure [4]" in proc.stderr


def test_line_widths_follow_the_spacing():
    from figures.catalog import DENSE_COVERAGE, LINE_PX, MIN_LINE_PX, spacing_widths

    class Panel:  # 0.01 data units per pixel
        def width_local(self, px):
            return 0.01 * px

    w = spacing_widths(Panel(), [1.0, 0.02, 0.001, np.nan, 0.0, -1.0])
    assert np.allclose(w, [LINE_PX, DENSE_COVERAGE * 2.0, MIN_LINE_PX, LINE_PX, LINE_PX, LINE_PX])
    assert DENSE_COVERAGE * 2.0 < LINE_PX


def test_element_widths_and_the_spacing_of_mesh_edges():
    from figures.meshers import edges_and_spacing, element_edges, element_widths

    v = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [0.0, 1.0], [8.0, 0.0], [8.0, 1.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    quads = np.array([[1, 4, 5, 2]])
    tri_w = 4.0 / np.sqrt(17.0)  # a 4 × 1 right triangle's altitude onto its hypotenuse
    assert np.allclose(element_widths(v, tris, quads), [tri_w, tri_w, 1.0])
    e, spacing = edges_and_spacing(v, tris, quads)
    assert np.array_equal(e, element_edges(tris, quads))
    expect = {(0, 1): tri_w, (0, 2): tri_w, (0, 3): tri_w, (1, 2): tri_w, (2, 3): tri_w, (1, 4): 1.0}
    expect.update({(4, 5): 1.0, (2, 5): 1.0})
    assert {tuple(k): round(float(w), 9) for k, w in zip(e, spacing)} == {k: round(w, 9) for k, w in expect.items()}


def test_clip_polylines_cuts_on_the_border():
    from figures.geometry import clip_polylines

    pts = np.array([[-1.0, 0.5], [0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.8], [0.2, 0.2]])
    off = np.array([0, 3, 6])
    p, o, src, idx = clip_polylines(pts, off, (0.0, 0.0, 1.0, 1.0))
    lines = [p[o[i] : o[i + 1]] for i in range(len(o) - 1)]
    assert np.allclose(lines[0], [[0.0, 0.5], [0.5, 0.5], [1.0, 0.5]])
    assert list(src) == [0, 1] and len(idx) == len(p)
    assert np.all((p >= 0) & (p <= 1))
    assert np.allclose(lines[1][-1], [0.2, 0.2]) and np.isclose(lines[1][0][1], 1.0)


def test_clip_segments_drops_outside_ones():
    from figures.geometry import clip_segments

    a = np.array([[-1.0, -1.0], [0.2, 0.2], [3.0, 3.0]])
    b = np.array([[2.0, 2.0], [0.4, 0.4], [4.0, 3.0]])
    a2, b2, kept = clip_segments(a, b, (0.0, 0.0, 1.0, 1.0))
    assert list(kept) == [0, 1]
    assert np.allclose(a2[0], [0, 0]) and np.allclose(b2[0], [1, 1]) and np.allclose(b2[1], [0.4, 0.4])


def test_iso_lines_of_a_linear_field_are_exact():
    from figures.cases import grid_points, iso_lines

    xy, tris, _ = grid_points((0.0, 0.0, 1.0, 1.0), 0.1)
    pts, off = iso_lines(xy, tris, 2.0 * xy[:, 0] + xy[:, 1], [0.55, 1.75])  # levels miss the vertices
    assert len(off) > 10 and np.all(np.diff(off) == 2)
    f = 2.0 * pts[:, 0] + pts[:, 1]
    assert np.all(np.isclose(f, 0.55) | np.isclose(f, 1.75))
    seg = pts[1::2] - pts[0::2]
    # the two straight lines across the unit square: (0.275, 0)-(0, 0.55) and (0.375, 1)-(0.875, 0)
    assert np.isclose(np.hypot(seg[:, 0], seg[:, 1]).sum(), np.hypot(0.275, 0.55) + np.hypot(0.5, 1.0))


def test_drop_specks_keeps_long_lines_and_drops_tiny_loops():
    from figures.cases import drop_specks, grid_points, iso_lines

    xy, tris, _ = grid_points((-1.0, -1.0, 1.0, 1.0), 0.02)
    r = np.hypot(xy[:, 0] - 0.5, xy[:, 1] - 0.5)
    f = 0.3 * xy[:, 0] + 0.5 * np.exp(-((r / 0.03) ** 2))  # level 0: the line x = 0; 0.4: a loop round the bump
    pts, off = iso_lines(xy, tris, f, [0.0, 0.4])
    kept, koff = drop_specks(pts, off, 0.5)
    assert len(koff) < len(off) and np.allclose(kept[:, 0], 0.0, atol=1e-6)  # only the line x = 0
    assert np.isclose(np.hypot(*(kept[1::2] - kept[0::2]).T).sum(), 2.0)


def _rotating_metric(xy):
    """A small analytic metric: sizes h1 = 0.1, h2 = 0.4 (Euclidean), the h1 direction turning
    with x (θ = 0.6 x): rows (m11, m12, m22)."""
    t = 0.6 * xy[:, 0]
    c, s = np.cos(t), np.sin(t)
    l1, l2 = 1.0 / 0.1**2, 1.0 / 0.4**2
    return np.stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c], axis=1)


def _edge_check(mesh, bbox):
    """Median metric length of a mesh's edges and their share in [1/√2, √2]."""
    from figures.meshers import element_edges, metric_edge_lengths

    v = mesh[0]
    e = element_edges(*mesh[1:])
    length = metric_edge_lengths(v[e[:, 0]], v[e[:, 1]], _rotating_metric, bbox)
    return float(np.median(length)), float(np.mean((length > 0.5**0.5) & (length < 2**0.5)))


def test_gmsh_adapter_makes_unit_quadrilaterals():
    """meshers.gmsh_quads on a small anisotropic metric: all quadrilaterals, edges about one metric
    unit (a metric read as sizes, transposed, ignored or isotropic fails this), stretched along h2,
    and the same mesh twice (Gmsh in a child process with address randomisation off)."""
    from figures.cases import grid_points
    from figures.meshers import gmsh_available, gmsh_quads

    assert gmsh_available(), "gmsh is not installed (pip install gmsh==4.15.2; make venv does)"
    bbox = (0.0, 0.0, 4.0, 2.0)
    xy, tris, _ = grid_points(bbox, 0.025)
    mesh = gmsh_quads(bbox, xy, tris, _rotating_metric(xy))
    v, quads, leftover = mesh
    assert len(leftover) == 0 and len(quads) > 100
    assert v[:, 0].min() >= -1e-9 and v[:, 0].max() <= 4 + 1e-9 and v[:, 1].min() >= -1e-9
    area = 0.5 * np.abs(
        np.cross(v[quads[:, 1]] - v[quads[:, 0]], v[quads[:, 2]] - v[quads[:, 0]])
        + np.cross(v[quads[:, 2]] - v[quads[:, 0]], v[quads[:, 3]] - v[quads[:, 0]])
    )
    assert np.isclose(area.sum(), 8.0, rtol=1e-6)  # the quads tile the rectangle
    # about 8 / (0.1 × 0.4) = 200 unit cells
    assert 120 <= len(quads) <= 320, len(quads)
    median, in_band = _edge_check(mesh, bbox)
    assert 0.7 <= median <= 1.4 and in_band > 0.6, (median, in_band)
    # stretched along h2: the mean of each quad's two pairs of opposite sides, the longer one
    # across the h1 direction (an isotropic mesh has aspect ≈ 1, the metric 4)
    p = v[quads]
    s1, s2 = 0.5 * (p[:, 1] - p[:, 0] + p[:, 2] - p[:, 3]), 0.5 * (p[:, 3] - p[:, 0] + p[:, 2] - p[:, 1])
    l1, l2 = np.hypot(*s1.T), np.hypot(*s2.T)
    long_side = np.where((l1 > l2)[:, None], s1, s2)
    theta = 0.6 * p[:, :, 0].mean(axis=1)
    cos_h1 = np.abs(long_side[:, 0] * np.cos(theta) + long_side[:, 1] * np.sin(theta)) / np.hypot(*long_side.T)
    aspect = np.maximum(l1, l2) / np.minimum(l1, l2)
    assert np.median(aspect) > 1.5 and np.median(cos_h1) < 0.35, (np.median(aspect), np.median(cos_h1))
    again = gmsh_quads(bbox, xy, tris, _rotating_metric(xy))
    if sys.platform.startswith("linux"):
        assert np.array_equal(again[0], v) and np.array_equal(again[1], quads)


def test_mmg_adapter_makes_unit_triangles():
    from figures.cases import grid_points
    from figures.meshers import mmg_available, mmg_triangles

    assert mmg_available()
    bbox = (0.0, 0.0, 4.0, 2.0)
    xy, tris, _ = grid_points(bbox, 0.025)
    mesh = mmg_triangles(xy, tris, _rotating_metric(xy))
    median, in_band = _edge_check(mesh, bbox)
    assert 0.7 <= median <= 1.4 and in_band > 0.6, (median, in_band)


def test_iso_mach_has_no_lines_inside_the_aerofoil():
    """The MMG case meshes the aerofoil's inside at rest; its noise made the wall speckle."""
    import importlib

    from figures import cases
    from figures.catalog import WINDOWS

    cases.set_engine(lambda name: importlib.import_module(f"engine.{name}"))
    pts, off = cases.iso_mach_lines("mmg", WINDOWS["mmg"])
    mid = 0.5 * (pts[0::2] + pts[1::2])
    x = np.clip(mid[:, 0], 0.0, 1.0)
    half = 0.6 * (0.2969 * np.sqrt(x) - 0.126 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1015 * x**4)
    inside = (mid[:, 0] > 0.05) & (mid[:, 0] < 0.95) & (np.abs(mid[:, 1]) < 0.7 * half)
    assert len(mid) > 1000 and inside.sum() == 0, f"{inside.sum()} iso-Mach segments inside the aerofoil"


def main(argv):
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(prog="tests/test_figures.py", description="Re-make the figure references.")
    ap.add_argument("--update-references", metavar="DIR", nargs="?", const="", required=True)
    ap.add_argument("--only", help=f"comma list of images ({', '.join(IMAGES)}); default all")
    if not argv or argv[0] != "--update-references":
        print(__doc__)
        return 2
    a = ap.parse_args(argv)
    names = IMAGES if not a.only else tuple(n.strip() for n in a.only.split(",") if n.strip())
    bad = [n for n in names if n not in IMAGES]
    if bad or not names:
        ap.error(f"--only: no image {bad or a.only!r}; there are {', '.join(IMAGES)}")
    out = Path(a.update_references) if a.update_references else Path(tempfile.mkdtemp(prefix="figures-ref-"))
    out.mkdir(parents=True, exist_ok=True)
    missing = [n for n in names if not (out / f"{n}.json").is_file()]
    if missing:
        figures = "all" if len(missing) == len(IMAGES) else ",".join(n.removeprefix("fig") for n in missing)
        _run(out, figures)
    written = write_references(out, names)
    print(f"wrote {len(written)} reference(s) ({', '.join(written)}) to {REF_DIR} from {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
