"""What the over-spaced gaps of a real pseudo-mesh are (issue 15, items 2 and 5).

``stats`` measures the spacing on both sides of each line sample by a ray along the line's
normal to the first same-family line it crosses (engine.quality). For every side over √2 this
script takes the middle of the ray's gap (Euclidean: half its metric length along the normal,
in the metric at the sample) and asks:

- how near is the nearest same-family line to that middle (metric, at the middle)? A gap whose
  middle is at least ``d_accept`` from every line could take a seed: an empty gap the tracer
  failed to fill. A middle much nearer than that lies next to a line that the ray did not
  cross: the end of a line.
- is a same-family line end within 1 (and 0.5) metric unit of the middle, and why did that line
  stop (its ``stop_reason``)?

Printed per case (raw metric, default parameters, seed 0, as ``bench_mmg_compare.py``): the
shares in band, over and under; then, by gap width, the middle's distance to the nearest line
and the share that would accept a seed; the share of middles next to a line end and those
ends' stop reasons, against the stop reasons of all line ends.

Also printed: the share of the values over √2 by the metric's size growth per unit (the bins of
``stats``' ``spacing.by_growth``). ``--pictures DIR`` writes DIR/gaps_<case>.png: a zoom
(``--box``, default :data:`BOXES`) on the source triangles shaded by that growth, with the lines,
their proximity ends and every over-spaced side.

    python scripts/diagnose_gaps.py [--cases su2,mmg,laminar] [--seed S] [--smooth N] [--pictures DIR] [--box x0,x1,y0,y1]
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

import numpy as np  # noqa: E402
from bench_mmg_compare import CASES  # noqa: E402

import engine.quality as Q  # noqa: E402
from engine.io import read_source  # noqa: E402
from engine.operations import triangle_growth  # noqa: E402
from engine.params import DEFAULTS  # noqa: E402
from engine.placement import trace  # noqa: E402
from engine.quality import GROWTH_BINS  # noqa: E402
from engine.sources import load_source  # noqa: E402
from engine.stops import STOP_PROXIMITY, STOP_REASONS  # noqa: E402

SQRT2 = np.sqrt(2.0)
# --pictures' default zooms (x0, x1, y0, y1): where the over-spaced sides crowd
BOXES = {"su2": (0.57, 0.70, 0.04, 0.15), "mmg": (-0.03, 0.09, -0.045, 0.045), "laminar": (-0.02, 0.1, -0.05, 0.05)}
CHUNK = 256  # gap middles per block of the brute-force distance search


def metric_lengths(m, w):
    """Metric lengths of the vectors w (..., 2) in the tensors m (..., 3)."""
    q = m[..., 0] * w[..., 0] ** 2 + 2.0 * m[..., 1] * w[..., 0] * w[..., 1] + m[..., 2] * w[..., 1] ** 2
    return np.sqrt(np.maximum(q, 0.0))


def spacing_sides(pm, field):
    """(samples (n, 2), tangents (n, 2), family (n,), spacing (n, 2) left/right, NaN: no line),
    sampled and measured exactly as ``pseudomesh_stats`` does with its defaults."""
    segs = Q._Segments(pm, field)
    index = Q.SegmentIndex(pm.points, segs.start, segs.family, Q._union_bbox(pm.bbox, field.bbox, pm.points))
    sxy, stan, sseg, sarc, _ = Q._line_samples(
        pm.points, pm.offsets, segs.first, segs.length_for_sampling, float(Q.DEFAULT_SAMPLE_STEP)
    )
    lr = np.full((len(sxy), 2), np.nan)
    loop = (pm.stop_reason == Q.STOP_LOOP).any(axis=1)
    Q._spacing_kernel(
        field.data,
        index.arrays(),
        segs.for_rays(loop),
        sxy,
        stan,
        sseg,
        sarc,
        float(Q.DEFAULT_CUTOFF),
        float(Q.DEFAULT_OWN_GAP),
        lr,
    )
    return sxy, stan, segs.family[sseg], lr


def gap_middles(field, sxy, stan, lr):
    """Middles of the over-spaced sides: (xy (k, 2), gap (k,), sample index (k,))."""
    out = []
    for side, sign in ((0, 1.0), (1, -1.0)):
        sel = np.flatnonzero(np.isfinite(lr[:, side]) & (lr[:, side] > SQRT2))
        normal = np.stack([-sign * stan[sel, 1], sign * stan[sel, 0]], axis=1)
        g = metric_lengths(field.metric(sxy[sel]), normal)
        mid = sxy[sel] + normal * (0.5 * lr[sel, side] / np.maximum(g, 1e-300))[:, None]
        out.append((mid, lr[sel, side], sel))
    mid, gap, idx = (np.concatenate(parts) for parts in zip(*out))
    keep = np.isfinite(mid).all(axis=1)
    keep[keep] = field.inside(mid[keep])
    return mid[keep], gap[keep], idx[keep]


def nearest_segment_distance(mid, m, a, b):
    """Metric distance (tensor m at each middle) from each middle to the nearest segment a-b."""
    best = np.full(len(mid), np.inf)
    d = b - a
    for lo in range(0, len(mid), CHUNK):
        p, t = mid[lo : lo + CHUNK, None, :], m[lo : lo + CHUNK, None, :]
        w = p - a[None]
        dd = metric_lengths(t, d[None]) ** 2
        proj = (
            t[..., 0] * w[..., 0] * d[None, :, 0]
            + t[..., 1] * (w[..., 0] * d[None, :, 1] + w[..., 1] * d[None, :, 0])
            + t[..., 2] * w[..., 1] * d[None, :, 1]
        )
        s = np.clip(proj / np.maximum(dd, 1e-300), 0.0, 1.0)
        best[lo : lo + CHUNK] = metric_lengths(t, w - s[..., None] * d[None]).min(axis=1)
    return best


def nearest_end(mid, m, ends_xy):
    """(metric distance, index) of the nearest line end to each middle (tensor m at the middle)."""
    dist = np.full(len(mid), np.inf)
    arg = np.zeros(len(mid), np.int64)
    for lo in range(0, len(mid), CHUNK):
        w = ends_xy[None] - mid[lo : lo + CHUNK, None, :]
        dm = metric_lengths(m[lo : lo + CHUNK, None, :], w)
        arg[lo : lo + CHUNK] = dm.argmin(axis=1)
        dist[lo : lo + CHUNK] = dm.min(axis=1)
    return dist, arg


def reason_counts(codes):
    values, counts = np.unique(codes, return_counts=True)
    return {STOP_REASONS.get(int(v), int(v)): int(c) for v, c in zip(values, counts)}


def growth_of_samples(field, xy):
    """The metric's size growth per unit at each point (engine.quality.growth_at; NaN outside
    the mesh), and the growth of every source triangle (engine.operations.triangle_growth)."""
    growth = triangle_growth(field.vertices, field.triangles, field.tensors / field.size_scale**2)
    return Q.growth_at(field, xy), growth


def picture(path, name, field, pm, sxy, stan, lr, box):
    """A zoomed PNG of ``box`` (x0, x1, y0, y1): the source triangles coloured by the metric's
    size growth per unit (log scale), the lines (major blue, minor red), their ends by proximity
    (circles), and every over-spaced side as a black tick along its ray."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm

    _, growth = growth_of_samples(field, np.zeros((0, 2)))
    fig, ax = plt.subplots(figsize=(12, 12 * (box[3] - box[2]) / (box[1] - box[0]) + 0.8), dpi=100)
    tp = ax.tripcolor(
        field.vertices[:, 0],
        field.vertices[:, 1],
        field.triangles,
        facecolors=np.clip(growth, 1.0, 8.0),
        cmap="Greys",
        norm=LogNorm(1.0, 8.0),
        alpha=0.55,
        edgecolors="none",
    )
    fig.colorbar(tp, ax=ax, fraction=0.03, pad=0.02, label="size growth per metric unit")
    colours = ("#0d38b3", "#c72410")  # the figures' palette: major, minor
    for i in range(pm.n_lines):
        p = pm.points[pm.offsets[i] : pm.offsets[i + 1]]
        ax.plot(p[:, 0], p[:, 1], lw=0.8, color=colours[pm.family[i]])
        for end, q in ((0, p[0]), (1, p[-1])):
            if pm.stop_reason[i, end] == STOP_PROXIMITY:
                ax.plot(q[0], q[1], "o", ms=3, mfc="none", mew=0.6, color=colours[pm.family[i]])
    tick = 0.012 * (box[1] - box[0])
    for side, sign in ((0, 1.0), (1, -1.0)):
        sel = np.flatnonzero(np.isfinite(lr[:, side]) & (lr[:, side] > SQRT2))
        nx, ny = -sign * stan[sel, 1], sign * stan[sel, 0]
        segs = np.stack([sxy[sel], sxy[sel] + tick * np.stack([nx, ny], axis=1)], axis=1)
        ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2))
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.set_title(f"{name}: spacing over √2 (black ticks, along the ray) on the metric's size growth")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def diagnose(name, seed=0, smooth=0, pictures=None, box=None):
    path, options = CASES[name]
    options = dict(options, smooth=smooth) if smooth else options
    field = load_source(read_source(path), **options).to_field()
    pm = trace(field, seed=seed)
    sxy, stan, fam, lr = spacing_sides(pm, field)
    v = lr[np.isfinite(lr)]
    print(
        f"{name} (seed {seed}, {smooth} smoothing iterations): {len(v)} spacing values, in band "
        f"{np.mean((v >= 1 / SQRT2) & (v <= SQRT2)):.1%}, over √2 {np.mean(v > SQRT2):.1%}, "
        f"under 1/√2 {np.mean(v < 1 / SQRT2):.1%}"
    )
    g, _ = growth_of_samples(field, sxy)
    parts = []
    bins = Q.growth_bin(g)
    for k, (lo, hi) in enumerate(zip(GROWTH_BINS[:-1], GROWTH_BINS[1:])):
        w = lr[bins == k]
        w = w[np.isfinite(w)]
        over = f"{np.mean(w > SQRT2):.1%}" if len(w) else "-"
        parts.append(f"{lo:g}-{hi:g}: {len(w) / max(len(v), 1):.0%} of the values, over √2 {over}")
    print("  by the metric's size growth per unit: " + "; ".join(parts))
    if pictures:
        picture(os.path.join(pictures, f"gaps_{name}.png"), name, field, pm, sxy, stan, lr, box or BOXES[name])
    mid, gap, idx = gap_middles(field, sxy, stan, lr)
    mf = fam[idx]
    m = field.metric(mid)
    pts, first = pm.points, pm.offsets[:-1]
    seg = np.flatnonzero(np.diff(pm.offsets) > 1)
    starts = np.concatenate([np.arange(pm.offsets[i], pm.offsets[i + 1] - 1) for i in seg]) if len(seg) else []
    starts = np.asarray(starts, np.int64)
    seg_fam = np.repeat(pm.family[seg], np.diff(pm.offsets)[seg] - 1)
    ends_xy = np.concatenate([pts[first], pts[pm.offsets[1:] - 1]])
    ends_fam = np.concatenate([pm.family, pm.family])
    ends_reason = np.concatenate([pm.stop_reason[:, 0], pm.stop_reason[:, 1]])
    dline = np.full(len(mid), np.inf)
    dend = np.full(len(mid), np.inf)
    reason = np.full(len(mid), -1)
    for f in (0, 1):
        q = np.flatnonzero(mf == f)
        s = starts[seg_fam == f]
        dline[q] = nearest_segment_distance(mid[q], m[q], pts[s], pts[s + 1])
        e = np.flatnonzero(ends_fam == f)
        dq, arg = nearest_end(mid[q], m[q], ends_xy[e])
        dend[q] = dq
        reason[q] = ends_reason[e[arg]]
    accept = DEFAULTS["d_accept"]
    print(f"  over-spaced sides: {len(mid)}, gap median {np.median(gap):.2f}")
    for lo, hi in ((SQRT2, 1.6), (1.6, 2.0), (2.0, np.inf)):
        s = (gap > lo) & (gap <= hi)
        if s.any():
            print(
                f"    gap in ({lo:.2f}, {hi:.2f}]: {s.sum():6d} sides; the middle's nearest same-family line "
                f"median {np.median(dline[s]):.2f}; a seed there accepted (>= d_accept {accept}) "
                f"{np.mean(dline[s] >= accept):.0%}"
            )
    near = dend <= 1.0
    print(
        f"  middles with a same-family line end within 1 metric unit: {np.mean(near):.0%} "
        f"(within 0.5: {np.mean(dend <= 0.5):.0%}); those ends' stop reasons {reason_counts(reason[near])}"
    )
    print(f"  all line ends' stop reasons {reason_counts(ends_reason)}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="su2,mmg,laminar")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--smooth", type=int, default=0)
    ap.add_argument("--pictures", metavar="DIR", help="write DIR/gaps_<case>.png, a zoom on the metric's growth")
    ap.add_argument("--box", help="the zoom: x0,x1,y0,y1 (default: a region of each case, BOXES)")
    args = ap.parse_args()
    box = [float(t) for t in args.box.split(",")] if args.box else None
    if box is not None and (len(box) != 4 or not (box[0] < box[1] and box[2] < box[3])):
        ap.error(f"--box must be x0,x1,y0,y1 with x0 < x1 and y0 < y1, got {args.box!r}")
    for name in args.cases.split(","):
        diagnose(name.strip(), args.seed, args.smooth, args.pictures, box)


if __name__ == "__main__":
    main()
