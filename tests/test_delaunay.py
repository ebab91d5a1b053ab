"""engine.delaunay: a valid Delaunay triangulation of the convex hull, on random and degenerate
(cocircular, collinear, hull-edge) point sets; compared with scipy (a test-only dependency)."""

from fractions import Fraction

import numpy as np
import pytest

from engine.delaunay import DelaunayError, delaunay, hilbert_order, incircle_many, orient_many


# ----------------------------------------------------------------------------------------------
# checks
# ----------------------------------------------------------------------------------------------
def hull_area(p):
    """Area of the convex hull of (n, 2) points (monotone chain), about the first point."""
    pts = sorted(map(tuple, p - p[0]))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    h = np.array(lower[:-1] + upper[:-1])
    return 0.5 * abs(np.dot(h[:, 0], np.roll(h[:, 1], -1)) - np.dot(h[:, 1], np.roll(h[:, 0], -1)))


def edge_uses(t):
    """{(a, b) directed edge: triangle index}; asserts no directed edge is used twice."""
    uses = {}
    for k, (a, b, c) in enumerate(t.tolist()):
        for e in ((a, b), (b, c), (c, a)):
            assert e not in uses, f"directed edge {e} used twice (overlap or flipped triangle)"
            uses[e] = k
    return uses


def check_triangulation(p, t):
    """t is a Delaunay triangulation of the convex hull of p (exact predicates)."""
    n = len(p)
    assert t.dtype == np.int64 and t.shape[1] == 3 and t.min() >= 0 and t.max() < n
    # counter-clockwise, positive area (exact sign)
    assert (orient_many(p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]) > 0).all()
    uses = edge_uses(t)
    boundary = [e for e in uses if (e[1], e[0]) not in uses]
    # boundary edges form one closed cycle through every boundary vertex once
    nxt = dict(boundary)
    assert len(nxt) == len(boundary)
    start = boundary[0][0]
    v, steps = nxt[start], 1
    while v != start:
        v, steps = nxt[v], steps + 1
        assert steps <= len(boundary)
    assert steps == len(boundary)
    # the union is the convex hull: same area, every point is a vertex, Euler's count
    q = p - p[0]
    e1, e2 = q[t[:, 1]] - q[t[:, 0]], q[t[:, 2]] - q[t[:, 0]]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert area == pytest.approx(hull_area(p), rel=1e-12)
    assert len(np.unique(t)) == n
    assert len(t) == 2 * n - 2 - len(boundary)
    # the boundary is convex (no reflex turn), so no hull edge is missing
    b = np.array(boundary)
    after = np.array([nxt[v] for v in b[:, 1]])
    assert (orient_many(p[b[:, 0]], p[b[:, 1]], p[after]) >= 0).all()
    # locally Delaunay across every interior edge (hence globally): the opposite vertex is not
    # strictly inside the circumcircle
    tri, opp = [], []
    for (a, b_), k in uses.items():
        if a < b_ and (b_, a) in uses:
            tri.append(k)
            other = t[uses[(b_, a)]]
            opp.append(int(other[(list(other).index(a) + 1) % 3]))
    tri, opp = np.array(tri), np.array(opp)
    if len(tri):
        assert (incircle_many(p[t[tri, 0]], p[t[tri, 1]], p[t[tri, 2]], p[opp]) <= 0).all()


def empty_circumcircles(p, t, rtol=1e-9):
    """Brute force (float64): no point strictly inside any circumcircle, up to rtol."""
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
    sa, sb, sc = (a * a).sum(1), (b * b).sum(1), (c * c).sum(1)
    ux = (sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1])) / d
    uy = (sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])) / d
    centre = np.stack([ux, uy], 1)
    r2 = ((a - centre) ** 2).sum(1)
    dist2 = ((p[None, :, :] - centre[:, None, :]) ** 2).sum(-1)
    return bool((dist2 >= r2[:, None] * (1 - rtol)).all())


# ----------------------------------------------------------------------------------------------
# point sets
# ----------------------------------------------------------------------------------------------
def grid(nx, ny, dx=0.1, dy=0.1, angle=0.0, origin=(0.0, 0.0)):
    x, y = np.meshgrid(np.arange(nx) * dx, np.arange(ny) * dy)
    p = np.stack([x.ravel(), y.ravel()], 1)
    c, s = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, s], [-s, c]]) + np.asarray(origin)


def circle(n, centre=True):
    a = 2 * np.pi * np.arange(n) / n
    p = np.stack([np.cos(a), np.sin(a)], 1)
    return np.vstack([p, [[0.0, 0.0]]]) if centre else p


def square_border(k):
    """Many points on each side of the unit square (hull edges with collinear points) + inside."""
    s = np.linspace(0, 1, k + 1)[:-1]
    border = np.concatenate(
        [
            np.stack([s, 0 * s], 1),
            np.stack([1 + 0 * s, s], 1),
            np.stack([1 - s, 1 + 0 * s], 1),
            np.stack([0 * s, 1 - s], 1),
        ]
    )
    inside = np.random.default_rng(k).random((3 * k, 2)) * 0.8 + 0.1
    return np.vstack([border, inside])


def triangular_lattice(n):
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    return np.stack([(i + 0.5 * (j % 2)).ravel(), (j * np.sqrt(3) / 2).ravel()], 1)


CASES = {
    "random": lambda: np.random.default_rng(0).random((2000, 2)),
    "random-clustered": lambda: np.random.default_rng(1).normal(size=(1500, 2)) ** 3,
    "grid-0.1": lambda: grid(37, 23),
    "grid-integer": lambda: grid(30, 30, 1.0, 1.0),
    "grid-rotated-offset": lambda: grid(25, 31, 0.3, 0.7, angle=0.3, origin=(1e5, -3e4)),
    "grid-one-row-thick": lambda: grid(50, 2),
    "circle+centre": lambda: circle(64),
    "circle": lambda: circle(100, centre=False),
    "square-border": lambda: square_border(40),
    "triangular-lattice": lambda: triangular_lattice(20),
    "near-collinear": lambda: np.stack([np.linspace(0, 1, 200), 1e-9 * np.linspace(0, 1, 200) ** 2], 1),
    "line+one": lambda: np.vstack([np.stack([np.linspace(0, 1, 30), np.zeros(30)], 1), [[0.3, 0.2]]]),
    "three": lambda: np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_valid_delaunay_triangulation(name):
    p = np.unique(CASES[name](), axis=0)
    t = delaunay(p)
    check_triangulation(p, t)


@pytest.mark.parametrize("seed", range(4))
def test_random_points_empty_circumcircles_and_scipy(seed):
    spatial = pytest.importorskip("scipy.spatial")
    p = np.random.default_rng(10 + seed).random((400, 2)) * [3.0, 0.5]
    t = delaunay(p)
    assert empty_circumcircles(p, t)
    ref = spatial.Delaunay(p).simplices
    h = len(spatial.ConvexHull(p).vertices)
    assert len(t) == len(ref) == 2 * len(p) - 2 - h
    # general position: the Delaunay triangulation is unique, so the same triangles
    assert set(map(tuple, np.sort(t, 1))) == set(map(tuple, np.sort(ref, 1)))


def test_large_random_set_matches_scipy():
    spatial = pytest.importorskip("scipy.spatial")
    p = np.random.default_rng(42).random((100_000, 2))
    t = delaunay(p)
    ref = spatial.Delaunay(p).simplices
    assert len(t) == len(ref)
    assert (
        np.sort(np.sort(t, 1).view("i8,i8,i8"), axis=0)
        == np.sort(np.sort(ref, 1).astype(np.int64).view("i8,i8,i8"), axis=0)
    ).all()


def test_grids_give_empty_circumcircles():
    for p in (grid(20, 15), grid(12, 12, 1.0, 1.0), triangular_lattice(12)):
        assert empty_circumcircles(p, delaunay(p), rtol=1e-9)


def test_deterministic_and_independent_of_input_order_in_general_position():
    p = np.random.default_rng(3).random((3000, 2))
    t1, t2 = delaunay(p), delaunay(p)
    np.testing.assert_array_equal(t1, t2)
    perm = np.random.default_rng(4).permutation(len(p))
    t3 = perm[delaunay(p[perm])]  # back to the original numbering
    assert set(map(tuple, np.sort(t3, 1))) == set(map(tuple, np.sort(t1, 1)))


def test_grid_is_deterministic():
    p = grid(40, 40)
    np.testing.assert_array_equal(delaunay(p), delaunay(p.copy()))


def test_rows_start_at_their_smallest_index_and_are_sorted():
    t = delaunay(np.random.default_rng(5).random((300, 2)))
    assert (t[:, 0] < t[:, 1]).all() and (t[:, 0] < t[:, 2]).all()
    assert (np.lexsort((t[:, 2], t[:, 1], t[:, 0])) == np.arange(len(t))).all()


@pytest.mark.parametrize(
    "points",
    [
        np.array([[0.0, 0.0], [1.0, 1.0]]),
        np.stack([np.linspace(0, 1, 50), 2 * np.linspace(0, 1, 50) + 1], 1),  # collinear up to rounding
        np.stack([np.linspace(0, 1, 50), 0.3 * np.linspace(0, 1, 50)], 1)[::-1] * 1e6 + 7,
        np.stack([np.full(10, 0.3), np.arange(10.0)], 1),
    ],
)
def test_collinear_or_too_few_points_raise(points):
    with pytest.raises(DelaunayError):
        delaunay(points)


def test_hilbert_order_is_a_coherent_permutation():
    p = grid(64, 64, 1.0, 1.0)
    o = hilbert_order(p)
    np.testing.assert_array_equal(np.sort(o), np.arange(len(p)))
    steps = np.abs(np.diff(p[o], axis=0)).sum(1)
    assert (steps == 1).all()  # a Hilbert curve on a 2^k grid moves one cell at a time


# ----------------------------------------------------------------------------------------------
# exact predicates against rational arithmetic
# ----------------------------------------------------------------------------------------------
def _sign(x):
    return (x > 0) - (x < 0)


def _orient_fraction(a, b, c):
    ax, ay, bx, by, cx, cy = map(Fraction, (*a, *b, *c))
    return _sign((ax - cx) * (by - cy) - (ay - cy) * (bx - cx))


def _incircle_fraction(a, b, c, d):
    rows = []
    for q in (a, b, c):
        x, y = Fraction(q[0]) - Fraction(d[0]), Fraction(q[1]) - Fraction(d[1])
        rows.append((x, y, x * x + y * y))
    (a1, a2, a3), (b1, b2, b3), (c1, c2, c3) = rows
    return _sign(a1 * (b2 * c3 - b3 * c2) - a2 * (b1 * c3 - b3 * c1) + a3 * (b1 * c2 - b2 * c1))


def test_orient_is_exact_near_degeneracy():
    rng = np.random.default_rng(0)
    a = rng.random((400, 2)) * 10
    b = rng.random((400, 2)) * 10
    s = rng.random((400, 1)) * 3 - 1
    c = a + s * (b - a)  # on the line ab up to rounding
    c = c + rng.integers(-2, 3, size=c.shape) * np.spacing(c)
    # and exactly collinear triples (small integers: exact in float64)
    ia, ib = rng.integers(-50, 50, (100, 2)).astype(float), rng.integers(-50, 50, (100, 2)).astype(float)
    ic = ia + rng.integers(-3, 4, (100, 1)) * (ib - ia)
    a, b, c = np.vstack([a, ia]), np.vstack([b, ib]), np.vstack([c, ic])
    got = orient_many(a, b, c)
    want = [_orient_fraction(*q) for q in zip(a, b, c)]
    np.testing.assert_array_equal(got, want)
    assert (got == 0).any() and (got > 0).any() and (got < 0).any()


def test_incircle_is_exact_near_degeneracy():
    rng = np.random.default_rng(1)
    m = 300
    centre = rng.random((m, 2)) * 100
    angles = np.sort(rng.random((m, 4)) * 2 * np.pi, axis=1)
    r = rng.random((m, 1)) + 0.5
    q = centre[:, None, :] + r[:, :, None] * np.stack([np.cos(angles), np.sin(angles)], -1)
    q[:, 3] += rng.integers(-2, 3, size=(m, 2)) * np.spacing(q[:, 3])
    got = incircle_many(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    want = [_incircle_fraction(*row) for row in q]
    np.testing.assert_array_equal(got, want)
    # exactly cocircular points with exact coordinates: a 3-4-5 circle
    a, b, c, d = np.array([[5.0, 0.0]]), np.array([[0.0, 5.0]]), np.array([[-3.0, 4.0]]), np.array([[4.0, -3.0]])
    assert incircle_many(a, b, c, d)[0] == 0
    assert incircle_many(a, b, c, d * (1 - 2**-52))[0] == 1
    assert incircle_many(a, b, c, d * (1 + 2**-52))[0] == -1


# ----------------------------------------------------------------------------------------------
# the Gmsh reader uses it
# ----------------------------------------------------------------------------------------------
def _write_points_pos(path, xy):
    path.write_text('View "m" {\n' + "".join(f"TP({x!r},{y!r},0){{1,0,0,0,2,0,0,0,1}};\n" for x, y in xy) + "};\n")


def test_gmsh_points_on_a_grid_become_a_valid_mesh(tmp_path):
    from engine.sources import read_source

    xy = grid(9, 7, 0.25, 0.5)
    _write_points_pos(tmp_path / "g.pos", xy)
    d = read_source(tmp_path / "g.pos")
    p = np.asarray(d.vertices)[:, :2]
    check_triangulation(p, np.asarray(d.triangles))
    assert len(d.triangles) == 2 * 8 * 6


@pytest.mark.parametrize(
    "xy,message",
    [
        ([(0, 0), (1, 1), (2, 2), (3, 3)], "all points are collinear; cannot make a mesh"),
        ([(0, 0), (1, 1)], "fewer than 3 distinct points; cannot make a mesh"),
    ],
)
def test_gmsh_degenerate_points_name_the_file(tmp_path, xy, message):
    from engine.errors import SourceError
    from engine.sources import read_source

    _write_points_pos(tmp_path / "bad.pos", xy)
    with pytest.raises(SourceError, match="bad.pos: " + message):
        read_source(tmp_path / "bad.pos")
