"""Integrability measures of the tensor surfaces (how far a family is from being surface-forming).

Part of :mod:`engine.surfaces` (see its docstring for the conventions and the products)."""

import numpy as np

from .phase import _dot


# ----------------------------------------------------------------------------------------------
# integrability measures
# ----------------------------------------------------------------------------------------------
def _summary(values):
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"rms": None, "median": None, "p95": None}
    return {"rms": float(np.sqrt(np.mean(v * v))), "median": float(np.median(v)), "p95": float(np.percentile(v, 95))}


def integrability(u, h, ws, spacing, theta=None, amp=None, min_amplitude=0.05):
    """How far family k's field is from having tensor surfaces (see module docstring).

    u (nz, ny, nx, 3) oriented e_k, h (nz, ny, nx) its size (Euclidean), ws edge advances.
    """
    wx, wy, wz = ws
    usable = [np.isfinite(w) for w in ws]
    regular = np.ones(h.shape, np.bool_)
    regular[:, :, 1:-1] &= usable[0][:, :, 1:] & usable[0][:, :, :-1]
    regular[:, 1:-1, :] &= usable[1][:, 1:, :] & usable[1][:, :-1, :]
    regular[1:-1, :, :] &= usable[2][1:, :, :] & usable[2][:-1, :, :]
    regular[:, :, [0, -1]] = regular[:, [0, -1], :] = False
    regular[[0, -1], :, :] = False
    dx, dy, dz = spacing
    # derivatives du_i/dx_j with central differences (array axes: z, y, x)
    d_dx = np.gradient(u, dx, axis=2)
    d_dy = np.gradient(u, dy, axis=1)
    d_dz = np.gradient(u, dz, axis=0)
    curl = np.stack([d_dy[..., 2] - d_dz[..., 1], d_dz[..., 0] - d_dx[..., 2], d_dx[..., 1] - d_dy[..., 0]], axis=-1)
    twist = np.abs(_dot(u, curl)) * h
    # holonomy of the wanted gradient around grid faces -> |curl g| h²
    hol_xy = wx[:, :-1, :] + wy[:, :, 1:] - wx[:, 1:, :] - wy[:, :, :-1]
    hol_yz = wy[:-1, :, :] + wz[:, 1:, :] - wy[1:, :, :] - wz[:, :-1, :]
    hol_zx = wz[:, :, :-1] + wx[1:, :, :] - wz[:, :, 1:] - wx[:-1, :, :]
    curl_g = [
        np.abs(hol_xy) / (dx * dy) * h[:, :-1, :-1] ** 2,
        np.abs(hol_yz) / (dy * dz) * h[:-1, :-1, :] ** 2,
        np.abs(hol_zx) / (dz * dx) * h[:-1, :, :-1] ** 2,
    ]
    stats = {
        "twist": _summary(twist[regular]),
        "curl": _summary(np.concatenate([c.ravel() for c in curl_g])),
        "regular_nodes": int(np.count_nonzero(regular)),
    }
    if theta is not None:
        res, adv = [], []
        for axis, w in enumerate(ws):
            ax = 2 - axis
            a = [slice(None)] * 3
            b = [slice(None)] * 3
            a[ax], b[ax] = slice(0, -1), slice(1, None)
            a, b = tuple(a), tuple(b)
            ok = np.isfinite(w) & (amp[a] >= min_amplitude) & (amp[b] >= min_amplitude)
            d = theta[b][ok] - theta[a][ok] - w[ok]
            res.append(d - np.round(d))
            adv.append(w[ok])
        res = np.concatenate(res)
        adv = np.concatenate(adv)
        rms = float(np.sqrt(np.mean(res**2))) if len(res) else None
        stats["fit_residual"] = rms
        stats["fit_relative"] = rms / float(np.sqrt(np.mean(adv**2))) if len(res) and np.any(adv) else None
    return stats
