"""Benchmark of `engine.quality.pseudomesh_stats` (target: ≤ a couple of seconds on ~100k points).

Cases:
- ``synthetic-eq12``: a hand-built pseudo-mesh of eq12 made of unit cells (horizontal major lines
  exactly one metric unit apart, short vertical minor lines one unit apart in each band), about
  100k points; its spacing median must come out at 1.
- ``eq12``/``eq13``: pseudo-meshes traced with default parameters by `engine.placement.trace`,
  and ``eq12 s=0.35`` (``--size-scale 0.35``, about 110k points).

Prints one row per case: points, spacing samples, coverage probes, the median of 5 warm runs in
wall-clock and in CPU seconds (the machine is shared: CPU time is the steadier number), and the
measures (spacing median and unit-band share, coverage per family, alignment p95 in degrees,
median metric line length).
"""

import math
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from engine.fields import AnalyticField, h_eq11  # noqa: E402
from engine.pseudomesh import PseudoMesh  # noqa: E402
from engine.quality import pseudomesh_stats  # noqa: E402


def synthetic_eq12(eps=0.01, step=0.035):
    """Unit cells of eq12: major lines at ∫ dy / ((1 + eps) h) = k, minor lines h(y) apart."""
    y = np.linspace(0.0, 9.0, 400001)
    h = np.array([h_eq11(v) for v in y[::100]])
    h = np.interp(y, y[::100], h)
    inv = 1.0 / ((1.0 + eps) * h)
    F = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(y))])
    ys = np.interp(np.arange(0, int(F[-1]) + 1), F, y)
    lines, family = [], []
    for yk in ys:
        n = int(math.ceil(7.0 / (step * h_eq11(yk)))) + 1
        lines.append(np.c_[np.linspace(0.0, 7.0, n), np.full(n, yk)])
        family.append(0)
    for ya, yb in zip(ys[:-1], ys[1:]):
        hm = h_eq11(0.5 * (ya + yb))
        n = max(2, int(math.ceil(1.0 / step)) + 1)
        for x in np.arange(0.5 * hm, 7.0, hm):
            lines.append(np.c_[np.full(n, x), np.linspace(ya, yb, n)])
            family.append(1)
    pts = np.concatenate(lines)
    offsets = np.concatenate([[0], np.cumsum([len(l) for l in lines])])
    return PseudoMesh(pts, offsets, family, (0.0, 0.0, 7.0, 9.0), source={"name": "eq12"})


def run(name, pm, field, repeats=5):
    pseudomesh_stats(pm, field)  # warm-up (JIT cache load)
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        st = pseudomesh_stats(pm, field)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    sp, cov, al, fr = st["spacing"], st["coverage"], st["alignment"], st["fragmentation"]
    print(
        f"{name:15s} {pm.n_points:8d} {sp['samples']:8d} {cov['probes']:7d} "
        f"{statistics.median(times):8.3f} {statistics.median(cpu):8.3f} {sp['median']:7.3f} {sp['share_unit_band']:6.3f} "
        f"{cov['major']:6.4f} {cov['minor']:6.4f} {al['p95']:7.3f} {fr['median_line_length']:8.2f}"
    )
    return st


def main():
    print(
        f"{'case':15s} {'points':>8s} {'samples':>8s} {'probes':>7s} {'wall_s':>8s} {'cpu_s':>8s} "
        f"{'spacing':>7s} {'band':>6s} {'cov_M':>6s} {'cov_m':>6s} {'al_p95':>7s} {'len_med':>8s}"
    )
    field = AnalyticField("eq12")
    st = run("synthetic-eq12", synthetic_eq12(), field)
    assert abs(st["spacing"]["median"] - 1.0) < 0.01, st["spacing"]
    try:
        from engine.placement import trace
    except ImportError:
        print("(engine.placement.trace not available: traced cases skipped)")
        return 0
    for name, scale in (("eq12", 1.0), ("eq13", 1.0), ("eq12", 0.35)):
        f = AnalyticField(name, size_scale=scale)
        run(name if scale == 1.0 else f"{name} s={scale}", trace(f), f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
