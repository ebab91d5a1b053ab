"""Figure production (issue 7): every figure rendered once with --quick, in one subprocess.

The subprocess is ``python scripts/render_figures.py --figure all --quick`` (the bpy module, as
users run it without a Blender binary). Checks: each PNG exists, matches its JSON, is ≤ 300 kB;
line pixels cover a plausible share of each panel (the panel boxes come from figN.json); both
family colours appear in pseudo-mesh panels; two cheap figures re-rendered in a second process
give identical pixels. Also the argument handling of ``blender -b -P script -- args`` and the
clipping helpers (pure numpy, no Blender).
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "render_figures.py"
sys.path.insert(0, str(ROOT / "scripts"))

FIGURES = (5, 6, 7, 8, 9, 10, 11, 12, 13)
MAX_BYTES = 300 * 1024
WHITE = 245              # a pixel is "ink" if any channel is below this
SHARE = {                # plausible ink share per panel kind (fraction of the panel's pixels)
    "lines": (0.004, 0.60),
    "image": (0.50, 1.0),
    "surfaces": (0.10, 0.95),
    "missing": (0.0, 0.05),
}


def _run(out, figure, **env_extra):
    env = dict(os.environ, **env_extra)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(SCRIPT), "--figure", figure, "--quick", "--out", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, f"render_figures.py --figure {figure} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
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


def _summary(out, n):
    with open(out / f"fig{n}.json") as fh:
        return json.load(fh)


@pytest.mark.parametrize("n", FIGURES)
def test_figure_files(rendered, n):
    out, _ = rendered
    png = out / f"fig{n}.png"
    assert png.is_file() and (out / f"fig{n}.blend").is_file()
    s = _summary(out, n)
    assert s["bytes"] == png.stat().st_size <= MAX_BYTES
    px = _pixels(png)
    assert [px.shape[1], px.shape[0]] == s["size_px"]
    assert s["seconds"]["total"] > 0 and s["panels"]


@pytest.mark.parametrize("n", FIGURES)
def test_panels_have_plausible_ink(rendered, n):
    out, _ = rendered
    s = _summary(out, n)
    px = _pixels(out / f"fig{n}.png")
    ink = px.min(axis=2) < WHITE
    for p in s["panels"]:
        c0, r0, c1, r1 = p["box_px"]
        inner = ink[r0 + 2:r1 - 2, c0 + 2:c1 - 2]            # inside the frame
        lo, hi = SHARE[p["kind"]]
        share = float(inner.mean())
        assert lo <= share <= hi, f"fig{n} panel {p['label']!r} ({p['kind']}): ink share {share:.4f} not in [{lo}, {hi}]"
    assert not ink[:2].any() and not ink[-2:].any(), f"fig{n}: ink touches the top or bottom image border"


def test_pseudomesh_panels_show_both_families(rendered):
    from figures.scene import COLORS
    out, _ = rendered
    checked = 0
    for n in FIGURES:
        px = _pixels(out / f"fig{n}.png").astype(int)
        for p in _summary(out, n)["panels"]:
            if p["families"] != ["major", "minor"]:        # a pseudo-mesh in the two family colours
                continue
            c0, r0, c1, r1 = p["box_px"]
            box = px[r0:r1, c0:c1]
            for fam in ("major", "minor"):
                target = np.round(255 * np.array(COLORS[fam])).astype(int)
                near = (np.abs(box - target).max(axis=2) < 40).sum()
                assert near >= 20, f"fig{n} {p['label']!r}: only {near} pixels of the {fam} colour"
            checked += 1
    assert checked >= 8


def test_contact_sheet(rendered):
    out, _ = rendered
    sheet = out / "contact_sheet.png"
    assert sheet.is_file() and sheet.stat().st_size <= MAX_BYTES
    px = _pixels(sheet)
    assert px.shape[1] == 1200 and (px.min(axis=2) < WHITE).mean() > 0.05


def test_rerender_is_identical(rendered, tmp_path):
    out, _ = rendered
    _run(tmp_path, "6,7")
    for n in (6, 7):
        a, b = _pixels(out / f"fig{n}.png"), _pixels(tmp_path / f"fig{n}.png")
        assert a.shape == b.shape and np.array_equal(a, b), f"fig{n}: {np.count_nonzero((a != b).any(axis=2))} pixels differ"


def test_without_mmg_a_clear_panel(tmp_path):
    stdout, _ = _run(tmp_path, "5", METRIC_PSEUDOMESH_NO_MMG="1")
    assert "MMG NOT available" in stdout
    s = _summary(tmp_path, 5)
    assert [p["kind"] for p in s["panels"]] == ["lines", "missing", "lines"] and s["mmg"] is False


def test_stdout_reports_each_figure(rendered):
    _, stdout = rendered
    for n in FIGURES:
        assert f"fig{n}: " in stdout and "render" in stdout
    assert "contact sheet:" in stdout


# ------------------------------------------------------------------------------ no Blender needed
def test_script_args_after_double_dash():
    from render_figures import script_args
    assert script_args(["blender", "-b", "-P", "x.py", "--", "--figure", "5"]) == ["--figure", "5"]
    assert script_args(["x.py", "--figure", "all", "--quick"]) == ["--figure", "all", "--quick"]
    assert script_args(["blender", "-b", "-P", "x.py", "--"]) == []


def test_bad_figure_number_is_a_clear_error():
    proc = subprocess.run([sys.executable, str(SCRIPT), "--figure", "4", "--out", "/nonexistent"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "no figure [4]" in proc.stderr


def test_clip_polylines_cuts_on_the_border():
    from figures.geometry import clip_polylines
    pts = np.array([[-1.0, 0.5], [0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.8], [0.2, 0.2]])
    off = np.array([0, 3, 6])
    p, o, src, idx = clip_polylines(pts, off, (0.0, 0.0, 1.0, 1.0))
    lines = [p[o[i]:o[i + 1]] for i in range(len(o) - 1)]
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
    pts, off = iso_lines(xy, tris, 2.0 * xy[:, 0] + xy[:, 1], [0.55, 1.75])   # levels miss the vertices
    assert len(off) > 10 and np.all(np.diff(off) == 2)
    f = 2.0 * pts[:, 0] + pts[:, 1]
    assert np.all(np.isclose(f, 0.55) | np.isclose(f, 1.75))
    seg = pts[1::2] - pts[0::2]
    # the two straight lines across the unit square: (0.275, 0)-(0, 0.55) and (0.375, 1)-(0.875, 0)
    assert np.isclose(np.hypot(seg[:, 0], seg[:, 1]).sum(), np.hypot(0.275, 0.55) + np.hypot(0.5, 1.0))
