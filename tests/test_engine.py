"""Engine core: eigen-analysis, fields, tensor lines, saturation, determinism (issue 2 §6)."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.eigen import anisotropy, eigen_decompose, eigen_sym2, sizes
from engine.errors import MetricError, ParameterError
from engine.fields import AnalyticField, GridField, P1Field, h1_eq13, h_eq11
from engine.placement import resolve_params, trace
from engine.pseudomesh import PseudoMesh
from engine.stops import STOP_DOMAIN, STOP_REASONS


def grid_mesh(n, x0=0.0, y0=0.0, x1=1.0, y1=1.0):
    xs, ys = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    verts = np.c_[xs.ravel(), ys.ravel()]
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            tris += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return verts, np.array(tris)


def constant_metric(h_major, h_minor, angle_deg):
    """(m11, m12, m22) with size h_major along direction angle, h_minor across it."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    R = np.array([[c, -s], [s, c]])
    M = R @ np.diag([h_major**-2, h_minor**-2]) @ R.T
    return np.array([M[0, 0], M[0, 1], M[1, 1]])


def segment_angles(pm, family):
    """Undirected angles (degrees in [0, 180)) of all segments of one family."""
    out = []
    for i in range(pm.n_lines):
        if pm.family[i] != family:
            continue
        d = np.diff(pm.line(i), axis=0)
        out.append(np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0)
    return np.concatenate(out)


# ------------------------------------------------------------------------------ eigen
def test_eigen_matches_numpy_eigh():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(500, 2, 2))
    M = A @ A.transpose(0, 2, 1) + 1e-3 * np.eye(2)
    rows = np.c_[M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]]
    lam1, lam2, e1 = eigen_decompose(rows)
    w, v = np.linalg.eigh(M)
    np.testing.assert_allclose(lam1, w[:, 1], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(lam2, w[:, 0], rtol=1e-9, atol=1e-9)
    # same direction up to sign
    np.testing.assert_allclose(np.abs(np.sum(e1 * v[:, :, 1], axis=1)), 1.0, atol=1e-9)
    for k in range(20):
        l1, l2, ex, ey = eigen_sym2(*rows[k])
        assert l1 == pytest.approx(w[k, 1], rel=1e-10)
        assert abs(ex * v[k, 0, 1] + ey * v[k, 1, 1]) == pytest.approx(1.0, abs=1e-9)
    s = sizes(rows)
    np.testing.assert_allclose(s[:, 0], w[:, 1] ** -0.5, rtol=1e-9)
    assert np.all(anisotropy(rows) >= 0) and np.all(anisotropy(rows) < 1)


# ------------------------------------------------------------------------------ fields
def test_analytic_sizes_follow_the_paper():
    assert h_eq11(0.0) == pytest.approx(1.0)
    assert h_eq11(2.0) == pytest.approx(0.05)
    assert h_eq11(4.5) == pytest.approx(1.0)
    assert h_eq11(7.0) == pytest.approx(0.2)
    assert h_eq11(9.0) == pytest.approx(1.0)
    assert h1_eq13(3.5) == pytest.approx(1.0)
    assert h1_eq13(5.0) == pytest.approx(0.2)
    m = AnalyticField("eq12", eps=0.01).metric([[1.0, 3.0]])[0]
    h = h_eq11(3.0)
    np.testing.assert_allclose(m, [h**-2, 0.0, h**-2 / 1.01**2])
    m13 = AnalyticField("eq13").metric([[1.0, 3.0]])[0]
    np.testing.assert_allclose(m13, [h1_eq13(1.0) ** -2, 0.0, h_eq11(3.0) ** -2])
    assert np.isnan(AnalyticField("eq13").metric([[8.0, 1.0]])).all()
    np.testing.assert_allclose(AnalyticField("eq13", size_scale=2.0).metric([[1.0, 3.0]])[0], m13 / 4.0)


def test_p1_field_interpolates_and_respects_holes():
    verts, tris = grid_mesh(21)
    centres = verts[tris].mean(axis=1)
    keep = np.hypot(centres[:, 0] - 0.5, centres[:, 1] - 0.5) > 0.2
    tens = np.c_[1.0 + verts[:, 0], 0.1 * verts[:, 1], 2.0 + verts[:, 1]]
    f = P1Field(verts, tris[keep], tens)
    pts = np.array([[0.1, 0.1], [0.5, 0.5], [0.93, 0.27], [1.5, 0.5]])
    m = f.metric(pts)
    np.testing.assert_allclose(m[0], [1.1, 0.01, 2.1], rtol=1e-12)
    np.testing.assert_allclose(m[2], [1.93, 0.027, 2.27], rtol=1e-12)
    assert np.isnan(m[1]).all() and np.isnan(m[3]).all()
    assert f.inside(pts).tolist() == [True, False, True, False]
    # inputs are not modified
    assert tens[0, 0] == 1.0


def test_log_interpolation_differs_from_linear_between_rotated_tensors():
    verts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tens = np.array(
        [constant_metric(0.01, 1.0, 0.0), constant_metric(0.01, 1.0, 90.0), constant_metric(0.01, 1.0, 0.0)]
    )
    lin = P1Field(verts, [[0, 1, 2]], tens).metric([[0.5, 0.0]])[0]
    log = P1Field(verts, [[0, 1, 2]], tens, interpolation="log").metric([[0.5, 0.0]])[0]
    det = lambda m: m[0] * m[2] - m[1] ** 2
    # term-by-term interpolation inflates the determinant (shrinks the ellipse area); log keeps it
    assert det(log) == pytest.approx(det(tens[0]), rel=1e-9)
    assert det(lin) > 10 * det(log)


def test_non_spd_tensors_are_reported_with_count_and_first_vertex():
    verts, tris = grid_mesh(5)
    tens = np.tile([1.0, 0.0, 1.0], (len(verts), 1))
    tens[7] = [1.0, 2.0, 1.0]
    tens[9] = [np.nan, 0.0, 1.0]
    with pytest.raises(MetricError, match=r"2 of 25 .* vertex 7"):
        P1Field(verts, tris, tens)
    g = np.tile([1.0, 0.0, 1.0], (3, 4, 1))
    g[2, 1] = [-1.0, 0.0, 1.0]
    with pytest.raises(MetricError, match=r"grid node \(i, j\) = \(1, 2\)"):
        GridField(g)


# ------------------------------------------------------------------------------ lines
@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_constant_metric_gives_straight_parallel_lines_at_unit_spacing(angle):
    """Every line straight along its eigenvector; the lines of a unit or more on one unit grid.
    Shorter lines may only be the stubs the probes seed in the corner wedges the grid lines
    leave (probe_cover < 1): an end on the domain boundary, between 1/sqrt2 and 1 unit off the
    grid line beside them (test_short_lines_ending_on_the_domain_boundary_can_be_dropped)."""
    verts, tris = grid_mesh(5, 0.0, 0.0, 10.0, 10.0)
    h_major_dir, h_minor_dir = 0.5, 1.0  # size 0.5 along `angle`, 1.0 across it
    tens = np.tile(constant_metric(h_major_dir, h_minor_dir, angle), (len(verts), 1))
    pm = trace(P1Field(verts, tris, tens), separatrices=False)
    # the major eigenvector points along the smallest size, i.e. along `angle`
    maj = segment_angles(pm, 0)
    mino = segment_angles(pm, 1)
    assert np.max(np.abs((maj - angle + 90) % 180 - 90)) < 1e-6
    assert np.max(np.abs((mino - angle - 90 + 90) % 180 - 90)) < 1e-6
    length = pm.line_lengths_metric()
    on_boundary = (pm.stop_reason == STOP_DOMAIN).any(axis=1)
    assert on_boundary[length < 1.0].all()
    for fam, spacing in ((0, h_minor_dir), (1, h_major_dir)):
        # offsets of the lines along their normal, in Euclidean units
        phi = math.radians(angle + (0 if fam == 0 else 90))
        n = np.array([-math.sin(phi), math.cos(phi)])
        offset = np.array([pm.line(i)[0] @ n for i in range(pm.n_lines)])
        grid = np.sort(offset[(pm.family == fam) & (length >= 1.0)])
        gaps = np.diff(grid)
        gaps = gaps[gaps > 1e-9]
        # unit metric spacing = the target size across the line
        assert np.median(gaps) == pytest.approx(spacing, rel=0.05)
        assert np.mean(np.abs(gaps / spacing - 1.0) < 0.05) > 0.9
        # a stub: in band across from the lines of its family it runs alongside for half a unit
        # or more (where it meets one end-on, it stops by proximity, as any line)
        u = np.array([math.cos(phi), math.sin(phi)])
        along = np.array([[(pm.line(k) @ u).min(), (pm.line(k) @ u).max()] for k in range(pm.n_lines)])
        h_along = h_major_dir if fam == 0 else h_minor_dir
        for i in np.flatnonzero((pm.family == fam) & (length < 1.0)):
            overlap = (np.minimum(along[:, 1], along[i, 1]) - np.maximum(along[:, 0], along[i, 0])) / h_along
            beside = (pm.family == fam) & (overlap >= 0.5) & (np.arange(pm.n_lines) != i)
            gap = np.min(np.abs(offset[beside] - offset[i])) / spacing
            assert 1.0 / math.sqrt(2.0) <= gap <= 1.0 + 1e-9, gap


def test_short_lines_ending_on_the_domain_boundary_can_be_dropped():
    """In a constant metric at 30° the corner wedges the grid lines leave are up to one unit
    deep: probes uncovered beyond probe_cover (0.72) seed stubs there, shorter than a unit, with
    an end on the boundary. min_boundary_line_length 1 removes them (the default 0 keeps them:
    at walls such lines cover the first layer); lines of a unit or more that end on the
    boundary stay."""
    verts, tris = grid_mesh(5, 0.0, 0.0, 10.0, 10.0)
    field = P1Field(verts, tris, np.tile(constant_metric(0.5, 1.0, 30.0), (len(verts), 1)))

    def boundary_lengths(pm):
        on_boundary = (pm.stop_reason == STOP_DOMAIN).any(axis=1)
        return pm.line_lengths_metric()[on_boundary]

    kept = trace(field, separatrices=False)
    dropped = trace(field, separatrices=False, min_boundary_line_length=1.0)
    n_stubs = np.sum(boundary_lengths(kept) < 1.0)
    assert n_stubs >= 2  # the corner stubs exist...
    assert boundary_lengths(dropped).min() >= 1.0  # ...and are gone
    assert dropped.n_lines == kept.n_lines - n_stubs
    assert dropped.timings["seeds_rejected"]["too_short"] >= kept.timings["seeds_rejected"]["too_short"] + n_stubs
    assert resolve_params("default")["min_boundary_line_length"] == 0.0


def test_eq12_major_lines_horizontal_minor_vertical():
    pm = trace(AnalyticField("eq12"), separatrices=False)
    maj, mino = segment_angles(pm, 0), segment_angles(pm, 1)
    assert np.percentile(np.abs((maj + 90) % 180 - 90), 99) < 0.5
    assert np.percentile(np.abs(mino - 90), 99) < 0.5
    assert pm.n_lines > 50
    inside = (
        (pm.points[:, 0] >= -1e-9)
        & (pm.points[:, 0] <= 7 + 1e-9)
        & (pm.points[:, 1] >= -1e-9)
        & (pm.points[:, 1] <= 9 + 1e-9)
    )
    assert inside.all()
    assert set(pm.stop_counts()) <= set(STOP_REASONS.values())


def test_proximity_floor_stops_converging_lines_at_once():
    """Lines of a family converge toward y = 0 (direction (1, y/4) normalised): with a long
    proximity tolerance they run on side by side, closer than d_p; ``proximity_floor`` cuts
    every one that comes nearer than the floor back to where it came too close."""
    from engine.quality import pseudomesh_stats

    n = 81
    xs, ys = np.meshgrid(np.linspace(0.0, 16.0, n), np.linspace(-8.0, 8.0, n))
    verts = np.c_[xs.ravel(), ys.ravel()]
    tris = grid_mesh(n)[1]
    th = np.arctan(0.25 * verts[:, 1])
    c, s = np.cos(th), np.sin(th)
    l1, l2 = 0.7**-2, 1.0
    field = P1Field(verts, tris, np.c_[l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])

    def smallest_spacing(**params):
        pm = trace(field, proximity_tolerance=4.0, **params)
        sp = pseudomesh_stats(pm, field, details=True)["arrays"]["spacing"]
        return np.nanmin(sp)

    assert smallest_spacing(proximity_floor=0.0) < 0.45  # the tolerance lets lines come this close
    assert smallest_spacing(proximity_floor=0.5) > 0.5 - 0.025  # the stats' rays, not the tracer's distance


def test_cli_sets_the_proximity_tolerance_and_floor(tmp_path):
    from engine.cli import main

    out = tmp_path / "out.npz"
    assert (
        main(["trace", "eq13", "-o", str(out), "--quiet", "--proximity-tolerance", "2", "--proximity-floor", "0.3"])
        == 0
    )
    params = PseudoMesh.load_npz(str(out)).params
    assert params["proximity_tolerance"] == 2.0 and params["proximity_floor"] == 0.3


def test_a_smaller_probe_cover_probes_the_gaps_a_seed_could_fill():
    """``probe_cover``: probes nearer than it to a line seed nothing. With the paper's lines
    (√2 apart) and the default cover of 1 unit, gaps up to 2 units stay empty; a cover of
    d_accept lets the probes in them seed: more lines, a smaller median spacing, full coverage."""
    from engine.quality import pseudomesh_stats

    f = AnalyticField("eq13")
    wide = trace(f, preset="paper")
    tight = trace(f, preset="paper", probe_cover=1.0 / math.sqrt(2.0))
    assert tight.n_lines > 1.1 * wide.n_lines
    s_wide, s_tight = (pseudomesh_stats(pm, f)["spacing"]["median"] for pm in (wide, tight))
    assert s_tight < s_wide - 0.03
    assert trace(f, preset="paper", probe_cover=1.0).n_lines == wide.n_lines  # the paper preset sets 1
    with pytest.raises(ParameterError, match="probe_cover"):
        trace(f, probe_cover=0.0)


def test_cli_sets_the_probe_cover(tmp_path):
    from engine.cli import main

    out = tmp_path / "out.npz"
    assert main(["trace", "eq13", "-o", str(out), "--quiet", "--probe-cover", "0.72"]) == 0
    assert PseudoMesh.load_npz(str(out)).params["probe_cover"] == 0.72


def test_same_seed_same_output_other_seed_different():
    f = AnalyticField("eq13", size_scale=2.0)
    a = trace(f, seed=3, separatrices=False)
    b = trace(f, seed=3, separatrices=False)
    c = trace(f, seed=4, separatrices=False)
    for key in ("points", "offsets", "family", "stop_reason", "arclength"):
        np.testing.assert_array_equal(a.arrays()[key], b.arrays()[key])
    assert a.points.shape != c.points.shape or not np.array_equal(a.points, c.points)


def test_npz_round_trip(tmp_path):
    pm = trace(AnalyticField("eq13", size_scale=3.0), separatrices=False)
    path = tmp_path / "x.npz"
    pm.save_npz(path)
    back = PseudoMesh.load_npz(path)
    np.testing.assert_array_equal(back.points, pm.points)
    np.testing.assert_array_equal(back.offsets, pm.offsets)
    assert back.family.dtype == np.int8 and back.offsets.dtype == np.int64
    assert back.params["d_p"] == pm.params["d_p"]
    z = np.load(path)
    assert z["points"].dtype == np.float64 and z["points"].shape[1] == 2
    assert z["bbox"].tolist() == [0.0, 0.0, 7.0, 9.0]


def test_progress_and_cancel():
    calls = []
    trace(AnalyticField("eq13", size_scale=2.0), progress=lambda f, m: calls.append(f), separatrices=False)
    assert calls and calls[-1] == 1.0 and all(0.0 <= c <= 1.0 for c in calls)
    from engine.errors import Cancelled

    with pytest.raises(Cancelled):
        trace(AnalyticField("eq13"), cancel=lambda: True, separatrices=False)


def horizontal_metric_gaps(pm, eps=0.01):
    """Metric distances between consecutive full-width horizontal (major) lines of eq12."""
    ys = np.sort([pm.line(i)[0, 1] for i in range(pm.n_lines) if pm.family[i] == 0 and np.ptp(pm.line(i)[:, 0]) > 6.9])
    gaps = []
    for a, b in zip(ys[:-1], ys[1:]):
        t = np.linspace(a, b, 201)
        hy = np.array([h_eq11(v) for v in t]) * (1 + eps)
        gaps.append(np.trapz(1.0 / hy, t))
    return np.array(gaps)


def test_default_spacing_is_unit_and_paper_preset_is_sqrt2():
    f = AnalyticField("eq12")
    default = horizontal_metric_gaps(trace(f, separatrices=False))
    paper_pm = trace(f, preset="paper", separatrices=False)
    paper = horizontal_metric_gaps(paper_pm)
    assert paper_pm.params["d_s"] == pytest.approx(math.sqrt(2))
    assert len(default) > 20 and len(paper) > 15
    assert np.median(default) == pytest.approx(1.0, abs=0.1)
    assert np.median(paper) == pytest.approx(math.sqrt(2), abs=0.15)


@pytest.mark.parametrize(
    "bad, msg",
    [
        (dict(theta_p=95.0), "theta_p"),
        (dict(theta_p=0.0), "theta_p"),
        (dict(d_p=1.2, d_s=1.0), "d_p must be smaller than d_s"),
        (dict(min_anisotropy=1.5), "min_anisotropy"),
        (dict(seed=-1), "seed"),
        (dict(bogus=1), "unknown trace parameter"),
    ],
)
def test_invalid_parameters(bad, msg):
    with pytest.raises(ParameterError, match=msg):
        resolve_params(**bad)


def test_isotropic_metric_gives_an_explanation_not_a_silent_empty_picture():
    # with --isotropic blank (the paper's behaviour; "fill" traces eq11, tests/test_fill.py)
    pm = trace(AnalyticField("eq11"), separatrices=False, isotropic="blank")
    assert pm.n_lines == 0
    assert any("isotropic" in m and "--eps" in m for m in pm.messages)


# ------------------------------------------------------------------------------ robustness
@st.composite
def smooth_spd_fields(draw):
    """Random smooth SPD field on a 9×9 node grid over [0, 4]²: rotations and sizes varying."""
    n = 9
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    xs, ys = np.meshgrid(np.linspace(0, 4, n), np.linspace(0, 4, n))
    k = rng.normal(size=6)
    angle = k[0] * xs + k[1] * ys + k[2]
    h1 = 0.2 * np.exp(0.4 * np.sin(k[3] * xs + ys))
    h2 = h1 * (1.2 + 2.0 * np.abs(np.cos(k[4] * ys + k[5])))
    c, s = np.cos(angle), np.sin(angle)
    l1, l2 = h1**-2, h2**-2
    m11 = l1 * c * c + l2 * s * s
    m12 = (l1 - l2) * c * s
    m22 = l1 * s * s + l2 * c * c
    return GridField(np.stack([m11, m12, m22], axis=-1), origin=(0.0, 0.0), spacing=(0.5, 0.5))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(smooth_spd_fields())
def test_random_smooth_fields_terminate_with_finite_points_inside(field):
    pm = trace(field, max_points=4000, separatrices=False)
    assert pm.n_lines > 0
    assert np.isfinite(pm.points).all()
    assert field.inside(pm.points).all()
    assert np.all(np.diff(pm.offsets) >= 2)


# ------------------------------------------------------------------------------ CLI bad input
def _write_medit(path, verts, tris, tensors):
    """A 2-D Medit .mesh and its .sol with one symmetric-tensor field (m11, m12, m22)."""
    lines = ["MeshVersionFormatted 2", "Dimension 2", "Vertices", str(len(verts))]
    lines += [f"{x:.17g} {y:.17g} 0" for x, y in verts]
    lines += ["Triangles", str(len(tris))] + [f"{a + 1} {b + 1} {c + 1} 0" for a, b, c in tris] + ["End"]
    path.write_text("\n".join(lines) + "\n")
    sol = ["MeshVersionFormatted 2", "Dimension 2", "SolAtVertices", str(len(verts)), "1 3"]
    sol += [" ".join(f"{v:.17g}" for v in t) for t in tensors] + ["End"]
    path.with_suffix(".sol").write_text("\n".join(sol) + "\n")


@pytest.mark.parametrize("case", ["unknown source", "bad parameter", "non-SPD file", "unwritable output"])
def test_cli_trace_bad_input_exits_2_names_the_problem_and_writes_nothing(case, tmp_path, capsys):
    from engine.cli import main

    out = tmp_path / "out.npz"
    argv = ["trace", "eq13", "-o", str(out), "--quiet"]
    expect = None
    if case == "unknown source":
        argv[1], expect = "eq99", "eq99"
    elif case == "bad parameter":
        argv += ["--dp", "1.5", "--ds", "1.0"]
        expect = "d_p must be smaller than d_s"
    elif case == "non-SPD file":
        verts, tris = grid_mesh(4)
        tens = np.tile(constant_metric(0.1, 0.3, 0.0), (len(verts), 1))
        tens[5] = [1.0, 2.0, 1.0]  # indefinite
        tens[9] = [-1.0, 0.0, 1.0]
        _write_medit(tmp_path / "m.mesh", verts, tris, tens)
        argv[1], expect = str(tmp_path / "m.mesh"), "2 of 16 tensors"
    else:
        out = tmp_path / "missing_dir" / "out.npz"
        argv[3], expect = str(out), "missing_dir"
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expect in err, err
    assert not out.exists()
    assert not out.parent.exists() or not list(out.parent.glob("*.npz*"))  # no temporary left either
    if case == "non-SPD file":
        assert "vertex 6" in err and "(1, 2, 1)" in err, (
            err
        )  # the first bad vertex (numbered from 1, as Medit does) and its tensor


def test_close_wedge_trisector_pair_is_seeded_only_with_the_papers_rule():
    """Deviator (a, b) = (x² − 0.01, y)/8 on a trace-4 metric: a wedge/trisector pair at
    (±0.1, 0), 0.4 metric units apart. By default the pair cancels (no separatrix lines);
    cancel_distance=0 (the paper preset's value) seeds both points' separatrices."""
    n = 81
    xs, ys = np.meshgrid(np.linspace(-2, 2, n), np.linspace(-2, 2, n))
    t = 4.0
    a = (xs**2 - 0.01) / 8.0
    b = ys / 8.0
    grid = np.stack([t + a, b, t - a], axis=-1)
    field = GridField(grid, origin=(-2.0, -2.0), spacing=(4.0 / (n - 1), 4.0 / (n - 1)))
    default = trace(field)
    paper_rule = trace(field, cancel_distance=0.0)
    assert len(default.extras["degenerate_points"]) == 2
    assert (default.line_origin == 1).sum() == 0
    assert (paper_rule.line_origin == 1).sum() >= 4  # wedge: 1 or 3 rays, trisector: 3, per family
    assert trace(field, preset="paper").params["cancel_distance"] == 0.0
    with pytest.raises(ParameterError, match="cancel_distance"):
        resolve_params(cancel_distance=-1.0)


def test_a_probe_round_can_stop_at_its_first_far_probe():
    """update_probes(max_far=1), the first probe round: probes are classified in order until
    the first far one; those after it stay unclassified, and a full round classifies them as a
    full round from the start would (coverage only grows)."""
    from engine.placement import PROBE_COVERED, PROBE_UNKNOWN, _param_vector, _Saturation, metric_probes, update_probes

    f = AnalyticField("eq13")
    p = resolve_params("default")
    pm = trace(f, max_probe_rounds=1)  # some lines, so that some probes are covered and some not
    probes = metric_probes(f.data, np.asarray(f.bbox, np.float64), p["probe_spacing"], 1)
    xy, tensors = np.ascontiguousarray(probes[:, :2]), np.ascontiguousarray(probes[:, 3:6])
    sat = _Saturation(f, _param_vector(p))
    sat.push(xy[:1], np.zeros(1, np.int64), np.full(1, 0.5), tensors[:1])
    sat.run_heap(lambda: None)
    assert 0 < sat.n_lines < pm.n_lines
    args = (p["max_step"], math.cos(math.radians(p["parallel_angle"])), p["min_anisotropy"], p["probe_cover"])
    full = np.zeros(len(xy), np.int8)
    n_far = update_probes(sat.stores[0], xy, tensors, 0, full, *args, len(xy))
    assert 1 < n_far < len(xy) and (full == PROBE_COVERED).any()
    first = np.zeros(len(xy), np.int8)
    assert update_probes(sat.stores[0], xy, tensors, 0, first, *args, 1) == 1
    k = int(np.flatnonzero(full == PROBE_UNKNOWN)[0])  # the first far probe
    assert (first[: k + 1] == full[: k + 1]).all() and (first[k + 1 :] == PROBE_UNKNOWN).all()
    assert update_probes(sat.stores[0], xy, tensors, 0, first, *args, len(xy)) == n_far  # the first one again
    assert (first == full).all()


def test_eigenvectors_do_not_depend_on_numpy_loops_or_memory_layout():
    """eigen_decompose uses square roots only: each e1 is the correctly rounded scalar formula,
    bit for bit, whatever the rows' layout (numpy's SIMD arctan2/cos/sin differ from libm in
    the last bit and were chosen by the process's state: the same metric came out 1 ulp apart
    in a cold and a warm process, and so did the whole pseudo-mesh)."""
    rng = np.random.default_rng(5)
    t = rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-3, 3, size=(4000, 1))
    t[:5, 1] = 0.0
    t[5:10, 1] = -0.0
    t[10:15, 2] = t[10:15, 0]  # a = 0
    t[15] = (2.0, 0.0, 2.0)  # isotropic
    l1, l2, e = eigen_decompose(t)

    def scalar(m11, m12, m22):
        a, b = 0.5 * (m11 - m22), m12
        r = math.sqrt(a * a + b * b)
        if not r > 0.0:
            return 1.0, 0.0
        big = math.sqrt((r + abs(a)) / (2.0 * r))
        small = abs(b) / math.sqrt(2.0 * r * (r + abs(a)))
        c, s = (big, small) if a >= 0.0 else (small, big)
        return c, math.copysign(s, b)

    assert np.array_equal(e, np.array([scalar(*row) for row in t]))
    phi = 0.5 * np.arctan2(t[:, 1], 0.5 * (t[:, 0] - t[:, 2]))
    assert np.abs(e - np.stack([np.cos(phi), np.sin(phi)], axis=1)).max() < 1e-15
    for layout in (np.asfortranarray(t), np.repeat(t, 2, axis=0)[::2], np.c_[t, t][:, 3:]):
        assert all(np.array_equal(x, y) for x, y in zip(eigen_decompose(layout), (l1, l2, e)))
    assert tuple(e[15]) == (1.0, 0.0)
    a = 0.5 * (t[:10, 0] - t[:10, 2])  # b = ±0: φ = ±0 (a > 0) or ±π/2 (a < 0), as atan2
    assert np.array_equal(np.abs(e[:10]), np.where((a > 0)[:, None], [1.0, 0.0], [0.0, 1.0]))
    assert np.array_equal(np.signbit(e[:10, 1]), np.signbit(t[:10, 1]))
    # the tracer's kernels take their directions from the same formulas (engine.eigen.major_cos_sin)
    from kernel_entry import family_directions

    from engine.eigen import eigen_sym2

    assert np.array_equal(np.array([eigen_sym2(*row)[2:] for row in t]), e)
    for fam in (0, 1):
        want = e if fam == 0 else np.stack([-e[:, 1], e[:, 0]], axis=1)
        got = family_directions(np.ascontiguousarray(t), fam)
        assert np.array_equal(got[:, :2], want) and np.array_equal(got[:, 2:], want)


@pytest.mark.parametrize("case", ["eq13", "p1", "filled"])
def test_output_anisotropy_and_sizes_are_the_source_metric_at_the_points(case):
    """trace takes the metric at its points from the tracer's items (not located again), except
    at each line's ends (on the boundary an end holds the metric of a step inside) and where
    the field traced is not the source (isotropic regions filled): every point's anisotropy
    and sizes must be those of the source metric there, ends included."""
    from engine.io import grid_triangles, grid_vertices

    if case == "eq13":
        field = AnalyticField("eq13", size_scale=2.0)
    else:
        n = 41
        verts = grid_vertices(n, n, (0.0, 0.0), (1.0 / (n - 1), 1.0 / (n - 1)))
        x, y = verts[:, 0], verts[:, 1]
        if case == "p1":
            ratio = 1.5 + 0.5 * np.cos(3.0 * x + 2.0 * y) ** 2  # anisotropic everywhere
        else:
            ratio = np.where(x < 0.4, 1.0, 1.8)  # isotropic on the left: filled
        l1, l2 = ratio / 0.05**2, np.full(n * n, 1.0 / 0.05**2)
        c, s = np.cos(1.5 * x - y), np.sin(1.5 * x - y)
        tensors = np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])
        field = P1Field(verts, grid_triangles(n, n), tensors)
    pm = trace(field, seed=0)
    assert pm.n_lines > 20
    assert (np.asarray(pm.stop_reason) == 0).any(), "no line ends on the boundary: the test would not see them"
    assert ("cross_singularities" in pm.extras) == (case == "filled")
    m = field.metric(pm.points)
    np.testing.assert_allclose(pm.anisotropy, anisotropy(m), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pm.sizes, sizes(m), rtol=1e-12)
