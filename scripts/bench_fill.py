"""Benchmark of the isotropic fill (issue 14): time and quality, inside / outside isotropic regions.

For each case (eq11, eq12, eq13, MMG supersonic and SU2 transonic raw Hessian metrics) the
pseudo-mesh is traced ``--runs`` times warm (median wall-clock seconds reported), then measured
with :func:`engine.quality.pseudomesh_stats` against the source field. Spacing samples and
coverage probes are split by the anisotropy of the true metric at the sample: "iso" where
(λ1 − λ2)/(λ1 + λ2) < τ (1e-3), "aniso" elsewhere. Prints one JSON line per case.

    python scripts/bench_fill.py [--isotropic fill|blank] [--runs 3] [--cases eq11,mmg]
"""

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from scripts.shared_data import shared_data_dir  # noqa: E402

BAND = (2**-0.5, 2**0.5)


def sources():
    from engine.cli.source_options import add_source_arguments, field_from_args
    from engine.fields import AnalyticField

    data = shared_data_dir()

    def cli_field(argv):
        p = argparse.ArgumentParser()
        add_source_arguments(p)
        return field_from_args(p.parse_args(argv))

    return {
        "eq11": lambda: AnalyticField("eq11"),
        "eq12": lambda: AnalyticField("eq12"),
        "eq13": lambda: AnalyticField("eq13"),
        "mmg": lambda: cli_field(
            [str(data / "mmg_naca_supersonic" / "naca-multiSols.mesh"), "--hessian-of", "norm(f1)/f4", "--domain", "f6"]
        ),
        "su2": lambda: cli_field(
            [str(data / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"), "--hessian-of", "mach"]
        ),
    }


def split_stats(st, field, tau=1e-3):
    """Spacing (median, band share) and coverage (per family) inside / outside isotropic areas."""
    from engine.eigen import anisotropy

    arr = st["arrays"]
    out = {}
    sxy, sp = arr["sample_xy"], arr["spacing"]
    a_s = anisotropy(field.metric(sxy)) if len(sxy) else np.zeros(0)
    pxy, pw, cov = arr["probe_xy"], arr["probe_weight"], arr["probe_covered"]
    a_p = anisotropy(field.metric(pxy))
    for key, ss, sp_sel in (("iso", a_s < tau, a_p < tau), ("aniso", a_s >= tau, a_p >= tau)):
        v = sp[ss].ravel()
        v = v[np.isfinite(v)]
        w = pw[sp_sel]
        d = {
            "spacing_n": int(len(v)),
            "spacing_median": round(float(np.median(v)), 4) if len(v) else None,
            "band": round(float(np.mean((v >= BAND[0]) & (v <= BAND[1]))), 4) if len(v) else None,
            "probe_share": round(float(w.sum() / pw.sum()), 4) if pw.sum() else 0.0,
        }
        for f, name in enumerate(("major", "minor")):
            d["cov_" + name] = round(float((w * cov[sp_sel, f]).sum() / w.sum()), 4) if w.sum() else None
        out[key] = d
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--isotropic", default=None)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cases", default="eq11,eq12,eq13,mmg,su2")
    args = ap.parse_args()
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    src = sources()
    for name in args.cases.split(","):
        field = src[name]()
        kw = {} if args.isotropic is None else {"isotropic": args.isotropic}
        pm = trace(field, **kw)
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            pm = trace(field, **kw)
            times.append(time.perf_counter() - t0)
        st = pseudomesh_stats(pm, field, details=True)
        row = {
            "case": name,
            "isotropic": args.isotropic,
            "time": round(statistics.median(times), 3),
            "lines": pm.n_lines,
            "points": pm.n_points,
            "spacing_median": st["spacing"]["median"],
            "band": st["spacing"]["share_unit_band"],
            "cov_major": st["coverage"]["major"],
            "cov_minor": st["coverage"]["minor"],
        }
        row.update(split_stats(st, field))
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
