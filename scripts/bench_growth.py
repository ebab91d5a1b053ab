"""The spacing band on a clean metric whose sizes grow at a set rate (issue 15: where the raw
CFD bands fall).

    .venv/bin/python scripts/bench_growth.py [--betas 1.1 1.3 2 4 8] [--seeds 0 1] [--no-mmg]
                                             [--param seed_stride=0.25 --param min_line_length=0.1]

The shared CFD metrics lose their band where the metric's sizes grow fast (``stats``'
``spacing.by_growth``), but their fast growth comes with everything else of a recovered Hessian
(noise, rotating eigenvectors, coarse P1 triangles). This metric has the growth alone:

- on [0, 12·h_t] × [0, 1000·h0], the size along x is h_t = 0.1 (12 metric units), the size
  across is h_n(x) = h0 · β^(A·w(x)), w a triangle wave of period 6 units between 0 and 1,
  A = 3 units: along x, the size across grows by β per metric unit for 3 units, then shrinks
  for 3. The domain's ends are where h_n is largest (no line meets a wall where it is finest);
- h0 = h_t / (2·β^A), so h_n ≤ h_t / 2 everywhere: the lines along x are the minor family, the
  lines along y the major one, and there is no degenerate point; the domain is 1000 units
  across where the sizes are finest, 1000 / β^A where they are coarsest;
- the minor lines must end (where h_n grows) and begin (where it shrinks), a ladder of
  T-junctions; the major lines are straight and one unit apart, a control.

A grid field on 481 × 11 nodes (bilinear: M is exact at the nodes and linear along x between
them, which follows β^(A·w) to 0.3 % per cell at β = 8). Printed per β: the unit band of each
family (``stats``, mean over ``--seeds``), the lines, and MMG's edge band on the same metric
(MMG2D on the grid's triangles, ``hgrad`` −1, as ``bench_mmg_compare.py``). ``--param k=v``
traces with other parameters (the engine's names), to try a change on this metric.

Measured 2026-12-25 (seeds 0 and 1; README, "A clean metric with growth alone"): the minor
family's band falls with β as MMG's edge band does (β = 4: 79.9 and 78.7 %), since an element
a unit wide sees the size across it change β times. An ideal ladder of lines (every other line
ending where the gaps reach 2·d_p) would keep the lines' normal gaps within [d_p, 2·d_p]
whatever β, so part of the lines' loss is the tracer's: ``--param seed_stride=0.25 --param
min_line_length=0.1`` gains 7 points at β = 4 (and nothing on the CFD metrics).
"""

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

H_T = 0.1  # size along x (Euclidean)
ACROSS = 1000.0  # metric units across the domain where the sizes are finest
UNITS = 12  # metric length of the domain along x
AMPLITUDE = 3.0  # metric units over which the size across grows by β per unit
PERIOD = 6.0  # metric units: grow for AMPLITUDE, shrink for AMPLITUDE
NX, NY = 481, 11


def growth_field(beta):
    """The grid field of the module docstring for size growth ``beta`` per metric unit."""
    from engine.fields import GridField

    h0 = 0.5 * H_T / beta**AMPLITUDE
    x = np.linspace(0.0, UNITS * H_T, NX)
    y = np.linspace(0.0, ACROSS * h0, NY)
    w = 1.0 - np.abs(2.0 * (((x / H_T) / PERIOD + 0.5) % 1.0) - 1.0)  # 1 at the ends, 0 half a period in
    h_n = h0 * beta ** (AMPLITUDE * w)
    t = np.zeros((NY, NX, 3))
    t[..., 0] = 1.0 / H_T**2
    t[..., 2] = (1.0 / h_n**2)[None, :]
    return GridField(t, origin=(0.0, 0.0), spacing=(x[1] - x[0], y[1] - y[0]), name=f"growth {beta:g}")


def mmg_band(field):
    """MMG's share of edges in the unit band on ``field`` (its grid's triangles), or None
    without mmgpy."""
    try:
        import mmgpy  # noqa: F401
    except ImportError:
        return None
    from bench_mmg_compare import edge_lengths, mmg_mesh

    from engine.io import grid_triangles, grid_vertices
    from engine.quality import UNIT_BAND

    ny, nx = field.shape

    class Source:  # what mmg_mesh reads of a metric source
        vertices = grid_vertices(ny, nx, field.origin, field.spacing)
        triangles = grid_triangles(ny, nx)
        metric = field.tensors.reshape(-1, 3)

    _, length = edge_lengths(mmg_mesh(Source))
    return float(((length >= UNIT_BAND[0]) & (length <= UNIT_BAND[1])).mean())


def parse_params(items):
    out = {}
    for item in items or []:
        key, _, value = item.partition("=")
        try:
            out[key] = float(value) if value.lower() not in ("true", "false") else value.lower() == "true"
        except ValueError:
            raise SystemExit(f"--param {item!r}: expected NAME=NUMBER") from None
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--betas", type=float, nargs="+", default=[1.1, 1.3, 2.0, 4.0, 8.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--no-mmg", action="store_true", help="skip MMG's edge band")
    ap.add_argument("--param", action="append", metavar="NAME=VALUE", help="a trace parameter (repeatable)")
    args = ap.parse_args()
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    params = parse_params(args.param)
    print(f"trace parameters: {params or 'defaults'}; seeds {args.seeds}")
    print(f"{'beta':>6} | {'minor band':>10} | {'major band':>10} | {'lines':>6} | {'MMG edges':>9}")
    for beta in args.betas:
        field = growth_field(beta)
        rows = []
        for seed in args.seeds:
            pm = trace(field, seed=seed, max_cells=float("inf"), **params)
            fam = pseudomesh_stats(pm, field, measures="spacing")["spacing"]["per_family"]
            rows.append((fam["minor"]["share_unit_band"], fam["major"]["share_unit_band"], pm.n_lines))
        minor, major, lines = np.mean(rows, axis=0)
        mmg = None if args.no_mmg else mmg_band(field)
        mmg_text = "-" if mmg is None else f"{100 * mmg:.1f} %"
        print(f"{beta:6g} | {100 * minor:8.1f} % | {100 * major:8.1f} % | {lines:6.0f} | {mmg_text:>9}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
