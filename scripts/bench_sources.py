"""End-to-end benchmark of the real metric sources (issue 3, §6): read, Hessian, metric, trace.

Cases (files in ../shared/data, default source options of engine.sources unless noted), with
the issue's targets (warm, seconds):

    mmg           MMG supersonic NACA 0012, --hessian-of "norm(f1)/f4"            <= 5
    mmg-s10       the same after --smooth 10 --relax 0.1                          <= 5
    su2           SU2 transonic NACA 0012, Hessian of the derived Mach number     <= 3
    riemann       Riemann portrait, Hessian of the grey levels                    <= 60
    riemann-s10   the same after --smooth 10 --relax 0.1                          <= 20
    riemann-s100  the same after --smooth 100 --relax 0.1                         <= 20

Each case runs once to warm up (numba caches), then ``--repeats`` times; the table gives the
median of each phase: read (file → SourceData), metric (Hessian, Eq. 5, operations), field
(P1Field/GridField construction), trace (engine.placement.trace with default parameters) and
total (wall seconds), and cpu (CPU seconds of this process, all threads: on a shared machine
wall time is inflated by other jobs; the load average is printed first). With ``--stats`` the last pseudo-mesh of each case is measured by engine.quality
(spacing and coverage; probes in isotropic regions are left out by the stats themselves).

Usage: python scripts/bench_sources.py [--cases mmg,su2] [--repeats 3] [--stats] [--no-trace]
"""

import argparse
import json
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

from engine.io import read_source  # noqa: E402
from engine.sources import load_source  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "scripts"))
from shared_data import shared_data_dir  # noqa: E402

DATA = str(shared_data_dir())
MMG = os.path.join(DATA, "mmg_naca_supersonic", "naca-multiSols.mesh")
SU2 = os.path.join(DATA, "su2_naca0012_transonic", "mesh_NACA0012_inv.su2")
RIEMANN = os.path.join(DATA, "riemann_portrait", "Georg_Friedrich_Bernhard_Riemann.jpeg")

CASES = {
    "mmg": (MMG, dict(hessian_of="norm(f1)/f4"), 5.0),
    "mmg-s10": (MMG, dict(hessian_of="norm(f1)/f4", smooth=10, relax=0.1), 5.0),
    "su2": (SU2, dict(), 3.0),
    "riemann": (RIEMANN, dict(), 60.0),
    "riemann-s10": (RIEMANN, dict(smooth=10, relax=0.1), 20.0),
    "riemann-s100": (RIEMANN, dict(smooth=100, relax=0.1), 20.0),
}


def run_once(path, options, do_trace):
    t = {}
    t0 = time.perf_counter()
    data = read_source(path)
    t["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ms = load_source(data, **options)
    t["metric"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    field = ms.to_field()
    t["field"] = time.perf_counter() - t0
    pm = None
    if do_trace:
        from engine.placement import trace

        t0 = time.perf_counter()
        pm = trace(field)
        t["trace"] = time.perf_counter() - t0
    t["total"] = sum(t.values())
    return t, field, pm


def timed_once(path, options, do_trace):
    """run_once plus the CPU time of this process (all threads) as ``cpu``."""
    c0 = time.process_time()
    t, field, pm = run_once(path, options, do_trace)
    t["cpu"] = time.process_time() - c0
    return t, field, pm


def stats_line(pm, field):
    """Spacing (median, share in the unit band) and coverage outside / inside isotropic regions."""
    from engine.quality import pseudomesh_stats

    st = pseudomesh_stats(pm, field)
    sp, cov = st["spacing"], st["coverage"]
    aniso, iso = cov["anisotropic"], cov["isotropic"]
    return json.dumps(
        {
            "spacing_median": sp.get("median"),
            "spacing_unit_band": sp.get("share_unit_band"),
            "coverage_outside_iso": [aniso["major"], aniso["minor"]],
            "coverage_inside_iso": [iso["major"], iso["minor"]],
            "iso_probe_share": iso["probes"] / max(cov["probes"], 1),
        }
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per case after the warm-up (default 3)")
    ap.add_argument("--stats", action="store_true", help="also report engine.quality spacing/coverage")
    ap.add_argument("--no-trace", action="store_true", help="time read + metric + field only")
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    for c in names:
        if c not in CASES:
            ap.error(f"unknown case {c!r}")
    phases = ["read", "metric", "field"] + ([] if args.no_trace else ["trace"]) + ["total", "cpu"]
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs")
    print(f"{'case':13s} " + " ".join(f"{p:>8s}" for p in phases) + f" {'target':>7s} {'lines':>7s} {'points':>8s}")
    for name in names:
        path, options, target = CASES[name]
        run_once(path, options, not args.no_trace)  # warm-up
        runs = []
        for _ in range(args.repeats):
            t, field, pm = timed_once(path, options, not args.no_trace)
            runs.append(t)
        med = {p: statistics.median(r[p] for r in runs) for p in phases}
        lines = f"{pm.n_lines:7d} {pm.n_points:8d}" if pm is not None else ""
        ok = "" if args.no_trace else ("ok" if med["total"] <= target else "SLOW")
        print(f"{name:13s} " + " ".join(f"{med[p]:8.2f}" for p in phases) + f" {target:7.0f} {lines} {ok}", flush=True)
        if args.stats and pm is not None:
            print("   stats: " + stats_line(pm, field), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
