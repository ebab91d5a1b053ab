"""Isotropic fill (issue 14): cross fields and the lines that follow them where the metric is
isotropic. These tests fail if filling breaks: eq11 traced directly, a disc-shaped isotropic
hole in an anisotropic field (no kink where the lines leave it), an isotropic rotated square
(lines follow the walls), the singularities of an isotropic disc (index theorem)."""

import math

import numpy as np
import pytest

from engine.crossfield import CrossField, cross_field, filled_field
from engine.delaunay import delaunay
from engine.errors import ParameterError
from engine.fields import AnalyticField, GridField, P1Field
from engine.placement import resolve_params, trace
from engine.quality import pseudomesh_stats


def _disc_mesh(radius=5.0, rings=24):
    pts = [(0.0, 0.0)]
    for k in range(1, rings + 1):
        r = radius * k / rings
        n = 6 * k
        a = 2 * np.pi * (np.arange(n) + 0.5 * (k % 2)) / n
        pts += list(zip(r * np.cos(a), r * np.sin(a)))
    pts = np.array(pts)
    # a little deterministic jitter inside: a perfectly symmetric mesh holds the four zeros of
    # u ≈ z⁴ together at the centre (a saddle of the energy), as no real mesh does
    r = np.hypot(pts[:, 0], pts[:, 1])
    pts = pts + np.where(
        (r < 0.98 * radius)[:, None], 0.008 * radius * np.random.default_rng(1).normal(size=pts.shape), 0
    )
    return pts, delaunay(pts)


def _angle_mod(a, period):
    """Angles folded into (−period/2, period/2]."""
    return (a + 0.5 * period) % period - 0.5 * period


def _segments(pm):
    d, mid, fam = [], [], []
    for i in range(pm.n_lines):
        p = pm.points[pm.offsets[i] : pm.offsets[i + 1]]
        d.append(np.diff(p, axis=0))
        mid.append(0.5 * (p[1:] + p[:-1]))
        fam.append(np.full(len(p) - 1, pm.family[i]))
    return np.concatenate(d), np.concatenate(mid), np.concatenate(fam)


def test_option_defaults_and_preset():
    assert resolve_params()["isotropic"] == "fill"
    assert resolve_params("paper")["isotropic"] == "blank"
    assert resolve_params("paper", isotropic="fill")["isotropic"] == "fill"
    with pytest.raises(ParameterError):
        resolve_params(isotropic="maybe")


def test_eq11_spacing_and_coverage():
    field = AnalyticField("eq11")
    pm = trace(field)
    assert pm.n_lines > 100
    st = pseudomesh_stats(pm, field)
    assert 0.95 <= st["spacing"]["median"] <= 1.05
    assert st["spacing"]["share_unit_band"] >= 0.90
    assert st["coverage"]["major"] >= 0.999 and st["coverage"]["minor"] >= 0.999
    assert st["coverage"]["isotropic"]["probes"] == st["coverage"]["probes"]
    blank = trace(field, isotropic="blank")
    assert blank.n_lines == 0


def _disc_hole_field(n=101, side=10.0, r0=2.5, r1=3.5, phi=math.pi / 6, h=0.4):
    """Anisotropic (α up to 0.5, major eigenvector at ``phi``) outside a disc of radius r0 at the
    centre, isotropic inside, α ramping smoothly from 0 at r0 to 0.5 at r1; size h."""
    x = np.linspace(0.0, side, n)
    gx, gy = np.meshgrid(x, x)
    r = np.hypot(gx - side / 2, gy - side / 2)
    s = np.clip((r - r0) / (r1 - r0), 0.0, 1.0)
    alpha = 0.5 * s * s * (3 - 2 * s)
    t = 1.0 / h**2
    a, b = alpha * t * math.cos(2 * phi), alpha * t * math.sin(2 * phi)
    tens = np.stack([t + a, b, t - a], axis=-1)
    return GridField(tens, origin=(0.0, 0.0), spacing=(x[1] - x[0], x[1] - x[0]), name="disc-hole")


def test_disc_hole_lines_meet_without_kink():
    field = _disc_hole_field()
    pm = trace(field)
    blank = trace(field, isotropic="blank")
    d, mid, fam = _segments(pm)
    r = np.hypot(mid[:, 0] - 5, mid[:, 1] - 5)
    ang = np.arctan2(d[:, 1], d[:, 0])
    want = math.radians(30.0) + fam * np.pi / 2
    err = np.degrees(np.abs(_angle_mod(ang - want, np.pi)))
    border = (r > 2.3) & (r < 3.0)
    assert border.sum() > 50
    assert err[border].max() <= 2.0
    # and the hole is filled: lines inside the disc, none in the blank run
    assert (r < 2.0).sum() > 100
    _, mid_b, _ = _segments(blank)
    assert (np.hypot(mid_b[:, 0] - 5, mid_b[:, 1] - 5) < 2.0).sum() == 0
    # no line turns sharply between consecutive segments near the border
    for i in range(pm.n_lines):
        p = pm.points[pm.offsets[i] : pm.offsets[i + 1]]
        q = np.hypot(p[:, 0] - 5, p[:, 1] - 5)
        dd = np.diff(p, axis=0)
        turn = np.degrees(np.abs(_angle_mod(np.diff(np.arctan2(dd[:, 1], dd[:, 0])), 2 * np.pi)))
        near = (q[1:-1] > 2.0) & (q[1:-1] < 3.5)
        assert (turn[near] <= 2.0).all()


def _rotated_square(angle=math.pi / 6, side=8.0, n=41, h=0.5):
    x = np.linspace(0.0, side, n)
    gx, gy = np.meshgrid(x, x)
    p = np.column_stack([gx.ravel(), gy.ravel()])
    c, s = math.cos(angle), math.sin(angle)
    p = p @ np.array([[c, s], [-s, c]])
    from engine.io import grid_triangles

    tens = np.tile([1 / h**2, 0.0, 1 / h**2], (len(p), 1))
    return P1Field(p, grid_triangles(n, n), tens, name="rotated-square")


def test_isotropic_square_lines_follow_the_walls():
    field = _rotated_square()
    cf = cross_field(field)
    assert np.abs(np.degrees(_angle_mod(cf.theta - math.radians(30.0), np.pi / 2))).max() < 0.1
    assert len(cf.singularities()[0]) == 0
    pm = trace(field)
    st = pseudomesh_stats(pm, field)
    assert st["coverage"]["major"] >= 0.99 and st["coverage"]["minor"] >= 0.99
    d, _, _ = _segments(pm)
    err = np.degrees(np.abs(_angle_mod(np.arctan2(d[:, 1], d[:, 0]) - math.radians(30.0), np.pi / 2)))
    assert np.percentile(err, 99) < 0.5


def test_isotropic_disc_has_four_valence3_singularities():
    pts, tris = _disc_mesh()
    tens = np.tile([4.0, 0.0, 4.0], (len(pts), 1))
    cf = CrossField(pts, tris, tens)
    sp, val, _ = cf.singularities()
    assert len(sp) == 4 and (val == 3).all()  # Σ index = 4 × 1/4 = χ(disc)
    assert (np.hypot(sp[:, 0], sp[:, 1]) < 4.0).all() and (np.hypot(sp[:, 0], sp[:, 1]) > 0.5).all()
    # traced: lines everywhere, singularities written beside the degenerate points
    field = P1Field(pts, tris, tens, name="disc")
    pm = trace(field)
    assert pm.extras["cross_singularities"].shape == (4, 2)
    assert (pm.extras["cross_singularity_valence"] == 3).all()
    st = pseudomesh_stats(pm, field)
    assert st["coverage"]["major"] >= 0.97 and st["coverage"]["minor"] >= 0.97


def test_seams_and_singularities_match_the_direct_count():
    """CrossField.seam_edges (triangle sides, no edge list) and singularities (closed-form zero)
    against the direct count over the unique edges and a per-triangle linear solve."""
    pts, tris = _disc_mesh(rings=12)
    tens = np.tile([4.0, 0.0, 4.0], (len(pts), 1))
    cf = CrossField(pts, tris, tens)
    e = np.unique(np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1), axis=0)
    direct = int(((cf.line[e[:, 0]] * cf.line[e[:, 1]]).sum(1) < 0).sum())
    assert direct > 0 and cf.seam_edges() == direct
    sp, _, sel = cf.singularities()
    for p, tri in zip(sp, sel):
        u0, u1, u2 = cf.u[tris[tri]]
        l1, l2 = np.linalg.solve(np.column_stack([u1 - u0, u2 - u0]), -u0)
        v0, v1, v2 = pts[tris[tri]]
        assert np.allclose(p, v0 + l1 * (v1 - v0) + l2 * (v2 - v0), atol=1e-12)


def test_no_isotropic_region_no_change():
    field = AnalyticField("eq13")
    a = trace(field)
    b = trace(field, isotropic="blank")
    assert np.array_equal(a.points, b.points) and "cross_singularities" not in a.extras


def test_filled_metric_keeps_the_size():
    field = _disc_hole_field()
    ff = filled_field(field)
    xy = np.random.default_rng(0).uniform(0, 10, (500, 2))
    m, mf = field.metric(xy), ff.metric(xy)
    assert np.allclose(m[:, 0] + m[:, 2], mf[:, 0] + mf[:, 2])
    far = np.hypot(xy[:, 0] - 5, xy[:, 1] - 5) > 3.6
    assert np.array_equal(m[far], mf[far])


def _noisy_isotropic(alpha=0.0008, n=81, side=8.0, h=0.25, seed=3):
    """Isotropic to within α < τ everywhere, with a smoothed-noise eigenvector direction: the
    angle of a recovered Hessian's nearly isotropic regions, which carries no information."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, side, n)

    def smooth(a):
        for _ in range(4):
            a = 0.25 * (np.roll(a, 1, 0) + np.roll(a, -1, 0) + np.roll(a, 1, 1) + np.roll(a, -1, 1))
        return a

    cx, cy = smooth(rng.normal(size=(n, n))), smooth(rng.normal(size=(n, n)))
    nrm = np.hypot(cx, cy) + 1e-12
    t = 1.0 / h**2
    tens = np.stack([t + alpha * t * cx / nrm, alpha * t * cy / nrm, t - alpha * t * cx / nrm], axis=-1)
    return GridField(tens, origin=(0.0, 0.0), spacing=(x[1], x[1]), name="noisy")


def test_noise_in_nearly_isotropic_directions_makes_no_singularities():
    # the cross field is the smoothest one: the noise of a direction at α ≪ α₁ must not freeze
    # into singularities (a constraint weight κ = 1000 gave 1,238 here)
    field = _noisy_isotropic()
    cf = cross_field(field)
    assert len(cf.singularities()[0]) <= 4
    pm = trace(field)
    st = pseudomesh_stats(pm, field)
    assert st["coverage"]["major"] >= 0.99 and st["coverage"]["minor"] >= 0.99


def _pinned(r=0.6, n=81, side=10.0, h=0.5, phi=math.pi / 4, twist=0.05):
    """Isotropic square (walls at 0°) with an anisotropic disc at the centre whose major
    eigenvector is at φ − twist on its left half and φ + twist on its right half: the cross
    turns by a quarter period there, one way on the left (u = e^{4iθ} through +i) and the other
    way on the right (through −i), which forces one valence-3 and one valence-5 singularity,
    above and below the disc. (With no twist the way it turns is a tie that rounding breaks:
    the count then depends on the solver's start.)"""
    x = np.linspace(0.0, side, n)
    gx, gy = np.meshgrid(x, x)
    alpha = np.where(np.hypot(gx - side / 2, gy - side / 2) < r, 0.5, 0.0)
    ang = phi + twist * np.where(gx < side / 2, -1.0, 1.0)
    t = 1.0 / h**2
    c, s = np.cos(2 * ang), np.sin(2 * ang)
    tens = np.stack([t + alpha * t * c, alpha * t * s, t - alpha * t * c], axis=-1)
    return GridField(tens, origin=(0.0, 0.0), spacing=(x[1], x[1]), name="pinned")


def test_close_singularity_pairs_cancel_and_seed_nothing():
    field = _pinned()
    apart = trace(field, cancel_distance=0.0)
    val = apart.extras["cross_singularity_valence"]
    assert sorted(val.tolist()) == [3, 5]
    assert (apart.extras["cross_singularity_partner"] == -1).all()
    assert (apart.line_origin == 1).sum() == 8  # 3 + 5 separatrices
    # the pair is about 6 metric units apart (above and below the disc): a cancel distance of 8 pairs them
    pm = trace(field, cancel_distance=8.0)
    partner = pm.extras["cross_singularity_partner"]
    assert partner.tolist() == [1, 0]
    assert (pm.line_origin == 1).sum() == 0
    assert any("cancel in pairs" in m for m in pm.messages)
    assert pm.n_lines > 50  # the area is still filled, by the saturation


def test_laplacian_is_the_p1_stiffness_matrix():
    """cotan_laplacian against ∫∇φ_i·∇φ_j assembled densely from the P1 gradients."""
    rng = np.random.default_rng(3)
    pts = rng.random((300, 2)) * [3.0, 1.0]
    tris = delaunay(pts)
    from engine.crossfield import cotan_laplacian

    indptr, indices, data = cotan_laplacian(pts, tris)
    got = np.zeros((len(pts), len(pts)))
    for i in range(len(pts)):
        got[i, indices[indptr[i] : indptr[i + 1]]] = data[indptr[i] : indptr[i + 1]]
    want = np.zeros_like(got)
    for t in tris:
        p = pts[t]
        area2 = (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[2, 0] - p[0, 0]) * (p[1, 1] - p[0, 1])
        # ∇φ_k = rot90(p_{k+2} − p_{k+1}) / (2 area)
        g = np.array([[p[(k + 1) % 3, 1] - p[(k + 2) % 3, 1], p[(k + 2) % 3, 0] - p[(k + 1) % 3, 0]] for k in range(3)])
        want[np.ix_(t, t)] += (g @ g.T) / (2.0 * abs(area2))
    assert np.all(np.diff(indices[indptr[0] : indptr[1]]) > 0)  # columns sorted, no duplicates
    assert np.allclose(got, want, atol=1e-9)


def test_isotropic_rectangle_starts_solved():
    """An isotropic metric on a rectangle: the cross field is the walls' (θ = 0) everywhere, and
    CG starts from it (each unconstrained node takes its nearest constrained node's value), so
    every solve (the linear one and the relaxation steps) takes one iteration; from 0 inside
    the first solve took 212."""
    cf = cross_field(AnalyticField("eq11"))
    assert np.abs(cf.theta).max() < 1e-9
    assert cf.iterations <= 5
