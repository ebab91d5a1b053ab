"""Benchmarks of the Blender side (``make bench``): curve writing, Trace operator, glyphs.

Targets (issue 5): writing 1M curve points into Blender ≤ 1 s; the Trace operator on the MMG
supersonic case (Hessian of Mach, norm(f1)/f4) ≤ the engine's own time + 1 s (measured as the
operator's wall time minus the engine time of the same run, so machine load cancels); the "Metric
Glyphs" of 100k points evaluate ≤ 1 s. Warm numbers (numba cache filled by a first run),
median of several runs, printed as a table; exit code 1 if a target is missed.
"""

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from shared_data import shared_data_dir  # noqa: E402

DATA = shared_data_dir()


def load_addon():
    """This checkout's add-on, registered in the bpy module (scripts/addon_loader.py)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from addon_loader import load_addon as _load

    return _load("mpm-bench-user-")


def clear_scene(bpy):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    for coll in list(bpy.data.collections):
        bpy.data.collections.remove(coll)
    for blocks in (bpy.data.meshes, bpy.data.hair_curves):
        for b in list(blocks):
            blocks.remove(b)


def median_time(fn, runs):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def bench_curve_writing(pkg, bpy, np, runs=5):
    pm_mod = pkg.addon.numba_setup.engine("pseudomesh")
    rng = np.random.default_rng(0)
    n_lines, per = 20000, 50
    points = np.cumsum(rng.normal(size=(n_lines * per, 2)) * 1e-3, axis=0)
    pm = pm_mod.PseudoMesh(
        points,
        np.arange(0, n_lines * per + 1, per),
        (np.arange(n_lines) % 2).astype(np.int8),
        bbox=(points[:, 0].min(), points[:, 1].min(), points[:, 0].max(), points[:, 1].max()),
        anisotropy=rng.random(n_lines * per),
        arclength=np.arange(n_lines * per, dtype=float),
        sizes=np.ones((n_lines * per, 2)),
    )
    mesh = bpy.data.meshes.new("src")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    src = bpy.data.objects.new("src", mesh)
    bpy.context.scene.collection.objects.link(src)
    med, _ = median_time(lambda: pkg.addon.curves.write_pseudomesh(bpy.context.scene, src, pm), runs)
    clear_scene(bpy)
    return {
        "case": "write 1M curve points",
        "median_s": med,
        "target_s": 1.0,
        "ok": med <= 1.0,
        "detail": f"{n_lines} lines x {per} points",
    }


def bench_trace_operator(pkg, bpy, np, runs=3):
    path = DATA / "mmg_naca_supersonic" / "naca-multiSols.mesh"
    res = bpy.ops.metric_pseudomesh.import_metric(filepath=str(path), hessian_of="norm(f1)/f4", solution_name="mach")
    assert res == {"FINISHED"}
    s = bpy.context.scene.metric_pseudomesh
    s.compute_quality = False
    bpy.ops.metric_pseudomesh.trace()  # warm-up (compiles on a cold cache)
    op_times, overheads, cpu_times = [], [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        bpy.ops.metric_pseudomesh.trace()
        wall = time.perf_counter() - t0
        cpu_times.append(time.process_time() - c0)
        op_times.append(wall)
        overheads.append(wall - s.last_time)  # everything but the engine, in the same run
    op, over = statistics.median(op_times), statistics.median(overheads)
    eng = op - over
    lines, points = s.last_lines, s.last_points
    standalone, standalone_cpu, n_standalone = engine_standalone(pkg, path, runs=max(1, runs - 1))
    clear_scene(bpy)
    return {
        "case": "Trace operator, MMG supersonic",
        "median_s": op,
        "target_s": eng + 1.0,
        "ok": over <= 1.0,
        "detail": f"engine {eng:.2f} s inside the operator, add-on overhead {over:.3f} s "
        f"(read attributes, build the field, write curves); {lines} lines, {points} points; "
        f"CPU {statistics.median(cpu_times):.2f} s; engine alone on the file's float64 metric "
        f"{standalone:.2f} s, CPU {standalone_cpu:.2f} s ({n_standalone} points)",
    }


def engine_standalone(pkg, path, runs=2):
    """(median wall s, median CPU s, points) of engine.placement.trace on the file's float64 Hessian metric.

    CPU (process) time next to wall time: on a shared machine it is the fairer comparison.
    """
    engine = pkg.addon.numba_setup.engine
    field = engine("sources").load_source(str(path), hessian_of="norm(f1)/f4").to_field()
    placement = engine("placement")
    result, cpu = {}, []

    def run():
        c0 = time.process_time()
        result["pm"] = placement.trace(field)
        cpu.append(time.process_time() - c0)

    med, _ = median_time(run, runs)
    return med, statistics.median(cpu), result["pm"].n_points


def bench_glyphs(pkg, bpy, np, runs=5, n=100_000, resolution=32):
    rng = np.random.default_rng(1)
    xy = rng.random((n, 2)) * 100
    phi = rng.random(n) * np.pi
    h1 = 0.1 + rng.random(n)
    h2 = h1 * (1 + 3 * rng.random(n))
    c, s_ = np.cos(phi), np.sin(phi)
    l1, l2 = h1**-2, h2**-2
    tens = np.column_stack([l1 * c * c + l2 * s_ * s_, (l1 - l2) * c * s_, l1 * s_ * s_ + l2 * c * c])
    mesh = bpy.data.meshes.new("pts")
    mesh.vertices.add(n)
    co = np.zeros((n, 3), np.float32)
    co[:, :2] = xy
    mesh.vertices.foreach_set("co", co.ravel())
    attr = mesh.attributes.new("metric", "FLOAT_VECTOR", "POINT")
    attr.data.foreach_set("vector", tens.astype(np.float32).ravel())
    obj = bpy.data.objects.new("pts", mesh)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    s = bpy.context.scene.metric_pseudomesh
    s.glyph_resolution = resolution
    assert bpy.ops.metric_pseudomesh.add_glyphs() == {"FINISHED"}
    target = bpy.data.objects["pts glyphs"]
    bpy.context.evaluated_depsgraph_get()

    def evaluate():
        mesh.attributes["metric"].data.foreach_set("vector", tens.astype(np.float32).ravel())
        mesh.update()
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        return target.evaluated_get(dg)

    med, _ = median_time(evaluate, runs)
    ev = evaluate()
    count = ""
    if hasattr(ev, "evaluated_geometry"):
        geo = ev.evaluated_geometry()
        count = f"; {len(geo.curves.curves) if geo.curves else 0} ellipses"
    clear_scene(bpy)
    return {
        "case": f"glyphs, {n // 1000}k points",
        "median_s": med,
        "target_s": 1.0,
        "ok": med <= 1.0,
        "detail": f"resolution {resolution}{count}",
    }


def main():
    pkg = load_addon()
    import bpy
    import numpy as np

    clear_scene(bpy)
    rows = [bench_curve_writing(pkg, bpy, np), bench_glyphs(pkg, bpy, np), bench_trace_operator(pkg, bpy, np)]
    print(f"{'case':34s} {'median s':>9s} {'target s':>9s}  ok   detail")
    for r in rows:
        print(
            f"{r['case']:34s} {r['median_s']:9.3f} {r['target_s']:9.3f}  {'yes' if r['ok'] else 'NO '}  {r['detail']}"
        )
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
