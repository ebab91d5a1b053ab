"""Degenerate points: location (exact zeros of the deviator on the background).

Part of :mod:`engine.topology` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, njit_inner
from .background import background_for


# ==============================================================================================
# degenerate points: location
# ==============================================================================================
@njit
def _triangle_zeros(nodes, tris, dev, out_xy, out_grad, out_tri):
    """Zeros of the linear deviator in each triangle (paper §3.1, notes §4).

    Solves [[a1−a0, a2−a0], [b1−b0, b2−b0]]·[l1, l2] = −[a0, b0] for the barycentrics; keeps the
    zeros with all barycentrics ≥ −1e-10. Writes position, gradient (a_x, a_y, b_x, b_y) and
    triangle; returns how many. Triangles whose 2×2 system is singular (b ≡ 0, isotropic) are
    skipped: they hold degenerate curves or regions, not isolated points.
    """
    n = 0
    eps = 1e-10
    for t in range(tris.shape[0]):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        a0, a1, a2 = dev[i0, 0], dev[i1, 0], dev[i2, 0]
        b0, b1, b2 = dev[i0, 1], dev[i1, 1], dev[i2, 1]
        # quick rejection: a or b keeps one strict sign over the triangle
        if (a0 > 0 and a1 > 0 and a2 > 0) or (a0 < 0 and a1 < 0 and a2 < 0):
            continue
        if (b0 > 0 and b1 > 0 and b2 > 0) or (b0 < 0 and b1 < 0 and b2 < 0):
            continue
        A1, A2 = a1 - a0, a2 - a0
        B1, B2 = b1 - b0, b2 - b0
        det = A1 * B2 - A2 * B1
        scale = max(abs(A1), abs(A2)) * max(abs(B1), abs(B2))
        if scale == 0.0 or abs(det) <= 1e-13 * scale:
            continue
        l1 = (-a0 * B2 + b0 * A2) / det
        l2 = (-b0 * A1 + a0 * B1) / det
        l0 = 1.0 - l1 - l2
        if l0 < -eps or l1 < -eps or l2 < -eps:
            continue
        x0, y0 = nodes[i0, 0], nodes[i0, 1]
        ex1, ey1 = nodes[i1, 0] - x0, nodes[i1, 1] - y0
        ex2, ey2 = nodes[i2, 0] - x0, nodes[i2, 1] - y0
        g = ex1 * ey2 - ex2 * ey1
        out_xy[n, 0] = x0 + l1 * ex1 + l2 * ex2
        out_xy[n, 1] = y0 + l1 * ey1 + l2 * ey2
        out_grad[n, 0] = (ey2 * A1 - ey1 * A2) / g
        out_grad[n, 1] = (-ex2 * A1 + ex1 * A2) / g
        out_grad[n, 2] = (ey2 * B1 - ey1 * B2) / g
        out_grad[n, 3] = (-ex2 * B1 + ex1 * B2) / g
        out_tri[n] = t
        n += 1
    return n


@njit_inner
def _bilinear_eval(c, u, v):
    return c[0] + c[1] * u + c[2] * v + c[3] * u * v


@njit
def _grid_cell_zeros(dev, nx, ny, x0, y0, dx, dy, out_xy, out_grad, out_tri):
    """Exact zeros of the bilinear deviator in each grid cell.

    In cell (i, j) with local (u, v) ∈ [0, 1]²: a = A0 + A1 u + A2 v + A3 uv, b likewise.
    B3·a − A3·b is linear in (u, v); solving it for one variable turns a = 0 into a quadratic.
    Roots are polished by two Newton steps on the bilinear pair. ``out_tri`` receives the cell
    number j·(nx−1) + i.
    """
    n = 0
    eps = 1e-10
    A = np.empty(4)
    B = np.empty(4)
    cu = np.empty(2)
    cv = np.empty(2)
    for j in range(ny - 1):
        for i in range(nx - 1):
            k00 = j * nx + i
            k10, k01, k11 = k00 + 1, k00 + nx, k00 + nx + 1
            a00, a10, a01, a11 = dev[k00, 0], dev[k10, 0], dev[k01, 0], dev[k11, 0]
            b00, b10, b01, b11 = dev[k00, 1], dev[k10, 1], dev[k01, 1], dev[k11, 1]
            if (a00 > 0 and a10 > 0 and a01 > 0 and a11 > 0) or (a00 < 0 and a10 < 0 and a01 < 0 and a11 < 0):
                continue
            if (b00 > 0 and b10 > 0 and b01 > 0 and b11 > 0) or (b00 < 0 and b10 < 0 and b01 < 0 and b11 < 0):
                continue
            A[0], A[1], A[2], A[3] = a00, a10 - a00, a01 - a00, a11 - a10 - a01 + a00
            B[0], B[1], B[2], B[3] = b00, b10 - b00, b01 - b00, b11 - b10 - b01 + b00
            sa = max(abs(A[1]), abs(A[2]), abs(A[3]))
            sb = max(abs(B[1]), abs(B[2]), abs(B[3]))
            if sa == 0.0 or sb == 0.0:
                continue
            # L(u, v) = B3·a − A3·b = c0 + c1 u + c2 v
            c0 = B[3] * A[0] - A[3] * B[0]
            c1 = B[3] * A[1] - A[3] * B[1]
            c2 = B[3] * A[2] - A[3] * B[2]
            # candidates (u, v), at most 2
            nc = 0
            lin = abs(A[3]) <= 1e-14 * sa and abs(B[3]) <= 1e-14 * sb
            if lin:
                det = A[1] * B[2] - A[2] * B[1]
                if abs(det) <= 1e-13 * max(abs(A[1]), abs(A[2])) * max(abs(B[1]), abs(B[2])):
                    continue
                cu[0] = (-A[0] * B[2] + B[0] * A[2]) / det
                cv[0] = (-B[0] * A[1] + A[0] * B[1]) / det
                nc = 1
            else:
                swap = abs(c2) < abs(c1)
                # parametrise: w (the free variable) and z = −(c0 + cw·w)/cz
                if not swap:
                    cw, cz = c1, c2
                else:
                    cw, cz = c2, c1
                if cz == 0.0:
                    continue
                # a = A0 + Aw w + Az z + A3 w z with z = p + q w
                p = -c0 / cz
                q = -cw / cz
                if not swap:
                    Aw, Az = A[1], A[2]
                else:
                    Aw, Az = A[2], A[1]
                # use whichever of a, b has the larger bilinear part for the quadratic
                Cw, Cz, C0, C3 = Aw, Az, A[0], A[3]
                if abs(B[3]) > abs(A[3]):
                    if not swap:
                        Cw, Cz = B[1], B[2]
                    else:
                        Cw, Cz = B[2], B[1]
                    C0, C3 = B[0], B[3]
                qa = C3 * q
                qb = Cw + Cz * q + C3 * p
                qc = C0 + Cz * p
                if abs(qa) <= 1e-14 * (abs(qb) + abs(qc)):
                    if qb == 0.0:
                        continue
                    ws = -qc / qb
                    zs = p + q * ws
                    if not swap:
                        cu[0], cv[0] = ws, zs
                    else:
                        cu[0], cv[0] = zs, ws
                    nc = 1
                else:
                    disc = qb * qb - 4.0 * qa * qc
                    if disc < 0.0:
                        continue
                    sq = np.sqrt(disc)
                    qq = -0.5 * (qb + sq if qb >= 0 else qb - sq)
                    r1 = qq / qa
                    r2 = qc / qq if qq != 0.0 else r1
                    for w in (r1, r2):
                        z = p + q * w
                        if not swap:
                            cu[nc], cv[nc] = w, z
                        else:
                            cu[nc], cv[nc] = z, w
                        nc += 1
                    if nc == 2 and abs(cu[0] - cu[1]) + abs(cv[0] - cv[1]) < 1e-14:
                        nc = 1
            for c in range(nc):
                u, v = cu[c], cv[c]
                if not (u >= -0.01 and u <= 1.01 and v >= -0.01 and v <= 1.01):
                    continue
                for _ in range(3):  # Newton polish on the bilinear pair
                    fa = _bilinear_eval(A, u, v)
                    fb = _bilinear_eval(B, u, v)
                    jau, jav = A[1] + A[3] * v, A[2] + A[3] * u
                    jbu, jbv = B[1] + B[3] * v, B[2] + B[3] * u
                    d = jau * jbv - jav * jbu
                    if d == 0.0:
                        break
                    u -= (fa * jbv - fb * jav) / d
                    v -= (jau * fb - jbu * fa) / d
                if not (u >= -eps and u <= 1 + eps and v >= -eps and v <= 1 + eps):
                    continue
                fa = _bilinear_eval(A, u, v)
                fb = _bilinear_eval(B, u, v)
                if abs(fa) > 1e-9 * sa or abs(fb) > 1e-9 * sb:
                    continue
                out_xy[n, 0] = x0 + (i + u) * dx
                out_xy[n, 1] = y0 + (j + v) * dy
                out_grad[n, 0] = (A[1] + A[3] * v) / dx
                out_grad[n, 1] = (A[2] + A[3] * u) / dy
                out_grad[n, 2] = (B[1] + B[3] * v) / dx
                out_grad[n, 3] = (B[2] + B[3] * u) / dy
                out_tri[n] = j * (nx - 1) + i
                n += 1
    return n


@njit
def _duplicates(xy, tol):
    """Mask of points that repeat an earlier point (within tol[i] in x and y); O(K log K)."""
    k = xy.shape[0]
    order = np.argsort(xy[:, 0])
    dup = np.zeros(k, np.bool_)
    for ii in range(k):
        i = order[ii]
        if dup[i]:
            continue
        for jj in range(ii + 1, k):
            j = order[jj]
            if xy[j, 0] - xy[i, 0] > tol[i]:
                break
            if not dup[j] and abs(xy[j, 1] - xy[i, 1]) <= max(tol[i], tol[j]):
                # keep the earlier one in input order (deterministic)
                if j > i:
                    dup[j] = True
                else:
                    dup[i] = True
                    break
    return dup


def _deviator_and_jacobian(field, xy, h):
    """Deviator (n, 2) of the exact field and its Jacobian (n, 4) (a_x, a_y, b_x, b_y) by central
    differences with steps h (n,); also the half-trace t (n,)."""
    n = len(xy)
    stencil = np.empty((5, n, 2))
    stencil[0] = xy
    stencil[1] = xy + np.stack([h, 0 * h], 1)
    stencil[2] = xy - np.stack([h, 0 * h], 1)
    stencil[3] = xy + np.stack([0 * h, h], 1)
    stencil[4] = xy - np.stack([0 * h, h], 1)
    m = field.metric(stencil.reshape(-1, 2)).reshape(5, n, 3)
    a = 0.5 * (m[..., 0] - m[..., 2])
    b = m[..., 1]
    t = 0.5 * (m[0, :, 0] + m[0, :, 2])
    jac = np.stack(
        [(a[1] - a[2]) / (2 * h), (a[3] - a[4]) / (2 * h), (b[1] - b[2]) / (2 * h), (b[3] - b[4]) / (2 * h)], axis=1
    )
    return np.stack([a[0], b[0]], 1), jac, t


def refine_newton(field, xy, cell_size, iterations=40):
    """Newton refinement of approximate deviator zeros on the exact field.

    Returns (xy (n, 2), jacobian (n, 4), converged (n,) bool). A point converges when its step
    falls below 1e-13·cell_size and |deviator|/t below 1e-10; it must stay within 2·cell_size of
    its start (else it belongs to another cell's zero) and inside the domain.
    """
    start = np.array(xy, dtype=np.float64)
    p = start.copy()
    cs = np.asarray(cell_size, dtype=np.float64)
    h = 1e-6 * cs
    active = np.ones(len(p), bool)
    done = np.zeros(len(p), bool)
    jac = np.zeros((len(p), 4))
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        d, J, t = _deviator_and_jacobian(field, p[idx], h[idx])
        jac[idx] = J
        det = J[:, 0] * J[:, 3] - J[:, 1] * J[:, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            sx = (d[:, 0] * J[:, 3] - d[:, 1] * J[:, 1]) / det
            sy = (J[:, 0] * d[:, 1] - J[:, 2] * d[:, 0]) / det
        bad = ~np.isfinite(sx) | ~np.isfinite(sy) | ~np.isfinite(t)
        p[idx, 0] -= np.where(bad, 0.0, sx)
        p[idx, 1] -= np.where(bad, 0.0, sy)
        step = np.hypot(sx, sy)
        small = ~bad & (step <= 1e-13 * cs[idx] + 1e-15 * np.abs(p[idx]).max(axis=1))
        far = np.hypot(*(p[idx] - start[idx]).T) > 2.0 * cs[idx]
        done[idx[small]] = True
        active[idx[small | bad | far]] = False
    d, J, t = _deviator_and_jacobian(field, p, h)
    with np.errstate(invalid="ignore", divide="ignore"):
        resid = np.hypot(d[:, 0], d[:, 1]) / np.abs(t)
    ok = (done | (resid <= 1e-10)) & (resid <= 1e-8) & np.isfinite(J).all(axis=1)
    ok &= np.hypot(*(p - start).T) <= 2.0 * cs
    ok &= field.inside(p)
    return p, J, ok


def locate_degenerate_points(field, background=None):
    """Isolated zeros of the deviator: (points (K, 2), gradients (K, 4), cell (K,)).

    Gradients are (a_x, a_y, b_x, b_y) of the (log-)deviator, Euclidean. P1 fields: exact per
    triangle; grid fields: exact per bilinear cell; other fields: background candidates refined
    by Newton on the exact field. Duplicates (zeros on shared edges/vertices) are removed.
    """
    bg = background if background is not None else background_for(field)
    if bg.kind == "grid":
        ny, nx = field.shape
        x0, y0 = field.origin
        dx, dy = field.spacing
        cap = max(16, (nx - 1) * (ny - 1) * 2)
        xy = np.empty((cap, 2))
        grad = np.empty((cap, 4))
        cell = np.empty(cap, np.int64)
        k = _grid_cell_zeros(bg.dev, nx, ny, x0, y0, dx, dy, xy, grad, cell)
        xy, grad, cell = xy[:k], grad[:k], cell[:k]
        tol = np.full(k, 1e-9 * max(dx, dy))
    else:
        cap = max(16, len(bg.triangles))
        xy = np.empty((cap, 2))
        grad = np.empty((cap, 4))
        cell = np.empty(cap, np.int64)
        k = _triangle_zeros(bg.nodes, bg.triangles, bg.dev, xy, grad, cell)
        xy, grad, cell = xy[:k].copy(), grad[:k].copy(), cell[:k].copy()
        if not bg.linear_deviator and k:
            xy, grad, ok = refine_newton(field, xy, bg.cell_size[cell])
            xy, grad, cell = xy[ok], grad[ok], cell[ok]
        tol = 1e-9 * bg.cell_size[cell] if bg.linear_deviator else 1e-7 * bg.cell_size[cell]
    if len(xy) > 1:
        keep = ~_duplicates(np.ascontiguousarray(xy), np.ascontiguousarray(tol))
        xy, grad, cell = xy[keep], grad[keep], cell[keep]
    return np.ascontiguousarray(xy), np.ascontiguousarray(grad), cell
