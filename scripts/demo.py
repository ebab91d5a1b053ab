"""``make demo``: the add-on end to end, headless: eq13 metric → pseudo-mesh → glyphs → render.

1. loads the add-on from this checkout (as the package ``metric_pseudomesh``, in a throw-away
   Blender user directory: your Blender settings are not touched) and registers it;
2. Add Analytic Metric: an ``eq13`` grid mesh (10 cells per unit) with its ``metric`` attribute;
3. Trace Pseudo-Mesh through the operator: "eq13 major"/"eq13 minor" curves, degenerate curves;
4. Add Glyphs on a coarser eq13 grid beside it (the ellipses of the metric, half-axes 0.25·h_i);
5. saves ``out/demo.blend`` and renders ``out/demo.png`` with Cycles on the CPU.

Usage: python scripts/demo.py [--out DIR] [--resolution PX] [--samples N]
"""

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_addon():
    """This checkout's add-on, registered in the bpy module (scripts/addon_loader.py)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from addon_loader import load_addon as _load

    return _load("mpm-demo-user-")


def run(op, **kw):
    """Call an operator; stop with its report if it fails."""
    try:
        res = op(**kw)
    except RuntimeError as exc:
        sys.exit(f"error: {exc}")
    if res != {"FINISHED"}:
        sys.exit(f"error: {op.idname_py()} returned {res}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "out"), help="output directory (default out/)")
    parser.add_argument("--resolution", type=int, default=1400, help="longer image side in pixels")
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    pkg = load_addon()
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no demo.blend1 backups
    scene = bpy.context.scene
    s = scene.metric_pseudomesh

    run(bpy.ops.metric_pseudomesh.add_analytic_metric, metric="eq13", cells_per_unit=10)
    source = bpy.context.active_object
    t0 = time.perf_counter()
    s.line_width = 0.02
    run(bpy.ops.metric_pseudomesh.trace)
    print(
        f"traced {s.last_lines} lines, {s.last_points} points: engine {s.last_time:.2f} s, "
        f"operator {time.perf_counter() - t0:.2f} s (the first run compiles the engine)"
    )
    if s.last_spacing >= 0:
        print(
            f"spacing median {s.last_spacing:.3f} (metric units), {100 * s.last_spacing_band:.0f}% in "
            f"[1/√2, √2]; coverage major {100 * s.last_coverage_major:.1f}%, minor {100 * s.last_coverage_minor:.1f}%"
        )

    run(bpy.ops.metric_pseudomesh.add_analytic_metric, metric="eq13", cells_per_unit=2)
    coarse = bpy.context.active_object
    coarse.name = "eq13 coarse"
    coarse.location.x = 8.0
    s.glyph_scale = 0.5
    s.glyph_resolution = 48
    s.glyph_line_width = 0.02
    run(bpy.ops.metric_pseudomesh.add_glyphs)
    source.hide_render = True
    coarse.hide_render = True

    pkg.addon.render.setup_top_view(scene, [source, coarse], resolution=args.resolution, samples=args.samples)
    blend = out / "demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    scene.render.filepath = str(out / "demo.png")
    scene.render.image_settings.file_format = "PNG"
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    print(
        f"wrote {blend} and {out / 'demo.png'} (render {time.perf_counter() - t0:.1f} s, "
        f"total {time.perf_counter() - t_all:.1f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
