"""Issue 6: 3-D metric fields and tensor surfaces.

The acceptance checks run the general method on spherical metrics (centred, off-centre, and
given only as grid samples) and measure the surfaces geometrically: radial-family surfaces are
spheres about the centre (radius std ≤ 1 % of the mean) one metric unit apart (∫ dr/h_r between
neighbouring complete spheres = 1 ± 0.05), θ-family surfaces cones (polar angle within 1° of
the surface's median) and φ-family surfaces half-planes (azimuth within 1°). Angles are measured
at vertices more than 4 analysis-grid cells from the singular set of the spherical frame (the centre and
the polar axis), where an angle error is the position error divided by a vanishing distance.
"""

import json

import numpy as np
import pytest

from engine.cli import main
from engine.errors import Cancelled, MetricError, ParameterError, SourceError
from engine.fields3d import GridField3D, SizeExpression, SphericalField, eigen3, load_grid3d, sample_grid3d, save_grid3d
from engine.surfaces import cut_away, load_surfaces_npz, tensor_surfaces

RES = 64
DX = 2.0 / (RES - 1)  # analysis-grid spacing on the default box [-1, 1]^3
OFF_CENTRE = (0.2, -0.15, 0.1)
SINGULAR_ZONE = 4 * DX  # angles are measured farther than this from the centre and the polar axis


# ----------------------------------------------------------------------------------------------
# geometric measures
# ----------------------------------------------------------------------------------------------
def _polar(v, c):
    d = v - np.asarray(c)
    r = np.linalg.norm(d, axis=1)
    rho = np.hypot(d[:, 0], d[:, 1])
    return r, rho, np.degrees(np.arctan2(rho, d[:, 2])), np.arctan2(d[:, 1], d[:, 0])


def check_spheres(fam, field, c):
    """Every surface is a sphere about c; complete spheres are one metric unit apart."""
    assert fam.n_surfaces >= 8
    complete = []
    for sid in range(fam.n_surfaces):
        v, _ = fam.surface(sid)
        r = _polar(v, c)[0]
        assert r.std() <= 0.01 * r.mean(), f"surface {sid}: radius {r.mean():.4f} ± {r.std():.4f}"
        if (np.abs(v) < 1.0 - 1e-9).all():  # does not touch the box: a whole sphere
            complete.append(r.mean())
    radii = np.sort(complete)
    assert len(radii) >= 6
    gaps = [field.metric_distance_radial(a, b) for a, b in zip(radii[:-1], radii[1:])]
    np.testing.assert_allclose(gaps, 1.0, atol=0.05)


def check_cones(fam, field, c):
    angles = []
    for sid in range(fam.n_surfaces):
        v, _ = fam.surface(sid)
        r, rho, theta, _ = _polar(v, c)
        far = (r > SINGULAR_ZONE) & (rho > SINGULAR_ZONE)
        if far.sum() < 20:  # a thin cone about the axis: its polar angle is not measurable
            continue
        med = np.median(theta[far])
        assert np.abs(theta[far] - med).max() <= 1.0, f"surface {sid}: polar angle {med:.2f}° not constant"
        angles.append(med)
    angles = np.sort(angles)
    assert len(angles) >= 9
    # neighbouring cones are one metric unit apart: Δθ = h_θ / r = field.h_theta degrees
    np.testing.assert_allclose(np.diff(angles), field.h_theta, atol=0.05 * field.h_theta)


def check_half_planes(fam, field, c):
    azimuths = []
    for sid in range(fam.n_surfaces):
        v, _ = fam.surface(sid)
        _, rho, _, phi = _polar(v, c)
        far = rho > SINGULAR_ZONE
        unit = np.exp(1j * phi[far])
        mean = np.angle(unit.mean())
        dev = np.degrees(np.angle(unit * np.exp(-1j * mean)))
        assert np.abs(dev).max() <= 1.0, f"surface {sid}: azimuth {np.degrees(mean):.2f}° not constant"
        azimuths.append(np.degrees(mean) % 360.0)
    azimuths = np.sort(azimuths)
    assert len(azimuths) == round(360.0 / field.h_phi)
    gaps = np.diff(np.concatenate([azimuths, [azimuths[0] + 360.0]]))
    np.testing.assert_allclose(gaps, field.h_phi, atol=0.05 * field.h_phi)


@pytest.fixture(scope="module")
def centred():
    field = SphericalField()
    return field, tensor_surfaces(field, resolution=RES)


@pytest.fixture(scope="module")
def off_centre_grid():
    """The off-centre spherical metric known only as samples on a 57³ grid (trilinear)."""
    field = SphericalField(center=OFF_CENTRE)
    return field, tensor_surfaces(sample_grid3d(field, (57, 57, 57)), resolution=RES)


# ----------------------------------------------------------------------------------------------
# acceptance: spherical metrics
# ----------------------------------------------------------------------------------------------
def test_families_are_numbered_by_size(centred):
    field, result = centred
    assert [f.family for f in result.families] == [0, 1, 2]
    from engine.fields3d import grid_nodes

    nodes = grid_nodes(field.bbox, (RES, RES, RES)).reshape(-1, 3)
    want = np.median(field.sizes(nodes), axis=0)  # (h_r, h_θ, h_φ): radial sizes are the smallest
    got = [f.stats["size_median"] for f in result.families]
    np.testing.assert_allclose(got, want, rtol=0.01)


def test_centred_radial_family_is_spheres_one_unit_apart(centred):
    field, result = centred
    check_spheres(result.family(0), field, field.center)


def test_centred_theta_family_is_cones(centred):
    field, result = centred
    check_cones(result.family(1), field, field.center)


def test_centred_phi_family_is_half_planes(centred):
    field, result = centred
    check_half_planes(result.family(2), field, field.center)


def test_integrable_field_reports_small_measures(centred):
    _, result = centred
    for f in result.families:
        assert f.stats["twist"]["median"] < 1e-3
        assert f.stats["curl"]["median"] < 1e-2
        assert f.stats["fit_relative"] < 0.05


def test_off_centre_analytic():
    field = SphericalField(center=OFF_CENTRE)
    result = tensor_surfaces(field, resolution=RES)
    check_spheres(result.family(0), field, field.center)
    check_cones(result.family(1), field, field.center)
    check_half_planes(result.family(2), field, field.center)


def test_off_centre_grid_samples_spheres(off_centre_grid):
    field, result = off_centre_grid
    check_spheres(result.family(0), field, field.center)


def test_off_centre_grid_samples_cones(off_centre_grid):
    field, result = off_centre_grid
    check_cones(result.family(1), field, field.center)


def test_off_centre_grid_samples_half_planes(off_centre_grid):
    field, result = off_centre_grid
    check_half_planes(result.family(2), field, field.center)


def test_normals_follow_the_family_direction(centred):
    """Faces are oriented with their normal along +e_k: spheres all face the same way."""
    field, result = centred
    f = result.family(0)
    tri = f.verts[f.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    radial = tri.mean(axis=1) - field.center
    s = np.sign(np.einsum("ij,ij->i", n, radial))
    assert abs(s.mean()) > 0.999


# ----------------------------------------------------------------------------------------------
# non-integrable fields: an approximation and a measure of how far
# ----------------------------------------------------------------------------------------------
def twisted_grid(k=2.0, n=33):
    """Frame rotating about z with angle k·z: e1 = (cos kz, sin kz, 0), e3 = z.

    The planes orthogonal to e1 twist (n·∇×n = −k: no surfaces); those orthogonal to e3 are the
    planes z = const (integrable).
    """
    x = np.linspace(-1, 1, n)
    zz, yy, xx = np.meshgrid(x, x, x, indexing="ij")
    a = k * zz
    e1 = np.stack([np.cos(a), np.sin(a), 0 * a], -1)
    e2 = np.stack([-np.sin(a), np.cos(a), 0 * a], -1)
    e3 = np.stack([0 * a, 0 * a, 1 + 0 * a], -1)
    h = (0.2, 0.3, 0.4)
    m = sum(np.einsum("...i,...j->...ij", e, e) / hk**2 for e, hk in zip((e1, e2, e3), h))
    rows = np.stack([m[..., 0, 0], m[..., 0, 1], m[..., 0, 2], m[..., 1, 1], m[..., 1, 2], m[..., 2, 2]], -1)
    return GridField3D(rows, origin=(-1, -1, -1), spacing=(x[1] - x[0],) * 3, name="twisted"), h


def test_twisted_field_measures_its_twist():
    k = 2.0
    grid, h = twisted_grid(k)
    result = tensor_surfaces(grid, resolution=33)
    f0, f2 = result.family(0), result.family(2)
    # |n·∇×n|·h = k·h for e1; zero for e3
    assert f0.stats["twist"]["median"] == pytest.approx(k * h[0], rel=0.05)
    assert f2.stats["twist"]["median"] < 1e-6
    # the integrable family still gives planes z = const, h3 apart
    zs = np.sort([f2.surface(s)[0][:, 2].mean() for s in range(f2.n_surfaces)])
    for s in range(f2.n_surfaces):
        assert f2.surface(s)[0][:, 2].std() < 0.01
    np.testing.assert_allclose(np.diff(zs), h[2], rtol=0.05)
    # and the twisted family still gives an approximation: surfaces exist, but fit worse
    assert f0.n_surfaces > 0
    assert f0.stats["fit_relative"] > 10 * f2.stats["fit_relative"]


# ----------------------------------------------------------------------------------------------
# determinism, parameters, cancel, cut-away
# ----------------------------------------------------------------------------------------------
def test_same_seed_same_output():
    field = SphericalField(center=(0.1, 0.0, 0.0))
    a = tensor_surfaces(field, resolution=24, families=(1,), seed=3).family(1)
    b = tensor_surfaces(field, resolution=24, families=(1,), seed=3).family(1)
    np.testing.assert_array_equal(a.verts, b.verts)
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.surface_id, b.surface_id)


def test_threads_do_not_change_the_result():
    field = SphericalField(center=(0.0, 0.1, 0.0))
    one = tensor_surfaces(field, resolution=20, workers=1)
    three = tensor_surfaces(field, resolution=20, workers=3)
    for a, b in zip(one.families, three.families):
        assert a.family == b.family
        np.testing.assert_array_equal(a.verts, b.verts)
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_array_equal(a.surface_id, b.surface_id)


def test_bad_parameters():
    field = SphericalField()
    with pytest.raises(ParameterError, match="families"):
        tensor_surfaces(field, resolution=16, families=(0, 3))
    with pytest.raises(ParameterError, match="resolution"):
        tensor_surfaces(field, resolution=2)
    with pytest.raises(ParameterError, match="max_edge_advance"):
        tensor_surfaces(field, resolution=16, max_edge_advance=0.7)


def test_cancel_and_progress():
    seen = []
    with pytest.raises(Cancelled):
        tensor_surfaces(
            SphericalField(), resolution=16, progress=lambda f, m: seen.append(f), cancel=lambda: len(seen) >= 2
        )
    assert seen == sorted(seen) and len(seen) == 2


def _area(v, f):
    tri = v[f]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()


def test_cut_away_octant_and_half():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1], [2, 1, 1], [1, 2, 1]], float) - 0.2
    f = np.array([[0, 1, 2], [3, 4, 5]])
    sid = np.array([0, 1], np.int32)
    v2, f2, s2 = cut_away(v, f, sid, "octant", (0, 0, 0))  # triangle 1 lies in the + + + octant
    assert set(s2.tolist()) == {0} and _area(v2, f2) == pytest.approx(0.5)
    v3, f3, s3 = cut_away(v, f, sid, "octant", (0, 0, 0), signs=(-1, -1, -1))  # a 0.2² corner of 0
    assert set(s3.tolist()) == {0, 1} and _area(v3, f3) == pytest.approx(1.0 - 0.2**2)
    v4, f4, s4 = cut_away(v, f, sid, "half", (0.5, 0, 0), axis="x", signs=(-1, 1, 1))  # x < 0.5 goes
    assert (v4[f4][..., 0] >= 0.5 - 1e-12).all() and set(s4.tolist()) == {0, 1}
    assert _area(v4, f4) == pytest.approx(0.5 * 0.3**2 + 0.5)
    with pytest.raises(ParameterError):
        cut_away(v, f, sid, "wedge")


# ----------------------------------------------------------------------------------------------
# fields3d
# ----------------------------------------------------------------------------------------------
def test_spherical_field_eigen_structure():
    field = SphericalField(center=(0.3, 0.1, -0.2), hr="0.1+0.05*r", h_theta=10, h_phi=20)
    p = np.random.default_rng(1).uniform(-1, 1, (200, 3))
    lam, vec = eigen3(field.metric(p))
    np.testing.assert_allclose(np.sort(lam**-0.5, axis=1), np.sort(field.sizes(p), axis=1), rtol=1e-10)
    r, frame = field.spherical_frame(p)
    np.testing.assert_allclose(field.sizes(p)[:, 0], 0.1 + 0.05 * r)
    # e_r is the eigenvector of h_r
    m = field.metric(p)
    er = frame[:, :, 0]
    from engine.fields3d import rows_to_matrices

    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", rows_to_matrices(m), er), er / (0.1 + 0.05 * r[:, None]) ** 2, rtol=1e-9
    )
    assert np.isnan(field.metric([[5.0, 0, 0]])).all()
    np.testing.assert_allclose(field.with_size_scale(2.0).metric(p), m / 4.0)


def test_size_expression_is_safe_and_checked():
    assert SizeExpression("max(0.1, 0.2*r)")(np.array([0.0, 1.0])).tolist() == [0.1, 0.2]
    for bad, what in (
        ("__import__('os')", "not allowed|unknown|only"),
        ("x+1", "unknown name"),
        ("r.real", "not allowed"),
        ("1 +", "not an expression"),
    ):
        with pytest.raises(ParameterError, match=what):
            SizeExpression(bad)
    with pytest.raises(ParameterError, match="positive"):
        SphericalField(hr="0.1-0.2*r")


def test_grid_field_trilinear_is_exact_on_affine_tensors():
    x = np.linspace(0, 1, 5)
    zz, yy, xx = np.meshgrid(np.linspace(0, 2, 4), np.linspace(0, 1, 6), x, indexing="ij")
    rows = np.stack([2 + xx, 0.1 * yy, 0 * xx, 3 + zz, 0.2 * xx, 4 + yy], -1)
    g = GridField3D(rows, origin=(0, 0, 0), spacing=(0.25, 0.2, 2 / 3))
    p = np.random.default_rng(2).uniform([0, 0, 0], [1, 1, 2], (50, 3))
    want = np.stack([2 + p[:, 0], 0.1 * p[:, 1], 0 * p[:, 0], 3 + p[:, 2], 0.2 * p[:, 0], 4 + p[:, 1]], 1)
    np.testing.assert_allclose(g.metric(p), want, rtol=1e-12)
    # log interpolation reproduces a constant tensor and stays SPD between different ones
    glog = GridField3D(rows, origin=(0, 0, 0), spacing=(0.25, 0.2, 2 / 3), interpolation="log")
    np.testing.assert_allclose(glog.metric([[0, 0, 0]]), rows[:1, :1, :1].reshape(1, 6), rtol=1e-10)
    assert (
        np.linalg.eigvalsh(__import__("engine.fields3d", fromlist=["x"]).rows_to_matrices(glog.metric(p))) > 0
    ).all()


def test_grid_file_round_trip(tmp_path):
    g = sample_grid3d(SphericalField(center=(0.1, 0.2, 0.3)), (9, 8, 7))
    path = tmp_path / "g.npz"
    save_grid3d(path, g)
    back = load_grid3d(path)
    assert back.shape == (7, 8, 9)
    np.testing.assert_allclose(back.tensors, g.tensors)
    np.testing.assert_allclose(back.bbox, g.bbox)


def test_grid_file_errors_name_the_problem(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, tensors=np.zeros((2, 2, 2, 6)), origin=np.zeros(3))
    with pytest.raises(SourceError, match="missing array 'spacing'"):
        load_grid3d(path)
    rows = np.tile([1.0, 0, 0, 1, 0, 1], (2, 3, 4, 1))
    rows[1, 2, 3] = [1, 2, 0, 1, 0, 1]  # indefinite
    np.savez(path, tensors=rows, origin=np.zeros(3), spacing=np.ones(3))
    with pytest.raises(MetricError, match=r"bad.npz.*node \(i=3, j=2, k=1\).*not positive-definite"):
        load_grid3d(path)
    np.savez(path, tensors=np.ones((2, 2, 6)), origin=np.zeros(3), spacing=np.ones(3))
    with pytest.raises(SourceError, match=r"shape \(nz, ny, nx, 6\)"):
        load_grid3d(path)
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(SourceError, match=r"junk\.npz: not a 3-D grid \.npz file \(not a zip archive\)"):
        load_grid3d(tmp_path / "junk.npz")


# ----------------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------------
def test_cli_writes_documented_arrays(tmp_path, capsys):
    out = tmp_path / "s.npz"
    grid = tmp_path / "grid.npz"
    rc = main(
        [
            "surfaces",
            "spherical",
            "--center",
            "0.1",
            "0",
            "0",
            "--resolution",
            "24",
            "-o",
            str(out),
            "--cut",
            "octant",
            "--save-grid",
            str(grid),
        ]
    )
    assert rc == 0
    assert "family 2:" in capsys.readouterr().out
    with np.load(out) as z:
        for k in range(3):
            assert z[f"verts_{k}"].dtype == np.float64 and z[f"verts_{k}"].shape[1] == 3
            assert z[f"faces_{k}"].dtype == np.int64 and z[f"faces_{k}"].shape[1] == 3
            assert z[f"surface_id_{k}"].dtype == np.int32 and len(z[f"surface_id_{k}"]) == len(z[f"faces_{k}"])
            assert z[f"faces_{k}"].max() < len(z[f"verts_{k}"])
            centroids = z[f"verts_{k}"][z[f"faces_{k}"]].mean(axis=1)
            assert not (centroids - (0.1, 0, 0) > 0).all(axis=1).any()  # the + + + octant about the centre is cut
        stats = json.loads(str(z["stats"]))
        assert set(stats) == {"0", "1", "2"} and "twist" in stats["0"]
    # the saved grid is itself a valid SOURCE
    out2 = tmp_path / "s2.npz"
    assert main(["surfaces", str(grid), "--resolution", "24", "--families", "0", "-o", str(out2)]) == 0
    assert load_surfaces_npz(out2).family(0).n_surfaces > 3


def test_cli_errors_exit_2_without_output(tmp_path, capsys):
    out = tmp_path / "s.npz"
    assert main(["surfaces", "spherical", "--hr", "0.1+q", "-o", str(out)]) == 2
    assert "unknown name 'q'" in capsys.readouterr().err
    assert main(["surfaces", str(tmp_path / "none.npz"), "-o", str(out)]) == 2
    assert "unknown 3-D source" in capsys.readouterr().err
    assert main(["surfaces", "spherical", "--resolution", "16", "-o", str(tmp_path / "s.vtk")]) == 2
    assert not out.exists()


def test_cut_away_splits_triangles_exactly():
    """A unit square (two triangles) cut at x = 0.3: the kept part is exactly x <= 0.3."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    v2, f2, s2 = cut_away(v, f, np.array([4, 5], np.int32), "half", (0.3, 0, 0), axis="x")
    tri = v2[f2]
    assert tri[..., 0].max() == pytest.approx(0.3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert area.sum() == pytest.approx(0.3)
    assert (np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2] > 0).all()  # orientation kept
    assert set(s2.tolist()) == {4, 5}
    # the octant about the centre of a cube face: a quarter of the square's area goes
    v3, f3, _ = cut_away(v, f, np.array([0, 0], np.int32), "octant", (0.5, 0.5, -1.0))
    tri = v3[f3]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert area.sum() == pytest.approx(0.75)
    # shared cut vertices: the remaining mesh stays connected
    from engine.surfaces import surface_components

    assert surface_components(len(v3), f3)[1].tolist() == [len(f3)]


def test_eigen3_agrees_with_lapack():
    rng = np.random.default_rng(5)
    q, _ = np.linalg.qr(rng.normal(size=(500, 3, 3)))
    lam = np.exp(rng.uniform(-8, 8, (500, 3)))
    lam[:50, 1] = lam[:50, 0]  # repeated eigenvalues
    from engine.fields3d import frame_to_rows, rows_to_matrices

    rows = frame_to_rows(lam**-0.5, q)
    rows[7] = np.nan
    got_lam, got_vec = eigen3(rows)
    want = np.linalg.eigh(rows_to_matrices(np.nan_to_num(rows)))[0][:, ::-1]
    ok = np.arange(500) != 7
    scale = want[ok].max(axis=1, keepdims=True)
    assert (np.abs(got_lam[ok] - want[ok]) <= 1e-12 * scale + 1e-10 * np.abs(want[ok])).all()
    assert np.isnan(got_lam[7]).all() and np.isnan(got_vec[7]).all()
    m = rows_to_matrices(rows[ok])
    # M v = λ v and V orthonormal
    mv = np.einsum("nij,njk->nik", m, got_vec[ok])
    assert (np.abs(mv - got_vec[ok] * got_lam[ok][:, None, :]) <= 1e-12 * scale[:, :, None]).all()
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", got_vec[ok], got_vec[ok]), np.broadcast_to(np.eye(3), (499, 3, 3)), atol=1e-12
    )
    assert (np.diff(got_lam[ok], axis=1) <= 0).all()


def test_grid_with_nodes_outside_the_domain():
    """All-NaN nodes mark a hole (here the ball r < 0.35): surfaces stay out of it."""
    field = SphericalField()
    grid = sample_grid3d(field, (33, 33, 33))
    tens = np.array(grid.tensors)
    r = np.linalg.norm(grid.node_positions(), axis=-1)
    tens[r < 0.35] = np.nan
    holed = GridField3D(tens, grid.origin, grid.spacing, name="holed")
    assert not holed.inside([[0.0, 0.0, 0.0]])[0] and holed.inside([[0.8, 0.0, 0.1]])[0]
    result = tensor_surfaces(holed, resolution=33)
    dx = 2.0 / 32
    for f in result.families:
        assert f.n_surfaces > 3
        assert np.linalg.norm(f.verts, axis=1).min() > 0.35 - 2 * dx
    f0 = result.family(0)
    for sid in range(f0.n_surfaces):
        rr = np.linalg.norm(f0.surface(sid)[0], axis=1)
        assert rr.std() <= 0.01 * rr.mean()
    bad = tens.copy()
    bad[3, 4, 5, 2] = np.nan  # a partly NaN tensor is an error, not a hole
    with pytest.raises(MetricError, match=r"node \(i=5, j=4, k=3\).*not finite"):
        GridField3D(bad, grid.origin, grid.spacing)


def cylindrical_grid(n=49):
    """A cylindrical metric about the z axis known only as grid samples: h_ρ = 0.1 + 0.05ρ,
    h_φ = 30°·ρ, h_z = 0.3. Its surfaces are cylinders, half-planes and planes z = const — the
    same method, with nothing spherical about it."""
    from engine.fields3d import frame_to_rows, grid_nodes

    p = grid_nodes(DEFAULT_BOX3, (n, n, n)).reshape(-1, 3)
    x, y = p[:, 0], p[:, 1]
    rho = np.hypot(x, y)
    on_axis = rho == 0
    rs = np.where(on_axis, 1.0, rho)
    cx, cy = np.where(on_axis, 1.0, x / rs), np.where(on_axis, 0.0, y / rs)
    frame = np.stack(
        [np.stack([cx, cy, 0 * x], 1), np.stack([-cy, cx, 0 * x], 1), np.tile([0, 0, 1.0], (len(p), 1))], 2
    )
    sizes = np.stack([0.1 + 0.05 * rho, np.radians(30) * np.maximum(rho, 0.05), np.full(len(p), 0.3)], 1)
    rows = frame_to_rows(sizes, frame).reshape(n, n, n, 6)
    return GridField3D(rows, (-1, -1, -1), (2 / (n - 1),) * 3, name="cylindrical")


DEFAULT_BOX3 = (-1, -1, -1, 1, 1, 1)


def test_cylindrical_metric_gives_cylinders_planes_and_half_planes():
    n = 49
    dx = 2 / (n - 1)
    result = tensor_surfaces(cylindrical_grid(n), resolution=n)
    cyl, planes, half = result.family(0), result.family(1), result.family(2)
    radii = []
    for sid in range(cyl.n_surfaces):
        v, _ = cyl.surface(sid)
        rho = np.hypot(v[:, 0], v[:, 1])
        assert rho.std() <= 0.01 * rho.mean()
        if rho.max() < 1 - 1e-9 and np.ptp(np.arctan2(v[:, 1], v[:, 0])) > 6.0:  # a whole cylinder
            radii.append(rho.mean())
    radii = np.sort(radii)
    assert len(radii) >= 5
    gaps = [np.log((0.1 + 0.05 * b) / (0.1 + 0.05 * a)) / 0.05 for a, b in zip(radii[:-1], radii[1:])]  # ∫ dρ/h_ρ
    np.testing.assert_allclose(gaps, 1.0, atol=0.05)
    zs = np.sort([planes.surface(s)[0][:, 2].mean() for s in range(planes.n_surfaces)])
    assert max(planes.surface(s)[0][:, 2].std() for s in range(planes.n_surfaces)) < 1e-3
    np.testing.assert_allclose(np.diff(zs), 0.3, rtol=0.02)
    az = []
    for sid in range(half.n_surfaces):
        v, _ = half.surface(sid)
        far = np.hypot(v[:, 0], v[:, 1]) > 4 * dx
        unit = np.exp(1j * np.arctan2(v[far, 1], v[far, 0]))
        mean = np.angle(unit.mean())
        assert np.abs(np.degrees(np.angle(unit * np.exp(-1j * mean)))).max() <= 1.0
        az.append(np.degrees(mean) % 360)
    az = np.sort(az)
    assert len(az) == 12
    np.testing.assert_allclose(np.diff(np.concatenate([az, [az[0] + 360]])), 30.0, atol=1.5)
