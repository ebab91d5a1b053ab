"""``python -m engine surfaces SOURCE -o OUT.npz``: 3-D tensor surfaces of a 3x3 metric (Fig. 13)."""

from .outputs import check_outputs
from .source_options import add_source3d_arguments, field3d_from_args

HELP = "3-D tensor surfaces of a 3x3 metric (.npz)"
FORMATS = (".npz",)


def add_arguments(parser):
    from ..surfaces import AXES, CUT_MODES, DEFAULTS

    parser.epilog = (
        "OUT.npz holds, per family k (0: smallest sizes, 2: largest): verts_k float64 (V, 3), "
        "faces_k int64 (F, 3) with normals along +e_k, surface_id_k int32 (F,); plus families, bbox "
        "and JSON strings params, source, timings and stats (per family: twist, curl, fit residual — "
        "how far from integrable —, surfaces, singular cells, unresolved edges)."
    )
    add_source3d_arguments(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUT.npz", help="output file (.npz)")
    parser.add_argument(
        "--resolution",
        type=int,
        default=DEFAULTS["resolution"],
        metavar="N",
        help="analysis-grid nodes along the longest side of the box (default 64)",
    )
    parser.add_argument(
        "--families",
        type=int,
        nargs="+",
        default=list(DEFAULTS["families"]),
        metavar="K",
        help="families to extract, among 0 1 2 (default all)",
    )
    parser.add_argument("--seed", type=int, default=DEFAULTS["seed"], help="random seed of the phase fit (default 0)")
    parser.add_argument(
        "--min-faces",
        type=int,
        default=DEFAULTS["min_faces"],
        metavar="F",
        help="drop surface fragments with fewer faces (default 8)",
    )
    parser.add_argument(
        "--cut", choices=CUT_MODES, default="none", help="cut away a half-space or an octant (default none)"
    )
    parser.add_argument("--cut-axis", choices=tuple(AXES), default="x", help="axis of the half-space cut (default x)")
    parser.add_argument(
        "--cut-origin",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="corner of the cut (default: the metric's centre, else the centre of the box)",
    )
    parser.add_argument(
        "--cut-signs",
        type=float,
        nargs=3,
        default=(1, 1, 1),
        metavar=("SX", "SY", "SZ"),
        help="which side is cut away, per axis (default + + +)",
    )
    parser.add_argument(
        "--save-grid",
        metavar="GRID.npz",
        default=None,
        help="also write the metric sampled on the analysis grid as a 3-D grid file",
    )


def run(args):
    from ..fields3d import sample_grid3d, save_grid3d
    from ..surfaces import cut_away, tensor_surfaces

    outputs = [args.output] + ([args.save_grid] if args.save_grid else [])
    check_outputs(outputs, FORMATS, [] if args.source == "spherical" else [args.source])
    field = field3d_from_args(args)
    result = tensor_surfaces(
        field, resolution=args.resolution, families=args.families, seed=args.seed, min_faces=args.min_faces
    )
    if args.cut != "none":
        origin = args.cut_origin
        if origin is None:
            origin = getattr(field, "center", None)
        if origin is None:
            origin = 0.5 * (result.bbox[:3] + result.bbox[3:])
        for f in result.families:
            f.verts, f.faces, f.surface_id = cut_away(
                f.verts, f.faces, f.surface_id, args.cut, origin, args.cut_axis, args.cut_signs
            )
        result.params.update(
            cut=args.cut,
            cut_axis=args.cut_axis,
            cut_origin=[float(v) for v in origin],
            cut_signs=[float(v) for v in args.cut_signs],
        )
    result.save_npz(args.output)
    if args.save_grid:
        save_grid3d(args.save_grid, sample_grid3d(field, result.params["grid_shape"]))
    for f in result.families:
        s = f.stats
        print(
            f"family {f.family}: {s['surfaces']} surfaces, {len(f.faces)} faces; twist rms "
            f"{_fmt(s['twist']['rms'])}, curl rms {_fmt(s['curl']['rms'])}, fit residual {_fmt(s.get('fit_relative'))} "
            f"(relative); {s['singular_cells']} singular cells, {s['unresolved_edges']} unresolved edges"
        )
    print(f"wrote {args.output} in {result.timings['total']:.2f} s")
    return 0


def _fmt(v):
    return "n/a" if v is None else f"{v:.3g}"
