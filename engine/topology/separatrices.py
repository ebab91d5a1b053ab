"""Degenerate points: classification (wedge, trisector, Poincaré index) and separatrix directions.

Part of :mod:`engine.topology` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, njit_borrowing, njit_inner
from .common import DEFAULT_UNSTABLE_TOL, TRISECTOR, WEDGE


# ==============================================================================================
# degenerate points: classification and separatrices
# ==============================================================================================
def classify(gradients, unstable_tol=DEFAULT_UNSTABLE_TOL):
    """(kind int8 (K,), normalised δ (K,), unstable int8 (K,)) from gradients (a_x, a_y, b_x, b_y).

    δ = a_x b_y − a_y b_x; wedge (0) if δ > 0, trisector (1) if δ < 0. Normalised δ is
    δ / ½(|∇a|² + |∇b|²) ∈ [−1, 1] (±1 for the most symmetric points); a point is unstable when
    its |normalised δ| < unstable_tol.
    """
    g = np.asarray(gradients, dtype=np.float64).reshape(-1, 4)
    delta = g[:, 0] * g[:, 3] - g[:, 1] * g[:, 2]
    norm = 0.5 * (g**2).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nd = np.where(norm > 0, delta / norm, 0.0)
    kind = np.where(delta < 0, TRISECTOR, WEDGE).astype(np.int8)
    unstable = (np.abs(nd) < unstable_tol).astype(np.int8)
    return kind, nd, unstable


@njit_inner
def _sep_f_df(C1, S1, C3, S3, th):
    """f(θ) and f'(θ) in harmonic form (cos 3θ, sin 3θ from the triple-angle formulas)."""
    c, s = np.cos(th), np.sin(th)
    c3 = (4.0 * c * c - 3.0) * c
    s3 = (3.0 - 4.0 * s * s) * s
    f = 0.5 * (C1 * c + S1 * s + C3 * c3 + S3 * s3)
    df = 0.5 * (-C1 * s + S1 * c - 3.0 * C3 * s3 + 3.0 * S3 * c3)
    return f, df


@njit_inner
def _polish_poly(c3, c2, c1, c0, u):
    for _ in range(3):
        p = ((c3 * u + c2) * u + c1) * u + c0
        dp = (3.0 * c3 * u + 2.0 * c2) * u + c1
        if dp == 0.0:
            break
        u -= p / dp
    return u


@njit_borrowing
def _real_cubic_roots(c3, c2, c1, c0, out):
    """Real roots of c3 u³ + c2 u² + c1 u + c0 (degree drops when leading terms vanish relative
    to the largest coefficient: the lost roots are then near infinity). Returns their number."""
    m = max(abs(c3), abs(c2), abs(c1), abs(c0))
    if m == 0.0:
        return 0
    n = 0
    if abs(c3) <= 1e-10 * m:
        if abs(c2) <= 1e-10 * m:
            if c1 != 0.0:
                out[0] = -c0 / c1
                return 1
            return 0
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc < 0.0:
            return 0
        sq = np.sqrt(disc)
        q = -0.5 * (c1 + sq if c1 >= 0.0 else c1 - sq)
        out[0] = q / c2
        n = 1
        if q != 0.0:
            out[1] = c0 / q
            n = 2
        for k in range(n):
            out[k] = _polish_poly(c3, c2, c1, c0, out[k])
        return n
    a = c2 / c3
    b = c1 / c3
    c = c0 / c3
    Q = (a * a - 3.0 * b) / 9.0
    R = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0
    if Q > 0.0 and R * R < Q * Q * Q:
        sQ = np.sqrt(Q)
        phi = np.arccos(min(1.0, max(-1.0, R / (sQ * Q))))
        out[0] = -2.0 * sQ * np.cos(phi / 3.0) - a / 3.0
        out[1] = -2.0 * sQ * np.cos((phi + 2.0 * np.pi) / 3.0) - a / 3.0
        out[2] = -2.0 * sQ * np.cos((phi - 2.0 * np.pi) / 3.0) - a / 3.0
        n = 3
    else:
        A = -np.sign(R) * np.cbrt(abs(R) + np.sqrt(max(R * R - Q * Q * Q, 0.0)))
        if R == 0.0:
            A = -np.cbrt(np.sqrt(max(-Q * Q * Q, 0.0)))
        B = Q / A if A != 0.0 else 0.0
        out[0] = A + B - a / 3.0
        n = 1
    for k in range(n):
        out[k] = _polish_poly(c3, c2, c1, c0, out[k])
    return n


@njit
def _separatrix_angles_gradients(ax, ay, bx, by, out):
    """Roots θ ∈ [0, π) of f(θ) = b̂ cos 2θ − â sin 2θ, in closed form.

    With u = tan θ, f = cos³θ·(−b_y u³ − (b_x + 2a_y) u² + (b_y − 2a_x) u + b_x): its roots
    with |u| ≤ 1 give θ ∈ [−45°, 45°]. With v = cot θ, f = sin³θ·(b_x v³ + (b_y − 2a_x) v²
    − (b_x + 2a_y) v − b_y): roots with |v| < 1 give θ ∈ (45°, 135°). Each parametrisation is
    only used where it is well conditioned, so no root is lost when b_y ≈ 0 (θ = 90°) or
    b_x ≈ 0 (θ = 0°). Roots are polished by Newton on f(θ) and sorted.
    """
    C1, S1, C3, S3 = bx - ay, -by - ax, bx + ay, by - ax
    scale = abs(C1) + abs(S1) + abs(C3) + abs(S3)
    if scale == 0.0:
        return 0
    r = np.empty(3)
    cand = np.empty(6)
    nc = 0
    m = _real_cubic_roots(-by, -(bx + 2.0 * ay), by - 2.0 * ax, bx, r)
    for k in range(m):
        if abs(r[k]) <= 1.0:
            cand[nc] = np.arctan(r[k])
            nc += 1
    m = _real_cubic_roots(bx, by - 2.0 * ax, -(bx + 2.0 * ay), -by, r)
    for k in range(m):
        if abs(r[k]) < 1.0:
            cand[nc] = 0.5 * np.pi - np.arctan(r[k])
            nc += 1
    n = 0
    for k in range(nc):
        th = cand[k]
        for _ in range(2):
            f, df = _sep_f_df(C1, S1, C3, S3, th)
            if df == 0.0:
                break
            th -= f / df
        th = th % np.pi
        dup = False
        for j in range(n):
            d = abs(th - out[j])
            if d < 1e-9 or np.pi - d < 1e-9:
                dup = True
        if not dup and n < 3:
            out[n] = th
            n += 1
    # sort (n <= 3)
    for i in range(n):
        for j in range(i + 1, n):
            if out[j] < out[i]:
                out[i], out[j] = out[j], out[i]
    return n


def separatrix_angles(ax, ay, bx, by, out):
    """Roots θ ∈ [0, π) of f(θ) = b̂(θ) cos 2θ − â(θ) sin 2θ (at most 3) into ``out``; their number.

    â(θ) = a_x cos θ + a_y sin θ and b̂ likewise: the deviator along the ray θ from the point.
    Two cubics, in tan θ for |θ| ≤ 45° and in cot θ for 45° < θ < 135°, each used where it is
    well conditioned, keep the θ = 90° root that the cubic in tan θ alone loses when b_y ≈ 0
    (see :func:`_separatrix_angles_gradients`). A near-double root (at a wedge/trisector
    transition: an unstable point) may be missed in pairs.
    """
    return _separatrix_angles_gradients(float(ax), float(ay), float(bx), float(by), out)


@njit
def _separatrix_rows(xy, grad, rows, owner):
    """Seed rows (x, y, family, dx, dy) for every root of every point; returns the row count.

    Each root θ gives the ray θ in one family and the opposite ray θ + π in the other: θ is major
    iff â cos 2θ + b̂ sin 2θ > 0 (the deviator along the ray points like (cos 2θ, sin 2θ)).
    """
    n = 0
    th = np.empty(3)
    key = np.empty(6)
    for k in range(xy.shape[0]):
        ax, ay, bx, by = grad[k, 0], grad[k, 1], grad[k, 2], grad[k, 3]
        m = _separatrix_angles_gradients(ax, ay, bx, by, th)
        for r in range(m):
            t = th[r]
            c, s = np.cos(t), np.sin(t)
            g = (ax * c + ay * s) * np.cos(2 * t) + (bx * c + by * s) * np.sin(2 * t)
            fam_ray = 0 if g > 0 else 1
            for side in range(2):
                fam = fam_ray if side == 0 else 1 - fam_ray
                sign = 1.0 if side == 0 else -1.0
                rows[n, 0] = xy[k, 0]
                rows[n, 1] = xy[k, 1]
                rows[n, 2] = fam
                rows[n, 3] = sign * c
                rows[n, 4] = sign * s
                owner[n] = k
                n += 1
        # order this point's rows by (family, angle of the ray in [0, 2π))
        first = n - 2 * m
        for i in range(first, n):
            key[i - first] = rows[i, 2] * 10.0 + np.arctan2(rows[i, 4], rows[i, 3]) % (2.0 * np.pi)
        for i in range(first + 1, n):
            j = i
            while j > first and key[j - 1 - first] > key[j - first]:
                key[j - 1 - first], key[j - first] = key[j - first], key[j - 1 - first]
                for c in range(5):
                    rows[j - 1, c], rows[j, c] = rows[j, c], rows[j - 1, c]
                j -= 1
    return n


def separatrices(points, gradients):
    """Separatrix half-lines of degenerate points: (rows (S, 5), point index (S,) int64).

    Rows are (x, y, family, dx, dy) with (dx, dy) the unit direction leaving the point; each
    point gives one major and one minor ray per root of :func:`separatrix_angles` (a trisector 3
    + 3, a wedge 1 + 1 or 3 + 3). Sorted by point, then by family, then by angle of the ray.
    """
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    g = np.ascontiguousarray(gradients, dtype=np.float64).reshape(-1, 4)
    if len(xy) == 0:  # (no kernel call: nothing to compile on a first run either)
        return np.zeros((0, 5)), np.zeros(0, np.int64)
    rows = np.empty((6 * len(xy), 5))
    owner = np.empty(6 * len(xy), np.int64)
    n = _separatrix_rows(xy, g, rows, owner)
    return np.ascontiguousarray(rows[:n]), owner[:n].copy()


@njit
def _poincare(dev, tris, out):
    for t in range(tris.shape[0]):
        total = 0.0
        for e in range(3):
            i = tris[t, e]
            j = tris[t, (e + 1) % 3]
            a0, b0 = dev[i, 0], dev[i, 1]
            a1, b1 = dev[j, 0], dev[j, 1]
            total += np.arctan2(a0 * b1 - b0 * a1, a0 * a1 + b0 * b1)
        out[t] = 0.5 * np.round(total / (2.0 * np.pi))


def poincare_index(background):
    """Poincaré index (T,) of the eigenvector field around each background triangle.

    Half the winding number of the (piecewise linear) deviator (a, b) along the triangle's
    boundary: +½ around a wedge, −½ around a trisector, 0 without a degenerate point.
    """
    out = np.empty(len(background.triangles))
    _poincare(background.dev, background.triangles, out)
    return out
