"""Headless batch renders of the paper's Figures 5–13 through the add-on (issue 7).

    blender -b -P scripts/render_figures.py -- --figure N --out DIR [--resolution PX --samples S --quick]
    python scripts/render_figures.py --figure all --out DIR          (on the bpy module)

For each figure: builds its panels (engine results through the loaded add-on, see
scripts/figures/catalog.py), saves ``figN.blend`` (restyle it in Blender), renders ``figN.png``
with Cycles on the CPU (palette-compressed by Pillow afterwards), and writes ``figN.json``
(panel boxes in pixels, what each panel shows, timings). ``--figure all`` also renders the
README's hero image ``hero.png`` (eq13's pseudo-mesh, its glyphs and a legend) and its
``eq11_eq12.png`` (eq11 traced directly next to eq12), and writes the contact sheet
``contact_sheet.png`` (the paper's figures only); Fig. 12's leading-edge panel is also cut out as
``fig12_leading_edge.png`` (the README shows it large). ``--quick``: small images, few samples and every target size × 3
(fewer lines, same structure): what the tests render.

The house style (white background, orthographic camera fitted to the panels, thin dark lines,
major family dark blue, minor dark red, labels under the panels) is in scripts/figures/scene.py.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

DEFAULTS = dict(resolution=2000, samples=16, size_scale=1.0)
QUICK = dict(resolution=480, samples=4, size_scale=3.0)
PALETTE_COLORS = 48  # colours of the compressed PNGs of shaded figures (Fig. 13)


def script_args(argv):
    """The script's own arguments: those after ``--`` (``blender -b -P script -- ...``), else argv[1:]."""
    if "--" in argv:
        return argv[argv.index("--") + 1 :]
    return argv[1:]


def parse_args(args):
    from figures.catalog import EXTRAS, FIGURES

    ap = argparse.ArgumentParser(prog="render_figures.py", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--figure",
        default="all",
        help=f"figure number ({', '.join(map(str, FIGURES))}), {', '.join(EXTRAS)} (the README's "
        "images), a comma list, or 'all' (default: every figure and the README's images)",
    )
    ap.add_argument("--out", default=str(ROOT / "out" / "figures"), help="output directory (default out/figures)")
    ap.add_argument(
        "--resolution",
        type=int,
        help=f"longer image side in pixels (default {DEFAULTS['resolution']}, --quick {QUICK['resolution']})",
    )
    ap.add_argument(
        "--samples", type=int, help=f"Cycles samples (default {DEFAULTS['samples']}, --quick {QUICK['samples']})"
    )
    ap.add_argument("--quick", action="store_true", help="small, fast renders (tests): see the module docstring")
    ap.add_argument(
        "--colors",
        type=int,
        default=PALETTE_COLORS,
        help=f"0: keep Blender's RGB PNG; else palette PNGs (line art: a fixed palette; shaded: this many colours, default {PALETTE_COLORS})",
    )
    ap.add_argument("--no-blend", action="store_true", help="do not save the .blend files")
    ap.add_argument("--no-contact", action="store_true", help="with --figure all, skip the contact sheet")
    ap.add_argument(
        "--contact-only",
        action="store_true",
        help="only (re)make the contact sheet from the figN.png/figN.json already in --out",
    )
    a = ap.parse_args(args)
    if a.figure == "all":
        a.figures = list(FIGURES) + list(EXTRAS)
    else:
        try:
            a.figures = [x.strip() if x.strip() in EXTRAS else int(x) for x in a.figure.split(",") if x.strip()]
        except ValueError:
            ap.error(f"--figure: expected numbers, {', '.join(EXTRAS)} or 'all', got {a.figure!r}")
        bad = [n for n in a.figures if n not in FIGURES and n not in EXTRAS]
        if bad or not a.figures:
            ap.error(
                f"--figure: no figure {bad or a.figure!r}; there are {', '.join(map(str, FIGURES))} "
                f"and {', '.join(EXTRAS)}"
            )
    base = QUICK if a.quick else DEFAULTS
    a.opts = dict(base)
    if a.resolution is not None:
        if a.resolution < 64:
            ap.error("--resolution must be at least 64 pixels")
        a.opts["resolution"] = a.resolution
    if a.samples is not None:
        if a.samples < 1:
            ap.error("--samples must be at least 1")
        a.opts["samples"] = a.samples
    return a


def load_addon():
    """This checkout's add-on, registered in the bpy module (scripts/addon_loader.py)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from addon_loader import load_addon as _load

    return _load("mpm-figures-user-")


def compress_png(path, colors=PALETTE_COLORS, line_art=True):
    """Rewrite the PNG with a palette, no dithering: line art (``line_art``) snaps to the fixed
    palette of scene.line_art_palette (white, each ink colour at a few coverage levels, greys),
    which removes sampling speckle and shrinks files several times; shaded figures get an
    adaptive palette of ``colors`` colours. Returns the new size in bytes."""
    from figures.scene import line_art_palette
    from PIL import Image

    with Image.open(path) as im:
        rgb = im.convert("RGB")
    if line_art:
        pal = line_art_palette()
        pal_img = Image.new("P", (1, 1))
        pal_img.putpalette([v for rgb3 in pal for v in rgb3] + [255, 255, 255] * (256 - len(pal)))
        out = rgb.quantize(palette=pal_img, dither=Image.Dither.NONE)
    else:
        out = rgb.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out.save(path, optimize=True)
    return os.path.getsize(path)


def render_figure(number, opts, out, save_blend=True, colors=PALETTE_COLORS):
    """Build, save and render figure ``number``; returns its summary (also written as figN.json)."""
    import bpy
    from figures import cases, catalog

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups
    t0 = time.perf_counter()
    n_log = len(cases.LOG)
    build = catalog.FIGURES.get(number) or catalog.EXTRAS[number]
    fig = build(opts)
    t_build = time.perf_counter() - t0
    stem = out / figure_stem(number)
    t1 = time.perf_counter()
    if save_blend:
        bpy.ops.wm.save_as_mainfile(filepath=str(stem.with_suffix(".blend")))
    t_save = time.perf_counter() - t1
    scene = bpy.context.scene
    scene.render.filepath = str(stem.with_suffix(".png"))
    t1 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t_render = time.perf_counter() - t1
    png = stem.with_suffix(".png")
    size = compress_png(png, colors, line_art=not fig.lit) if colors else os.path.getsize(png)
    summary = {
        "figure": number,
        "doc": (build.__doc__ or "").strip(),
        "image": stem.with_suffix(".png").name,
        "size_px": list(fig.image_size()),
        "bytes": size,
        "options": opts,
        "mmg": cases.mmg_available(),
        "gmsh": cases.gmsh_available(),
        "panels": [
            {
                "label": p.label,
                "kind": p.kind,
                "box_px": list(b),
                "window": list(p.window),
                "families": list(p.families),
            }
            for p, b in zip(fig.panels, fig.pixel_boxes())
        ],
        "steps": [[what, round(dt, 3)] for what, dt in cases.LOG[n_log:]],
        "seconds": {
            "build": round(t_build, 2),
            "save_blend": round(t_save, 2),
            "render": round(t_render, 2),
            "total": round(time.perf_counter() - t0, 2),
        },
    }
    summary["crops"] = write_crops(number, png, fig.pixel_boxes())
    if getattr(fig, "legend", None):
        summary["legend"] = list(fig.legend)
    if getattr(fig, "counts", None):
        summary["counts"] = dict(fig.counts)
    with open(stem.with_suffix(".json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    s = summary["seconds"]
    print(
        f"{figure_stem(number)}: {summary['size_px'][0]}×{summary['size_px'][1]} px, {size / 1024:.0f} kB, "
        f"{len(fig.panels)} panels; build {s['build']:.1f} s, render {s['render']:.1f} s, "
        f"total {s['total']:.1f} s → {stem.with_suffix('.png')}",
        flush=True,
    )
    return summary


def figure_stem(number):
    """File stem of a figure: figN for the paper's, the name for the extras (hero, eq11_eq12)."""
    return f"fig{number}" if isinstance(number, int) else str(number)


CROPS = {12: [(0, "fig12_leading_edge.png")]}  # single panels the README shows large
LABEL_ROWS = 0.12  # the label band under a panel, as a share of the panel's height


def write_crops(number, png, boxes):
    """Cut the panels of CROPS[number] (with their label) out of the figure's PNG; their names."""
    from PIL import Image

    names = []
    for index, name in CROPS.get(number, ()):
        c0, r0, c1, r1 = boxes[index]
        with Image.open(png) as im:
            band = int(round(LABEL_ROWS * (r1 - r0)))
            im.crop((max(c0 - 4, 0), max(r0 - 4, 0), min(c1 + 4, im.width), min(r1 + band, im.height))).save(
                png.parent / name, optimize=True
            )
        names.append(name)
    return names


def contact_from_files(out, numbers):
    """The contact sheet of the figures whose figN.json is in ``out`` (no Blender needed)."""
    from figures.contact import contact_sheet

    summaries = []
    for n in numbers:
        if not isinstance(n, int):
            continue
        path = out / f"fig{n}.json"
        if path.is_file():
            with open(path) as fh:
                summaries.append(json.load(fh))
    if not summaries:
        print(f"error: no figN.json in {out}: render the figures first", file=sys.stderr)
        return 1
    path = contact_sheet(out, summaries)
    print(f"contact sheet: {path} ({os.path.getsize(path) / 1024:.0f} kB, {len(summaries)} figures)")
    return 0


def main(argv=None):
    args = parse_args(script_args(sys.argv if argv is None else argv))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    if args.contact_only:
        return contact_from_files(out, args.figures)
    pkg = load_addon()
    from figures import cases

    cases.set_engine(pkg.addon.numba_setup.engine)
    print(
        f"rendering figure(s) {', '.join(map(str, args.figures))} to {out} "
        f"({args.opts['resolution']} px, {args.opts['samples']} samples, size scale {args.opts['size_scale']:g}; "
        f"MMG {'available' if cases.mmg_available() else 'NOT available'}, "
        f"Gmsh {'available' if cases.gmsh_available() else 'NOT available'})",
        flush=True,
    )
    summaries = [
        render_figure(n, args.opts, out, save_blend=not args.no_blend, colors=args.colors) for n in args.figures
    ]
    if args.figure == "all" and not args.no_contact:
        from figures.contact import contact_sheet

        path = contact_sheet(out, [s for s in summaries if isinstance(s["figure"], int)])
        print(f"contact sheet: {path} ({os.path.getsize(path) / 1024:.0f} kB)")
    print(f"done in {time.perf_counter() - t_all:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
