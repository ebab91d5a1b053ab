"""``python -m engine info FILE``: the fields a metric/solution file holds, with ranges."""

import json

from ..params import LIMITS

HELP = "list the fields a metric/solution file holds, with ranges"


def add_arguments(parser):

    parser.add_argument("source", metavar="FILE", help="a metric/solution file")
    parser.add_argument("--sol", metavar="FILE", help="solution file (default: as for trace)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--max-pixels", type=float, metavar="N", help=f"largest image, in pixels (default {LIMITS['max_pixels']:.3g})"
    )


def _fmt_list(xs):
    return "(" + ", ".join(f"{x:.6g}" for x in xs) + ")" if len(xs) > 1 else f"{xs[0]:.6g}"


def run(args):
    from ..sources import source_info

    info = source_info(args.source, getattr(args, "sol", None), getattr(args, "max_pixels", None))
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    print(f"{info['path']}  [{info['format']}]")
    if "solution" in info:
        print(f"solution: {info['solution']}")
    counts = f"{info['vertices']} vertices"
    if "grid_shape" in info:
        ny, nx = info["grid_shape"]
        counts += f" ({nx} x {ny} pixel grid)"
    else:
        counts += f", {info['triangles']} triangles"
    print(counts)
    print("bbox: x %.6g .. %.6g, y %.6g .. %.6g" % (info["bbox"][0], info["bbox"][2], info["bbox"][1], info["bbox"][3]))
    for n in info.get("notes", []):
        print(f"note: {n}")
    print("fields:" if info["fields"] else "fields: (none)")
    for f in info["fields"]:
        line = f"  {f['name']:<28} {f['kind']:<7} {f['components']}"
        if "min" in f:
            line += f"  min {_fmt_list(f['min'])}  max {_fmt_list(f['max'])}"
        if f["nan"]:
            line += f"  NaN: {f['nan']}"
        if "sizes" in f:
            line += f"  sizes {f['sizes'][0]:.4g} .. {f['sizes'][1]:.4g}"
        if f.get("not_spd"):
            line += f"  not SPD: {f['not_spd']}"
        print(line)
    print(f"default metric: {info['default_metric'] or 'none (choose --metric-field or --hessian-of)'}")
    return 0
