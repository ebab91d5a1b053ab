"""Side by side with VTK (issue 13 §1): ``vtkEvenlySpacedStreamlines2D`` against the engine.

    .venv/bin/python scripts/bench_peer_vtk.py [--runs 3] [--dsep 0.02 0.008] [--no-cli] [--json OUT]

Benchmark-only dependency: VTK from PyPI (``pip install vtk``; measured with vtk 9.7.2). It is
not in requirements.txt (the engine never needs it); it is the ``bench`` optional dependency in
pyproject.toml. Without it the script prints a message and exits 0.

The problem (the same for both): the vector field
v(x, y) = (−sin πx cos πy + 0.5, cos πx sin πy + 0.3) on [0, 1]², sampled at the nodes of a
201 × 201 grid.

- VTK: a ``vtkImageData`` with v as point vectors; Jobard–Lefer evenly spaced streamlines
  (RK2, VTK's default integrator), separating distance d_sep, in length units; one family.
- Engine: the same grid as a P1 metric (two triangles per cell), major eigenvector along v,
  target size d_sep across v and d_sep/1.01 along it; both families (``trace``, defaults).

VTK runs in a child process, one filter run per process (its ``Update()`` is timed there): the
filter has a memory bug (pyvista issues 1508 and 2334) and a second ``Update()`` in the same
process segfaulted here (d_sep 0.008 then 0.02), as did a first one after numba was imported.
The runs are interleaved with the engine's, so both see the same load.

Printed per d_sep: wall time (median of ``--runs`` after one warm-up), points, points/s, and the
spacing stats of ``engine.quality.pseudomesh_stats`` for both (VTK's polylines are measured as a
one-family pseudo-mesh against the same metric: spacing is in metric units, i.e. d_sep = 1).
CLI rows (unless ``--no-cli``): ``python -m engine trace`` on the metric written as Medit .mesh/.sol, end to end
in a fresh process (warm numba cache), next to the engine time that process reports.
Target: the engine's two families in no more time than VTK's one family.
"""

try:  # first, before numpy, numba and sys.path changes: vtkEvenlySpacedStreamlines2D has a
    # memory bug (pyvista issues 1508 and 2334: segfaults that depend on the process's state);
    # imported after them, it crashed in Update() here every time, imported first it does not
    import vtkmodules.all as _vtk
except ImportError:
    _vtk = None

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from fresh_process import fresh_process_env  # scripts/ is this script's folder

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
N = 201
ANISO = 1.01


def velocity(x, y):
    return (-np.sin(np.pi * x) * np.cos(np.pi * y) + 0.5, np.cos(np.pi * x) * np.sin(np.pi * y) + 0.3)


def grid_xy():
    g = np.linspace(0.0, 1.0, N)
    gx, gy = np.meshgrid(g, g)  # row j is y
    return gx.ravel(), gy.ravel()


def metric_rows(dsep):
    """(m11, m12, m22) at the grid nodes: eigenvector along v with size dsep/1.01, dsep across."""
    x, y = grid_xy()
    vx, vy = velocity(x, y)
    nrm = np.hypot(vx, vy)
    nrm[nrm == 0] = 1.0
    c, s = vx / nrm, vy / nrm
    l1 = (ANISO / dsep) ** 2  # along v (the major direction: the smaller size)
    l2 = (1.0 / dsep) ** 2  # across
    return np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])


def p1_field(dsep):
    from engine.fields import P1Field
    from engine.io import grid_triangles, grid_vertices

    verts = grid_vertices(N, N, (0.0, 0.0), (1.0 / (N - 1), 1.0 / (N - 1)))
    tris = grid_triangles(N, N)
    return P1Field(verts, tris, metric_rows(dsep), name=f"peer d_sep={dsep}")


def vtk_run(vtk, dsep):
    """VTK's evenly spaced streamlines; returns (seconds, list of (n, 2) polylines)."""
    img = vtk.vtkImageData()
    img.SetDimensions(N, N, 1)
    img.SetSpacing(1.0 / (N - 1), 1.0 / (N - 1), 1.0)
    img.SetOrigin(0.0, 0.0, 0.0)
    x, y = grid_xy()
    vx, vy = velocity(x, y)
    from vtk.util.numpy_support import numpy_to_vtk

    vec = np.ascontiguousarray(np.column_stack([vx, vy, np.zeros_like(vx)]))
    arr = numpy_to_vtk(vec, deep=True)
    arr.SetName("v")
    img.GetPointData().SetVectors(arr)
    f = vtk.vtkEvenlySpacedStreamlines2D()
    f.SetInputData(img)
    f.SetStartPosition(0.5, 0.5, 0.0)
    f.SetIntegrationStepUnit(1)  # LENGTH_UNIT: d_sep and steps in coordinates
    f.SetSeparatingDistance(dsep)
    f.SetSeparatingDistanceRatio(0.5)
    f.SetInitialIntegrationStep(0.2 * dsep)
    f.SetClosedLoopMaximumDistance(0.2 * dsep)
    f.SetMaximumNumberOfSteps(100000)
    f.SetComputeVorticity(False)
    # Update() in a new thread: its stack starts as fresh zeroed pages (the crashes depended on
    # the size of the environment and of argv, i.e. on what was left on the main thread's stack)
    box = {}

    def run():
        t0 = time.perf_counter()
        f.Update()
        box["dt"] = time.perf_counter() - t0

    th = threading.Thread(target=run)
    th.start()
    th.join()
    dt = box["dt"]
    out = f.GetOutput()
    from vtk.util.numpy_support import vtk_to_numpy

    pts = vtk_to_numpy(out.GetPoints().GetData())[:, :2] if out.GetNumberOfPoints() else np.zeros((0, 2))
    lines = out.GetLines()
    conn = vtk_to_numpy(lines.GetConnectivityArray()) if lines.GetNumberOfCells() else np.zeros(0, np.int64)
    offs = vtk_to_numpy(lines.GetOffsetsArray()) if lines.GetNumberOfCells() else np.zeros(1, np.int64)
    polys = [pts[conn[offs[i] : offs[i + 1]]] for i in range(len(offs) - 1) if offs[i + 1] - offs[i] >= 2]
    return dt, polys


def vtk_child(dsep, out):
    """In a child process (``--vtk-child``): one VTK run, its time and polylines into ``out`` (.npz)."""
    dt, polys = vtk_run(_vtk, dsep)
    sizes = np.array([len(q) for q in polys], np.int64)
    pts = np.concatenate(polys) if polys else np.zeros((0, 2))
    np.savez(out, seconds=dt, sizes=sizes, points=pts)


VTK_CRASHES = []  # d_sep of every VTK child that segfaulted (it is run again, at most 8 times)


def vtk_once(dsep, tmp):
    """One VTK run in a fresh child process: (seconds of Update(), list of (n, 2) polylines).
    A child that segfaults (VTK's bug, see above) is counted in VTK_CRASHES and run again."""
    out = os.path.join(tmp, "vtk.npz")
    for _ in range(8):
        r = subprocess.run([sys.executable, __file__, "--vtk-child", str(dsep), out], capture_output=True, cwd=ROOT)
        if r.returncode == 0:
            break
        if r.returncode != -11:
            raise RuntimeError(f"VTK child failed ({r.returncode}): {r.stderr.decode()[-2000:]}")
        VTK_CRASHES.append(dsep)
    else:
        raise RuntimeError(f"VTK segfaulted 8 times in a row at d_sep {dsep}")
    with np.load(out) as z:
        pts, sizes, dt = z["points"], z["sizes"], float(z["seconds"])
    return dt, np.split(pts, np.cumsum(sizes)[:-1]) if len(sizes) else []


def polylines_pseudomesh(polys, bbox):
    from engine.pseudomesh import PseudoMesh

    pts = np.concatenate(polys) if polys else np.zeros((0, 2))
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
    return PseudoMesh(pts, offsets, np.zeros(len(polys), np.int8), bbox)


def spacing_summary(st):
    sp = st["spacing"]
    return dict(median=sp["median"], band=sp["share_unit_band"], p10=sp["p10"], p90=sp["p90"])


def cli_run(field, dsep, tmp):
    """``python -m engine trace`` on the metric as Medit files in a fresh process: (wall, engine total)."""
    from engine.io.medit import write_mesh, write_sol

    mesh = os.path.join(tmp, f"peer{dsep}.mesh")
    if not os.path.exists(mesh):
        write_mesh(mesh, field.vertices, field.triangles)
        write_sol(mesh[:-5] + ".sol", [("metric", "tensor", field.tensors)])
    out = os.path.join(tmp, f"peer{dsep}.npz")
    env = fresh_process_env()
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "engine", "trace", mesh, "-o", out, "--quiet", "--max-cells", "1e9"],
        check=True,
        capture_output=True,
        cwd=ROOT,
        env=env,
    )
    wall = time.perf_counter() - t0
    with np.load(out) as z:
        meta = json.loads(str(z["meta"]))
    return wall, meta.get("timings", {}).get("total", float("nan"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--dsep", type=float, nargs="+", default=[0.02, 0.008])
    ap.add_argument("--no-cli", action="store_true", help="skip the CLI end-to-end rows")
    ap.add_argument("--json", help="also write the results as JSON here")
    ap.add_argument("--vtk-child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.vtk_child:
        vtk_child(float(args.vtk_child[0]), args.vtk_child[1])
        return 0
    if _vtk is None:
        print("bench_peer_vtk: VTK is not installed (pip install vtk; a benchmark-only dependency): skipped")
        return 0
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for dsep in args.dsep:
            field = p1_field(dsep)
            trace(field, max_cells=float("inf"))  # warm-up (numba cache, caches)
            vtk_once(dsep, tmp)
            ours, theirs = [], []
            for _ in range(args.runs):  # interleaved: both see the same load
                t0 = time.perf_counter()
                pm = trace(field, max_cells=float("inf"))
                ours.append(time.perf_counter() - t0)
                dt, polys = vtk_once(dsep, tmp)
                theirs.append(dt)
            st_ours = pseudomesh_stats(pm, field)
            st_vtk = pseudomesh_stats(polylines_pseudomesh(polys, field.bbox), field)
            n_vtk = int(sum(len(p) for p in polys))
            r = dict(
                engine=dict(
                    wall=statistics.median(ours),
                    runs=ours,
                    points=pm.n_points,
                    lines=pm.n_lines,
                    saturation=pm.timings.get("saturation"),
                    topology=pm.timings.get("topology"),
                    spacing=spacing_summary(st_ours),
                ),
                vtk=dict(
                    wall=statistics.median(theirs),
                    runs=theirs,
                    points=n_vtk,
                    lines=len(polys),
                    spacing=spacing_summary(st_vtk),
                ),
            )
            if not args.no_cli:
                cli_run(field, dsep, tmp)  # first: writes the files
                walls = [cli_run(field, dsep, tmp) for _ in range(max(1, args.runs))]
                r["cli"] = dict(
                    wall=statistics.median(w for w, _ in walls), engine_fresh=statistics.median(e for _, e in walls)
                )
            results[dsep] = r
    print(f"load {os.getloadavg()[0]:.2f}; median of {args.runs} interleaved runs")
    head = ("d_sep", "who", "families", "lines", "points", "wall s", "pts/s", "spacing med", "in band", "p10", "p90")
    print(" | ".join(f"{h:>11}" for h in head))
    for dsep, r in results.items():
        for who, fams in (("vtk", 1), ("engine", 2)):
            e = r[who]
            row = (
                dsep,
                who,
                fams,
                e["lines"],
                e["points"],
                f"{e['wall']:.3f}",
                f"{e['points'] / e['wall']:.0f}",
                f"{e['spacing']['median']:.3f}",
                f"{e['spacing']['band']:.3f}",
                f"{e['spacing']['p10']:.3f}",
                f"{e['spacing']['p90']:.3f}",
            )
            print(" | ".join(f"{str(v):>11}" for v in row))
        ratio = r["engine"]["wall"] / r["vtk"]["wall"]
        line = (
            f"d_sep {dsep}: engine (2 families) / VTK (1 family) = {ratio:.2f}x time; per point "
            f"{r['engine']['wall'] / r['engine']['points'] * 1e6:.1f} us vs {r['vtk']['wall'] / r['vtk']['points'] * 1e6:.1f} us"
        )
        if "cli" in r:
            line += (
                f"; CLI end to end {r['cli']['wall']:.2f} s (engine in that fresh process "
                f"{r['cli']['engine_fresh']:.2f} s)"
            )
        print(line + ("  [target met]" if ratio <= 1.0 else "  [target: <= 1.0x]"))
    if VTK_CRASHES:
        print(f"VTK segfaulted {len(VTK_CRASHES)} times (each run again in a new process): d_sep {VTK_CRASHES}")
    if args.json:
        Path(args.json).write_text(json.dumps({str(k): v for k, v in results.items()}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
