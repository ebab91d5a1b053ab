"""The one-page report (engine/report.py, ``python -m engine report``): its numbers are `stats`'s,
the page has every panel and none is blank, the HTML holds the numbers, bad inputs exit 2 with
nothing written."""

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import run_engine

import engine
from engine import report
from engine.quality import pseudomesh_stats

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def eq13():
    field = engine.AnalyticField("eq13")
    return engine.trace(field, seed=0), field


@pytest.fixture(scope="module")
def built(eq13, tmp_path_factory):
    pm, field = eq13
    d = tmp_path_factory.mktemp("report")
    png = report.build_report(pm, field, d / "r.png")
    page = report.build_report(pm, field, d / "r.html")
    return d, png, page


def _cli(*args):
    return run_engine("report", *args, timeout=300)


def test_numbers_are_stats_numbers(eq13, built):
    pm, field = eq13
    _, res, _ = built
    s = pseudomesh_stats(pm, field)
    n = res["numbers"]
    assert n["lines"] == s["counts"]["lines"] and n["points"] == s["counts"]["points"]
    assert n["major lines"] == s["counts"]["major"]["lines"] and n["minor lines"] == s["counts"]["minor"]["lines"]
    for key, (group, name) in {
        "spacing median": ("spacing", "median"),
        "spacing p10": ("spacing", "p10"),
        "spacing p90": ("spacing", "p90"),
        "spacing in unit band": ("spacing", "share_unit_band"),
        "coverage major": ("coverage", "major"),
        "coverage minor": ("coverage", "minor"),
        "alignment p95 (deg)": ("alignment", "p95"),
        "median line length": ("fragmentation", "median_line_length"),
    }.items():
        assert n[key] == s[group][name], key
    for reason, count in s["counts"]["stop_reasons"].items():
        assert n[f"ends: {reason}"] == count
    assert sum(v for k, v in n.items() if k.startswith("ends: ")) == 2 * pm.n_lines
    kinds = pm.extras["degenerate_kind"]
    assert n["wedges"] == int((kinds == 0).sum()) and n["trisectors"] == int((kinds == 1).sum())
    assert n["degenerate curves"] == len(pm.extras["degenerate_curves_offsets"]) - 1
    # a unit pseudo-mesh: about one major/minor crossing per unit of metric area
    assert n["metric area"] == pytest.approx(field.unit_cells())
    assert 0.85 < n["cell density"] < 1.15


def test_on_a_mesh_the_numbers_and_the_spacing_panel_give_the_band_by_size_growth(tmp_path):
    """A P1 metric whose sizes grow by e per metric unit everywhere (h = 0.05 + x): the numbers
    hold the band of every growth bin, all of it in 2-4, none elsewhere."""
    from engine.fields import P1Field
    from engine.io import grid_triangles

    n = 21
    g = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(g, g)
    verts = np.c_[X.ravel(), Y.ravel()]
    h = 0.05 + verts[:, 0]
    field = P1Field(verts, grid_triangles(n, n), np.c_[h**-2, np.zeros(n * n), h**-2], name="growing")
    pm = engine.trace(field, seed=0)
    res = report.build_report(pm, field, tmp_path / "r.png", probes=2000)
    nums = res["numbers"]
    assert nums["in band, size growth 2-4"] == nums["spacing in unit band"]
    for key in ("in band, size growth 1-1.3", "in band, size growth 1.3-2", "in band, size growth > 4"):
        assert nums[key] is None
    assert report.growth_key([4.0, None]) == "in band, size growth > 4"
    assert (tmp_path / "r.png").stat().st_size > 10000


def test_crossings_of_a_grid():
    """3 horizontal (major) × 4 vertical (minor) lines of 2 segments each: 12 crossings."""
    lines, fam = [], []
    for y in (0.5, 1.5, 2.5):
        lines.append([[0.0, y], [2.0, y], [4.0, y]])
        fam.append(0)
    for x in (0.5, 1.5, 2.0, 3.5):  # x = 2 passes through the major lines' shared vertex
        lines.append([[x, 0.0], [x, 1.5], [x, 3.0]])  # and y = 1.5 through its own shared vertex
        fam.append(1)
    pts = np.concatenate(lines)
    off = np.arange(0, 3 * len(lines) + 1, 3)
    pm = engine.PseudoMesh(pts, off, fam, (0, 0, 4, 3))
    c = report.crossings(pm)
    assert len(c) == 12
    assert len({(round(x, 9), round(y, 9)) for x, y in c}) == 12


def test_png_has_every_panel_and_none_is_blank(built):
    from PIL import Image

    d, res, _ = built
    assert [p["name"] for p in res["panels"]] == list(report.PANELS) and len(report.PANELS) == 9
    with Image.open(d / "r.png") as im:
        grey = np.asarray(im.convert("L"), dtype=float)
    H, W = grey.shape
    boxes = [p["box_px"] for p in res["panels"]]
    for p, (c0, r0, c1, r1) in zip(res["panels"], boxes):
        assert 0 <= c0 < c1 <= W and 0 <= r0 < r1 <= H, p
        assert (c1 - c0) * (r1 - r0) > 0.02 * W * H, f"panel {p['name']} is tiny"
        region = grey[r0:r1, c0:c1]
        assert region.std() > 8.0, f"panel {p['name']!r} looks blank (grey std {region.std():.1f})"
    # panels do not overlap
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (i, j)


def test_html_holds_panels_and_numbers(built):
    d, _, res = built
    text = (d / "r.html").read_text()
    assert text.count("data:image/png;base64,") == len(report.PANELS) - 1  # the numbers are a table
    nums = json.loads(re.search(r'id="numbers-json">(.*?)</script>', text, re.S).group(1).replace("&quot;", '"'))
    assert nums == json.loads(json.dumps(res["numbers"]))
    for k, v in res["numbers"].items():
        assert f"<td>{k}</td><td>{report._fmt(v)}</td>" in text.replace("&#x27;", "'"), k


def test_cli_writes_both(tmp_path):
    npz = tmp_path / "eq13.npz"
    run_engine("trace", "eq13", "--size-scale", "2", "-o", npz, timeout=300, check=True)
    proc = _cli(npz, "eq13", "-o", tmp_path / "r.png", "-o", tmp_path / "r.html")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "cell density" in (tmp_path / "r.html").read_text()


@pytest.fixture(scope="module")
def small_npz(tmp_path_factory, eq13):
    d = tmp_path_factory.mktemp("bad")
    pm, _ = eq13
    pm.save_npz(d / "eq13.npz")
    return d


@pytest.mark.parametrize(
    "case", ["missing", "not_zip", "not_pseudomesh", "other_source", "output_is_input", "bad_extension", "no_directory"]
)
def test_bad_inputs_exit_2_and_write_nothing(small_npz, tmp_path, case):
    npz = small_npz / "eq13.npz"
    before = npz.read_bytes()
    out = tmp_path / "r.png"
    args = [npz, "eq13", "-o", out]
    expect = ""
    if case == "missing":
        args[0], expect = tmp_path / "nope.npz", "no such pseudo-mesh file"
    elif case == "not_zip":
        p = tmp_path / "x.npz"
        p.write_text("hello")
        args[0], expect = p, "not a zip archive"
    elif case == "not_pseudomesh":
        p = tmp_path / "y.npz"
        np.savez(p, a=np.arange(3))
        args[0], expect = p, "not a pseudo-mesh file"
    elif case == "other_source":
        args[1], expect = "eq12", "traced from 'eq13', not from 'eq12'"
    elif case == "output_is_input":
        out = npz.with_suffix(".png")
        os.symlink(npz, out)
        args[3], expect = out, "is the input file"
    elif case == "bad_extension":
        args[3], expect = tmp_path / "r.pdf", "unknown output format '.pdf'; use .png or .html"
    elif case == "no_directory":
        args[3], expect = tmp_path / "nodir" / "r.png", "does not exist"
    listing = sorted(os.listdir(tmp_path))
    proc = _cli(*args)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert expect in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert sorted(os.listdir(tmp_path)) == listing
    assert npz.read_bytes() == before
    if case == "output_is_input":
        out.unlink()


def test_api_refuses_a_field_that_does_not_match(eq13, tmp_path):
    pm, _ = eq13
    from engine.errors import EngineError

    with pytest.raises(EngineError, match="not from 'eq12'"):
        report.build_report(pm, engine.AnalyticField("eq12"), tmp_path / "r.png")
    assert not os.listdir(tmp_path)
