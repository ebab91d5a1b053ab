"""Why Fig. 9's smoothed panel stays nearly empty upwind of the bow shock (issue 15, item 6).

On the shared MMG supersonic case (fluid only, the metric ``scripts/figures/cases.py`` builds
for Figs. 8 and 9), prints:

- the raw metric upwind of the shock in Fig. 9's window: its size (h_max) and anisotropy at the
  mesh vertices, the mesh's edge length there, and how many unit cells (∫√det M) an upwind strip
  holds;
- after 10 and 100 smoothing iterations (Eq. 14, ω = 0.1): the anisotropy of those vertices by
  their number of mesh edges from the raw metric's anisotropic region;
- the points of the traced pseudo-mesh (``isotropic="blank"``, as the paper) upwind in the window.

    python scripts/bench_fig9_upwind.py
"""

import collections
import importlib
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import numpy as np  # noqa: E402

from scripts.figures import cases  # noqa: E402
from scripts.figures.catalog import WINDOWS  # noqa: E402

UPWIND_STRIP = (-0.9, -0.5, -0.35, 0.5)  # x0, y0, x1, y1: left of the bow shock, in the window


def edge_hops(vertices, triangles, start):
    """Number of mesh edges from each vertex to the nearest ``start`` vertex (−1: unreachable)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    nb = [[] for _ in range(len(vertices))]
    for a, b in e:
        nb[a].append(b)
        nb[b].append(a)
    dist = np.full(len(vertices), -1)
    queue = collections.deque(np.flatnonzero(start))
    dist[start] = 0
    while queue:
        i = queue.popleft()
        for j in nb[i]:
            if dist[j] < 0:
                dist[j] = dist[i] + 1
                queue.append(j)
    return dist


def main():
    cases.set_engine(lambda name: importlib.import_module("engine." + name))
    from engine.eigen import anisotropy
    from engine.placement import trace

    x0, y0, x1, y1 = WINDOWS["mmg"]
    raw = cases.real_field("mmg", 0)
    v, t = raw.vertices, raw.triangles
    a0 = anisotropy(raw.tensors)
    h = 1.0 / np.sqrt(0.5 * (raw.tensors[:, 0] + raw.tensors[:, 2]))
    in_window = (v[:, 0] > x0) & (v[:, 0] < x1) & (v[:, 1] > y0) & (v[:, 1] < y1)
    upwind = in_window & (a0 == 0) & (v[:, 0] < 0)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    length = np.hypot(*(v[e[:, 0]] - v[e[:, 1]]).T)
    both = upwind[e[:, 0]] & upwind[e[:, 1]]
    print(
        f"raw metric: {upwind.sum()} vertices upwind in the window are exactly isotropic, size "
        f"{np.median(h[upwind]):.3f} (median); mesh edges there {np.median(length[both]):.4f} (median)"
    )
    sx0, sy0, sx1, sy1 = UPWIND_STRIP
    gx, gy = np.meshgrid(np.linspace(sx0, sx1, 56), np.linspace(sy0, sy1, 101))
    m = raw.metric(np.column_stack([gx.ravel(), gy.ravel()]))
    density = np.sqrt(np.maximum(m[:, 0] * m[:, 2] - m[:, 1] ** 2, 0.0))
    print(f"upwind strip {UPWIND_STRIP}: {np.nanmean(density) * (sx1 - sx0) * (sy1 - sy0):.3f} unit cells")
    hops = edge_hops(v, t, a0 > 0)
    for iterations in (0, 10, 100):
        field = cases.real_field("mmg", iterations)
        if iterations:
            a = anisotropy(field.tensors)
            rows = []
            for k in (1, 2, 3, 4, 6, 8, 10):
                sel = upwind & (hops == k)
                if sel.any():
                    rows.append(f"{k}: {np.median(a[sel]):.1e} ({np.mean(a[sel] >= 1e-3):.0%} >= 1e-3)")
            print(f"{iterations} iterations, anisotropy by edges from the shock: " + ", ".join(rows))
        pm = trace(field, seed=0, isotropic="blank")
        p = pm.points
        up = (p[:, 0] > x0) & (p[:, 0] < -0.2) & (p[:, 1] > y0) & (p[:, 1] < y1)
        lines = len(np.unique(np.searchsorted(pm.offsets, np.flatnonzero(up), side="right") - 1))
        print(
            f"{iterations} iterations, traced blank: {up.sum()} points of {lines} lines upwind (x < -0.2) in the window"
        )


if __name__ == "__main__":
    main()
