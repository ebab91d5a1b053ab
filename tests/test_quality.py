"""Quality measures of pseudo-meshes built by hand, where the answers are known."""

import json
import math

import numpy as np
import pytest

from engine.cli import main
from engine.errors import EngineError, ParameterError
from engine.fields import AnalyticField, GridField, P1Field, h_eq11
from engine.pseudomesh import PseudoMesh
from engine.quality import domain_probes, pseudomesh_stats
from engine.stops import STOP_DOMAIN, STOP_LOOP, STOP_PROXIMITY

SQRT2 = math.sqrt(2.0)


# ----------------------------------------------------------------------------------------------
# builders
# ----------------------------------------------------------------------------------------------
def constant_field(h1, h2, angle_deg=0.0, box=(0.0, 0.0, 1.0, 1.0)):
    """Constant metric with size h1 along (cos θ, sin θ) (the major direction) and h2 across."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    R = np.array([[c, -s], [s, c]])
    M = R @ np.diag([h1**-2, h2**-2]) @ R.T
    tens = np.tile([M[0, 0], M[0, 1], M[1, 1]], (2, 2, 1))
    return GridField(tens, origin=box[:2], spacing=(box[2] - box[0], box[3] - box[1]), name="constant")


def clip_line(p, d, box):
    """Parameter range [t0, t1] of p + t·d inside the box (Liang–Barsky), or None."""
    t0, t1 = -np.inf, np.inf
    for k in range(2):
        lo, hi = box[k], box[k + 2]
        if abs(d[k]) < 1e-15:
            if not lo - 1e-12 <= p[k] <= hi + 1e-12:
                return None
            continue
        a, b = (lo - p[k]) / d[k], (hi - p[k]) / d[k]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return (t0, t1) if t1 > t0 + 1e-12 else None


def parallel_lines(angle_deg, spacing, box, step, family, through=None):
    """Straight lines along angle_deg, ``spacing`` apart (Euclidean), one of them through the
    point ``through`` (default: the box centre), clipped to the box."""
    d = np.array([math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))])
    n = np.array([-d[1], d[0]])
    centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2] if through is None else through, float)
    reach = math.hypot(box[2] - box[0], box[3] - box[1])
    lines = []
    for k in range(-int(reach / spacing) - 1, int(reach / spacing) + 2):
        p = centre + k * spacing * n
        r = clip_line(p, d, box)
        if r is None:
            continue
        m = max(2, int(math.ceil((r[1] - r[0]) / step)) + 1)
        t = np.linspace(r[0], r[1], m)
        lines.append((p + t[:, None] * d, family))
    return lines


def pseudomesh(lines, bbox, **kw):
    pts = np.concatenate([l for l, _ in lines]) if lines else np.zeros((0, 2))
    offsets = np.concatenate([[0], np.cumsum([len(l) for l, _ in lines])]).astype(np.int64)
    return PseudoMesh(pts, offsets, [f for _, f in lines], bbox, **kw)


def eq12_major_lines(eps=0.01, step=0.25):
    """Horizontal lines of eq12 exactly one metric unit apart: ∫ dy / ((1 + eps) h(y)) = k."""
    y = np.linspace(0.0, 9.0, 400001)
    inv = 1.0 / ((1.0 + eps) * np.array([h_eq11(v) for v in y]))
    F = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(y))])
    ys = np.interp(np.arange(0, int(F[-1]) + 1), F, y)
    lines = []
    for yk in ys:
        m = int(math.ceil(7.0 / (step * h_eq11(yk)))) + 1
        x = np.linspace(0.0, 7.0, m)
        lines.append((np.c_[x, np.full(m, yk)], 0))
    return lines


def values_of(stats):
    return stats["spacing"]


# ----------------------------------------------------------------------------------------------
# spacing
# ----------------------------------------------------------------------------------------------
def test_unit_parallel_lines_in_a_constant_metric():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    lines = parallel_lines(0, 0.2, box, 0.05, 0, through=(0, 0)) + parallel_lines(90, 0.1, box, 0.05, 1, through=(0, 0))
    assert len(lines) == 6 + 11
    st = pseudomesh_stats(pseudomesh(lines, box), f, probes=2000)
    sp = st["spacing"]
    assert sp["median"] == pytest.approx(1.0, abs=1e-9)
    assert sp["p10"] == pytest.approx(1.0, abs=1e-9) and sp["p90"] == pytest.approx(1.0, abs=1e-9)
    assert sp["share_unit_band"] == 1.0
    for fam in ("major", "minor"):
        assert sp["per_family"][fam]["median"] == pytest.approx(1.0, abs=1e-9)
    # major lines: 6 lines of metric length 10 -> 20 samples each; minor: 11 lines x 10 samples
    assert sp["samples"] == 6 * 20 + 11 * 10
    # only the four boundary lines have a side without a neighbour
    assert sp["sides_without_line"] == 2 * 20 + 2 * 10
    assert sp["n"] == 2 * sp["samples"] - sp["sides_without_line"]
    assert st["coverage"]["major"] == 1.0 and st["coverage"]["minor"] == 1.0
    assert st["alignment"]["p95"] == pytest.approx(0.0, abs=1e-9)


def test_lines_two_units_apart_are_outside_the_unit_band():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    st = pseudomesh_stats(pseudomesh(parallel_lines(0, 0.4, box, 0.05, 0), box), f, probes=500)
    assert st["spacing"]["median"] == pytest.approx(2.0, abs=1e-9)
    assert st["spacing"]["share_unit_band"] == 0.0
    assert st["spacing"]["per_family"]["minor"]["n"] == 0


def test_neighbours_beyond_the_cutoff_are_ignored():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    pm = pseudomesh(parallel_lines(0, 0.8, box, 0.05, 0, through=(0, 0.1)), box)  # 4 units apart
    assert pm.n_lines == 2
    st = pseudomesh_stats(pm, f, probes=500)
    assert st["spacing"]["n"] == 0 and st["spacing"]["median"] is None
    assert st["spacing"]["sides_without_line"] == 2 * st["spacing"]["samples"]
    st = pseudomesh_stats(pm, f, probes=500, cutoff=5.0)
    assert st["spacing"]["median"] == pytest.approx(4.0, abs=1e-9)


def test_rotated_metric_spacing_and_alignment():
    box = (0.0, 0.0, 2.0, 1.5)
    f = constant_field(0.05, 0.1, angle_deg=30)
    lines = parallel_lines(30, 0.1, box, 0.02, 0) + parallel_lines(120, 0.05, box, 0.02, 1)
    pm = pseudomesh(lines, box)
    st = pseudomesh_stats(pm, f, probes=3000)
    sp = st["spacing"]
    assert sp["p10"] == pytest.approx(1.0, abs=1e-7) and sp["p90"] == pytest.approx(1.0, abs=1e-7)
    assert sp["share_unit_band"] == 1.0
    assert st["alignment"]["p95"] < 1e-6
    assert st["coverage"]["major"] == 1.0 and st["coverage"]["minor"] == 1.0
    # the same lines against a metric turned 5 degrees further: every segment is 5 degrees off
    st = pseudomesh_stats(pm, constant_field(0.05, 0.1, angle_deg=35, box=box), probes=500)
    for key in ("p50", "p95", "max"):
        assert st["alignment"][key] == pytest.approx(5.0, abs=1e-6)
        for fam in ("major", "minor"):
            assert st["alignment"]["per_family"][fam][key] == pytest.approx(5.0, abs=1e-6)


def test_spacing_is_integrated_along_the_ray_in_a_varying_metric():
    """eq12's sizes vary 20x across y: a metric frozen at the sample would be far off."""
    field = AnalyticField("eq12")
    pm = pseudomesh(eq12_major_lines(), field.bbox)
    st = pseudomesh_stats(pm, field, probes=2000)
    sp = st["spacing"]["per_family"]["major"]
    assert sp["median"] == pytest.approx(1.0, abs=1e-3)
    assert sp["p10"] == pytest.approx(1.0, abs=3e-3) and sp["p90"] == pytest.approx(1.0, abs=3e-3)
    assert sp["share_unit_band"] == 1.0
    assert st["coverage"]["major"] == 1.0 and st["coverage"]["minor"] == 0.0
    assert st["alignment"]["p95"] < 1e-9


def test_a_line_is_its_own_neighbour_only_far_along_it():
    """A hairpin: two legs 1 unit apart joined by a half circle, all one line."""
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    x = np.linspace(0.1, 0.8, 36)
    a = np.linspace(-math.pi / 2, math.pi / 2, 40)[1:-1]
    leg1 = np.c_[x, np.full_like(x, 0.4)]
    turn = np.c_[0.8 + 0.1 * np.cos(a), 0.5 + 0.1 * np.sin(a)]
    leg2 = np.c_[x[::-1], np.full_like(x, 0.6)]
    pm = pseudomesh([(np.concatenate([leg1, turn, leg2]), 0)], box)
    st = pseudomesh_stats(pm, f, probes=500)
    leg_samples = 2 * 14  # each leg is 7 metric units long: 14 samples
    values = st["spacing"]
    assert values["n"] >= leg_samples
    assert values["median"] == pytest.approx(1.0, abs=1e-9)
    st = pseudomesh_stats(pm, f, probes=500, own_gap=1e9)
    assert st["spacing"]["n"] == 0


def test_closed_loop_ends_are_not_neighbours():
    """A circle traced as a loop: its two ends meet, yet no spacing value comes from that."""
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    a = np.linspace(0, 2 * math.pi, 200)
    circle = np.c_[0.5 + 0.3 * np.cos(a), 0.5 + 0.3 * np.sin(a)]
    circle[-1] += (1e-4, 0.0)  # an imperfect closure, as integrators leave it
    pm = pseudomesh([(circle, 0)], box, stop_reason=[[STOP_LOOP, STOP_LOOP]])
    st = pseudomesh_stats(pm, f, probes=500, cutoff=10.0)
    assert st["spacing"]["n"] > 0
    # every inward ray crosses the far side of the circle: 0.6 Euclidean, at least 3 metric units
    assert st["spacing"]["p10"] >= 3.0 - 1e-9


def test_rays_stop_at_holes_of_the_domain():
    """A P1 square [0, 3]² with a hole (1, 2)²: lines above and below the hole are not neighbours
    across it; the same lines beside the hole are (through the domain)."""
    n = 13
    g = np.linspace(0.0, 3.0, n)
    X, Y = np.meshgrid(g, g, indexing="xy")
    verts = np.c_[X.ravel(), Y.ravel()]
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            cx, cy = (g[i] + g[i + 1]) / 2, (g[j] + g[j + 1]) / 2
            if 1.0 < cx < 2.0 and 1.0 < cy < 2.0:
                continue
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            tris += [(a, b, d), (a, d, c)]
    field = P1Field(verts, tris, np.tile([100.0, 0.0, 25.0], (len(verts), 1)), name="holed")
    box = (0.0, 0.0, 3.0, 3.0)
    x_hole, x_side = np.linspace(1.2, 1.8, 13), np.linspace(0.2, 0.8, 13)
    lines = [(np.c_[x, np.full(13, y)], 0) for x in (x_hole, x_side) for y in (0.9, 2.1)]
    st = pseudomesh_stats(pseudomesh(lines, box), field, probes=1000, cutoff=10.0, details=True)
    A = st["arrays"]
    spacing, line = A["spacing"], A["sample_line"]
    assert np.isnan(spacing[line < 2]).all()  # across the hole: nothing
    side = spacing[line >= 2]
    assert np.isfinite(side).sum() == (line >= 2).sum()  # one side each (the other: 10+ units)
    assert np.nanmax(np.abs(side - 6.0)) < 1e-6  # 1.2 Euclidean = 6 metric units
    assert A["probe_covered"].shape == (len(A["probe_xy"]), 2) and field.inside(A["probe_xy"]).all()
    assert A["segment_angle"].shape == (4 * 12,)


@pytest.mark.parametrize("a, expected_bin", [(0.1, 0), (0.5, 1), (1.0, 2), (2.0, 3)])
def test_spacing_by_growth_bins_samples_by_the_metric_growth_per_unit(a, expected_bin):
    """Sizes h = 0.05 + a·x grow by exactly e^a per metric unit along x (d ln h per metric unit
    = dh/dx), so on a P1 grid of that metric every sample is in the bin of e^a; an analytic
    field has no mesh and no ``by_growth``."""
    from engine.io import grid_triangles
    from engine.quality import GROWTH_BINS

    n = 21
    g = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(g, g)
    verts = np.c_[X.ravel(), Y.ravel()]
    h = 0.05 + a * verts[:, 0]
    field = P1Field(verts, grid_triangles(n, n), np.c_[h**-2, np.zeros(len(h)), h**-2], name="linear sizes")
    x = np.linspace(0.02, 0.98, 49)
    lines = [(np.c_[x, np.full(len(x), y)], 0) for y in (0.3, 0.35, 0.4)]
    st = pseudomesh_stats(pseudomesh(lines, (0.0, 0.0, 1.0, 1.0)), field, measures="spacing")
    rows = st["spacing"]["by_growth"]
    assert [r["growth"] for r in rows] == [
        [lo, hi if math.isfinite(hi) else None] for lo, hi in zip(GROWTH_BINS, GROWTH_BINS[1:])
    ]
    assert GROWTH_BINS[expected_bin] <= math.exp(a) < GROWTH_BINS[expected_bin + 1]
    assert [r["samples"] for r in rows] == [st["spacing"]["samples"] if k == expected_bin else 0 for k in range(4)]
    assert rows[expected_bin]["n"] == st["spacing"]["n"]
    assert rows[expected_bin]["share_unit_band"] == st["spacing"]["share_unit_band"]
    analytic = pseudomesh_stats(pseudomesh(lines, (0.0, 0.0, 1.0, 1.0)), AnalyticField("eq12"), measures="spacing")
    assert "by_growth" not in analytic["spacing"]


def test_growth_at_on_a_grid_field_is_that_of_the_same_nodes_as_a_p1_mesh():
    """A grid field's growth at a point is the faster of its cell's two triangles, the same
    numbers as the P1 field on the grid's nodes and triangles; NaN outside both."""
    from engine.io import grid_triangles, grid_vertices
    from engine.quality import growth_at

    ny, nx = 7, 9
    verts = grid_vertices(ny, nx, (1.0, 2.0), (0.5, 0.25))
    rng = np.random.default_rng(4)
    h1, h2 = np.exp(rng.uniform(np.log(0.05), np.log(0.5), (2, len(verts))))
    tens = np.c_[h1**-2, np.zeros(len(verts)), h2**-2]
    grid = GridField(tens.reshape(ny, nx, 3), origin=(1.0, 2.0), spacing=(0.5, 0.25), size_scale=2.0)
    mesh = P1Field(verts, grid_triangles(ny, nx), tens, size_scale=2.0)
    cx = 1.0 + 0.5 * (np.arange(nx - 1) + 0.5)
    cy = 2.0 + 0.25 * (np.arange(ny - 1) + 0.5)
    X, Y = np.meshgrid(cx, cy)
    centres = np.c_[X.ravel(), Y.ravel()]
    # the two triangles of a cell, at points just inside each (either side of its diagonal)
    lower = growth_at(mesh, centres + [0.1, -0.05])
    upper = growth_at(mesh, centres + [-0.1, 0.05])
    np.testing.assert_allclose(growth_at(grid, centres), np.maximum(lower, upper))
    outside = np.array([[0.0, 0.0], [5.1, 2.5]])
    assert np.isnan(growth_at(grid, outside)).all() and np.isnan(growth_at(mesh, outside)).all()
    assert growth_at(AnalyticField("eq12"), centres) is None


def test_the_band_falls_where_the_su2_metric_grows_fast():
    """On the shared SU2 transonic metric (raw), the spacing band is highest where the metric's
    sizes grow by less than 1.3 per unit and lowest where they grow by more than 4 (issue 15:
    the T-junctions a family of lines needs to follow a fast-changing size)."""
    from engine.io import read_source
    from engine.placement import trace
    from engine.sources import load_source
    from scripts.shared_data import shared_data_dir

    path = shared_data_dir() / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"
    field = load_source(read_source(str(path)), hessian_of="mach").to_field()
    rows = pseudomesh_stats(trace(field), field, measures="spacing")["spacing"]["by_growth"]
    bands = [r["share_unit_band"] for r in rows]
    assert all(r["samples"] > 300 for r in rows)
    assert bands[0] > 0.85 and bands[0] > bands[1] > bands[3] and bands[0] - bands[3] > 0.15


# ----------------------------------------------------------------------------------------------
# coverage
# ----------------------------------------------------------------------------------------------
def test_coverage_of_lines_three_units_apart_is_two_thirds():
    f = constant_field(0.1, 0.2, box=(0.0, 0.0, 1.0, 1.8))
    box = (0.0, 0.0, 1.0, 1.8)
    lines = [(np.c_[np.linspace(0, 1, 21), np.full(21, y)], 0) for y in (0.0, 0.6, 1.2, 1.8)]
    st = pseudomesh_stats(pseudomesh(lines, box), f, probes=6000)
    cov = st["coverage"]
    assert cov["major"] == pytest.approx(2.0 / 3.0, abs=0.02)
    assert cov["minor"] == 0.0
    assert cov["anisotropic"]["probes"] == cov["probes"] and cov["isotropic"]["probes"] == 0
    # the field's anisotropy is 0.6: with tau above it every probe is isotropic
    st = pseudomesh_stats(pseudomesh(lines, box), f, probes=2000, isotropic_threshold=0.7)
    assert st["coverage"]["isotropic"]["probes"] == st["coverage"]["probes"]
    assert st["coverage"]["isotropic"]["major"] == pytest.approx(2.0 / 3.0, abs=0.03)
    assert st["coverage"]["anisotropic"]["major"] is None
    assert st["alignment"]["segments"] == 0 and st["alignment"]["excluded"] == 4 * 20


def test_probes_follow_the_metric_density():
    field = AnalyticField("eq12")
    xy, w, tens = domain_probes(field, 8000, seed=3)
    assert 0.75 * 8000 <= len(xy) <= 1.3 * 8000
    assert field.inside(xy).all()
    y = np.linspace(0, 9, 200001)
    dens = 1.0 / (1.01 * np.array([h_eq11(v) for v in y]) ** 2)
    band = lambda a, b: 7.0 * np.trapz(dens[(y >= a) & (y <= b)], y[(y >= a) & (y <= b)])
    assert w.sum() == pytest.approx(band(0, 9), rel=0.03)
    # the share of probes in a band is the share of the metric area there (±3σ of the counts)
    for a, b in ((0, 1), (0, 2), (4, 5), (7, 9)):
        expected = band(a, b) / band(0, 9)
        share = np.mean((xy[:, 1] >= a) & (xy[:, 1] < b))
        assert share == pytest.approx(expected, rel=0.05 + 3.0 / math.sqrt(expected * len(xy)))
    again = domain_probes(field, 8000, seed=3)
    assert np.array_equal(again[0], xy)
    assert not np.array_equal(domain_probes(field, 8000, seed=4)[0], xy)


# ----------------------------------------------------------------------------------------------
# fragmentation, counts, determinism
# ----------------------------------------------------------------------------------------------
def test_fragmentation_from_arclength_or_from_the_field():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    lines = [
        (np.c_[np.linspace(0, 1, 11), np.full(11, 0.2)], 0),
        (np.c_[np.linspace(0, 1, 11), np.full(11, 0.4)], 0),
        (np.c_[np.linspace(0, 0.5, 6), np.full(6, 0.6)], 0),
        (np.c_[np.full(5, 0.5), np.linspace(0, 0.8, 5)], 1),
    ]  # minor: 0.8 / 0.2 = 4 units
    pm = pseudomesh(lines, box, stop_reason=[[STOP_DOMAIN, STOP_DOMAIN]] * 3 + [[STOP_DOMAIN, STOP_PROXIMITY]])
    st = pseudomesh_stats(pm, f, probes=500)
    fr = st["fragmentation"]
    assert fr["source"] == "field"
    assert fr["median_line_length"] == pytest.approx(7.5)
    assert fr["mean_line_length"] == pytest.approx((10 + 10 + 5 + 4) / 4)
    assert fr["total_length"] == pytest.approx(29.0)
    arc = np.concatenate(
        [np.linspace(0, 10, 11), np.linspace(0, 10, 11), np.linspace(0, 5, 6), np.linspace(0, 3, 5)]
    )  # a tracer's own (different) record
    pm.arclength = arc
    fr = pseudomesh_stats(pm, f, probes=500)["fragmentation"]
    assert fr["source"] == "arclength" and fr["mean_line_length"] == pytest.approx(28 / 4)
    c = st["counts"]
    assert (c["lines"], c["points"]) == (4, 33)
    assert c["major"] == {"lines": 3, "points": 28} and c["minor"] == {"lines": 1, "points": 5}
    assert c["stop_reasons"] == {"domain": 7, "proximity": 1}


def test_same_seed_same_numbers_and_json_ready():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    pm = pseudomesh(parallel_lines(10, 0.3, box, 0.03, 0) + parallel_lines(100, 0.1, box, 0.03, 1), box)
    a = pseudomesh_stats(pm, f, probes=3000, seed=1)
    b = pseudomesh_stats(pm, f, probes=3000, seed=1)
    c = pseudomesh_stats(pm, f, probes=3000, seed=2)
    for s in (a, b, c):
        s.pop("timings")
    assert a == b
    assert a["coverage"] != c["coverage"]
    json.dumps(a, allow_nan=False)


@pytest.mark.parametrize("case", ["su2", "portrait"])
def test_one_thread_and_two_measure_the_same(case, monkeypatch):
    """The spacing rays and the coverage probes, half of them in a helper thread (a mesh and a
    grid field): the same numbers and per-sample arrays as in one thread, and the helper did
    measure (both threads ran each kernel)."""
    import threading

    import engine.quality as Q
    from engine.io import read_source
    from engine.placement import trace
    from engine.sources import load_source
    from scripts.shared_data import shared_data_dir

    data = shared_data_dir()
    if case == "su2":
        field = load_source(
            read_source(str(data / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2")), hessian_of="mach"
        ).to_field()
    else:
        field = load_source(read_source(str(data / "riemann_portrait" / "Georg_Friedrich_Bernhard_Riemann.jpeg")))
        field = field.to_field().with_size_scale(3.0)
    pm = trace(field, seed=0)
    ran = []
    for name in ("_spacing_kernel", "_coverage_kernel"):
        kernel = getattr(Q, name)

        def recorded(*a, _kernel=kernel, _name=name):
            ran.append((_name, threading.current_thread().name))
            return _kernel(*a)

        monkeypatch.setattr(Q, name, recorded)
    one = pseudomesh_stats(pm, field, measures=("spacing", "coverage"), details=True, threads=1)
    assert sorted(set(ran)) == [("_coverage_kernel", "MainThread"), ("_spacing_kernel", "MainThread")]
    ran.clear()
    two = pseudomesh_stats(pm, field, measures=("spacing", "coverage"), details=True, threads=2)
    assert {t for _, t in ran} == {"MainThread", "pseudomesh-measure"} and len(ran) == 4, ran
    for key in ("spacing", "coverage"):
        assert one[key] == two[key]
    for key, value in one["arrays"].items():
        np.testing.assert_array_equal(value, two["arrays"][key], err_msg=key)
    with pytest.raises(ParameterError, match="threads must be 1 or 2"):
        pseudomesh_stats(pm, field, measures="spacing", threads=3)


def test_mismatched_source_is_warned_about():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    pm = pseudomesh(parallel_lines(0, 0.2, box, 0.05, 0), box, source={"name": "eq13", "size_scale": 0.5})
    warnings = pseudomesh_stats(pm, f, probes=200)["warnings"]
    assert any("eq13" in w for w in warnings) and any("size_scale" in w for w in warnings)


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
def test_bad_pseudomesh_and_parameters():
    f = constant_field(0.1, 0.2)
    box = (0.0, 0.0, 1.0, 1.0)
    pm = pseudomesh(parallel_lines(0, 0.2, box, 0.05, 0), box)
    with pytest.raises(ParameterError, match="cutoff"):
        pseudomesh_stats(pm, f, cutoff=0)
    with pytest.raises(ParameterError, match="probes"):
        pseudomesh_stats(pm, f, probes=0)
    with pytest.raises(ParameterError, match="isotropic"):
        pseudomesh_stats(pm, f, isotropic_threshold=1.5)
    pm.points[3, 1] = np.nan
    with pytest.raises(EngineError, match="point 3"):
        pseudomesh_stats(pm, f)
    pm = pseudomesh([(np.c_[[0.1, 0.2], [0.5, 0.5]], 2)], box)
    with pytest.raises(EngineError, match="line 0 has family 2"):
        pseudomesh_stats(pm, f)


def test_cli_stats_prints_json(tmp_path, capsys):
    field = AnalyticField("eq12")
    pm = pseudomesh(eq12_major_lines(), field.bbox, source=field.describe())
    path = tmp_path / "eq12.npz"
    pm.save_npz(path)
    assert main(["stats", str(path), "eq12", "--probes", "1000"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["spacing"]["median"] == pytest.approx(1.0, abs=1e-3)
    assert out["coverage"]["major"] == 1.0 and out["coverage"]["probes"] > 500
    assert out["counts"]["lines"] == pm.n_lines and out["warnings"] == []
    assert out["pseudomesh"]["path"] == str(path)
    # --size-scale defaults to the traced one; an explicit other value is warned about
    small = AnalyticField("eq12", size_scale=0.5)
    pm = pseudomesh(parallel_lines(0, 0.5, (0, 0, 7, 9), 0.1, 0), (0, 0, 7, 9), source=small.describe())
    pm.save_npz(path)
    assert main(["stats", str(path), "eq12", "--probes", "500"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["source"]["size_scale"] == 0.5 and out["warnings"] == []
    assert main(["stats", str(path), "eq12", "--probes", "500", "--size-scale", "1"]) == 0
    assert "size_scale" in json.loads(capsys.readouterr().out)["warnings"][0]
    # --measures: only those (and the counts), or exit code 2 naming an unknown one
    assert main(["stats", str(path), "eq12", "--probes", "500", "--measures", "coverage, crossings"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"coverage", "crossings", "counts"} <= set(out) and not {"spacing", "alignment", "cell_density"} & set(out)
    assert main(["stats", str(path), "eq12", "--measures", "spacing,density"]) == 2
    assert "unknown quality measure(s) 'density'" in capsys.readouterr().err
    assert main(["stats", str(path), "eq12", "--measures", ","]) == 2
    assert "no quality measure given" in capsys.readouterr().err


def test_cli_stats_bad_inputs(tmp_path, capsys):
    assert main(["stats", str(tmp_path / "missing.npz"), "eq12"]) == 2
    assert "missing.npz: no such pseudo-mesh file" in capsys.readouterr().err
    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, something=np.arange(3))
    assert main(["stats", str(wrong), "eq12"]) == 2
    assert "not a pseudo-mesh file (array 'points' is missing)" in capsys.readouterr().err
    text = tmp_path / "text.npz"
    text.write_text("points 1 2 3\n")
    assert main(["stats", str(text), "eq12"]) == 2
    assert "not a pseudo-mesh .npz file" in capsys.readouterr().err
    npy = tmp_path / "array.npy"
    np.save(npy, np.zeros(4))
    assert main(["stats", str(npy), "eq12"]) == 2
    assert "not a pseudo-mesh .npz file" in capsys.readouterr().err
    good = tmp_path / "good.npz"
    pseudomesh(parallel_lines(0, 0.5, (0, 0, 7, 9), 0.1, 0), (0, 0, 7, 9)).save_npz(good)
    assert main(["stats", str(good), "no-such-metric"]) == 2
    assert "unknown source 'no-such-metric'" in capsys.readouterr().err
    bad_offsets = tmp_path / "offsets.npz"
    np.savez(
        bad_offsets,
        points=np.zeros((3, 2)),
        offsets=np.array([0, 5]),
        family=np.zeros(1, np.int8),
        bbox=np.array([0, 0, 1, 1.0]),
    )
    assert main(["stats", str(bad_offsets), "eq12"]) == 2
    assert "offsets" in capsys.readouterr().err


def test_empty_and_degenerate_pseudomeshes():
    field = AnalyticField("eq12")
    empty = PseudoMesh(np.zeros((0, 2)), [0], np.zeros(0, np.int8), field.bbox)
    st = pseudomesh_stats(empty, field, probes=300)
    assert st["counts"]["lines"] == 0 and st["spacing"]["samples"] == 0 and st["spacing"]["median"] is None
    assert st["coverage"]["major"] == 0.0 and st["coverage"]["minor"] == 0.0
    assert st["fragmentation"]["median_line_length"] is None
    json.dumps(st, allow_nan=False)
    # a one-point line and a zero-length segment: no samples, no alignment, length 0
    pm = PseudoMesh(np.array([[1.0, 1.0], [2.0, 2.0], [2.0, 2.0]]), [0, 1, 3], [0, 1], field.bbox)
    st = pseudomesh_stats(pm, field, probes=300)
    assert st["spacing"]["samples"] == 0
    assert st["alignment"]["segments"] == 0 and st["alignment"]["excluded"] == 1
    assert st["fragmentation"]["total_length"] == 0.0


def test_stats_take_only_the_measures_asked_for():
    """``measures`` leaves the other measures out, gives the same numbers for those it takes,
    and names an unknown one."""
    from engine.placement import trace
    from engine.quality import MEASURES

    field = AnalyticField("eq13", size_scale=3.0)
    pm = trace(field)
    full = pseudomesh_stats(pm, field)
    sub = pseudomesh_stats(pm, field, measures=("coverage", "spacing"))
    assert set(MEASURES) <= set(full)
    assert sub["spacing"] == full["spacing"] and sub["coverage"] == full["coverage"]
    assert not {"alignment", "crossings", "cell_density"} & set(sub)
    assert set(sub["timings"]) == {"segments", "spacing", "coverage"}
    assert sub["counts"] == full["counts"] and sub["fragmentation"] == full["fragmentation"]
    only = pseudomesh_stats(pm, field, measures="crossings", details=True)
    assert only["crossings"] == full["crossings"] and "spacing" not in only
    assert set(only["arrays"]) == {"family_crossings_xy"}
    with pytest.raises(ParameterError, match=r"unknown quality measure\(s\) 'density'; measures are: spacing"):
        pseudomesh_stats(pm, field, measures=("spacing", "density"))


def test_coverage_probe_lattice_evaluates_each_point_once():
    """The subdivision's cell densities (largest √det M over each cell's centre and corners) from
    the lattice equal the direct 5-point ones, level after level, while each lattice point is
    evaluated once (a corner is shared by four cells and is its parent's corner, centre or
    edge midpoint; a second round asks for the same points)."""
    from engine.quality import _DensityLattice

    field = AnalyticField("eq13")
    offs = np.array([[0.5, 0.5], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])

    def sqrt_det(xy):
        t = field.metric(xy)
        return np.sqrt(t[:, 0] * t[:, 2] - t[:, 1] ** 2)

    base = 8
    x0, y0, x1, y1 = field.bbox
    i, j = np.meshgrid(np.arange(base), np.arange(base), indexing="xy")
    ij = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.int64)
    size = np.array([(x1 - x0) / base, (y1 - y0) / base])
    corner = np.array([x0, y0]) + ij * size
    evaluated = []

    class Counting:
        def metric(self, xy):
            evaluated.append(len(xy))
            return field.metric(xy)

    lattice = _DensityLattice(Counting(), base, 6)
    asked = 0
    for level in range(4):
        direct = np.max([sqrt_det(corner + o * size) for o in offs], axis=0)
        np.testing.assert_allclose(lattice.cell_density(corner, size, level, ij, offs), direct, rtol=1e-12)
        asked += 5 * len(corner)
        before = sum(evaluated)
        np.testing.assert_allclose(lattice.cell_density(corner, size, level, ij, offs), direct, rtol=1e-12)
        assert sum(evaluated) == before  # the second round evaluates nothing
        split = np.arange(len(corner)) % 3 != 0  # two cells in three
        parent, pij = corner[split], 2 * ij[split]
        size = size / 2.0
        corner = np.concatenate([parent, parent + [size[0], 0.0], parent + [0.0, size[1]], parent + size])
        ij = np.concatenate([pij, pij + [1, 0], pij + [0, 1], pij + [1, 1]])
    assert sum(evaluated) < 0.4 * asked, (sum(evaluated), asked)
