"""The options that describe a metric source, shared by the commands that read one.

:func:`add_source_arguments` adds ``SOURCE`` and every option that shapes a 2-D metric (what to
read, Eq. 5, operations, interpolation, limits; their meaning: :mod:`engine.sources`);
:func:`field_from_args` turns them into a :class:`engine.fields.MetricField` through
:func:`engine.sources.load_field`; :func:`source_inputs` lists the files they read (no output may
be one of them). :func:`add_source3d_arguments` and :func:`field3d_from_args` do the same for the
3-D sources of ``surfaces`` (:mod:`engine.fields3d`).
"""

from ..params import LIMITS


def add_source_arguments(parser):
    """SOURCE positional and every metric-shaping option (see :mod:`engine.sources`)."""
    from ..fields import INTERPOLATIONS
    from ..hessian import GRID_METHODS, MESH_METHODS
    from ..sources import HMAX_REL, IMAGE_ERROR_REL, IMAGE_HMIN, IMAGE_SIGMA, MESH_ERROR_REL, MESH_HMIN_REL

    parser.add_argument(
        "source",
        metavar="SOURCE",
        help="a built-in metric (see `list`) or a file: .mesh(+.sol) .meshb(+.solb) .su2(+restart) .msh .pos .vtu .vtk .png .jpg",
    )
    parser.add_argument("--eps", type=float, default=0.01, help="anisotropy of eq12 (default 0.01)")
    parser.add_argument(
        "--size-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="multiply every target size by S (M/S^2): grows or shrinks the work",
    )
    g = parser.add_argument_group("what to read")
    g.add_argument(
        "--sol",
        metavar="FILE",
        help="solution file: .sol/.solb for a .mesh/.meshb (default: same stem), "
        "CSV/tab restart for a .su2 (default: solution_flow/restart_flow .csv/.dat beside it)",
    )
    g.add_argument("--metric-field", metavar="K", help="use tensor field K as the metric (Medit: f0, f1, ...)")
    g.add_argument(
        "--domain",
        metavar="EXPR",
        help="keep only the triangles where EXPR > 0 (mean of their corners), e.g. a signed wall distance "
        "to drop a solid body the mesh also covers (MMG supersonic: f6)",
    )
    g.add_argument(
        "--hessian-of",
        metavar="EXPR",
        help="metric from the Hessian of a field or expression, e.g. mach, Density, 'norm(f1)/f4'",
    )
    g.add_argument(
        "--hessian-method",
        choices=MESH_METHODS,
        default="lsq",
        help="meshes: quadratic least squares over vertex patches (lsq, default) or double L2 projection (l2)",
    )
    g.add_argument(
        "--image-hessian",
        choices=GRID_METHODS,
        default="gaussian",
        help="images: Gaussian derivatives (default) or finite differences",
    )
    g.add_argument(
        "--image-sigma",
        type=float,
        default=IMAGE_SIGMA,
        metavar="PX",
        help=f"images: Gaussian derivative scale in pixels (default {IMAGE_SIGMA:g})",
    )
    g = parser.add_argument_group("Hessian metric, paper Eq. 5 (L = largest side of the domain)")
    g.add_argument("--C", type=float, help="scale C of Eq. 5 (default 2/(9 eps))")
    g.add_argument(
        "--error",
        type=float,
        metavar="EPS",
        help=f"target interpolation error eps, C = 2/(9 eps) (default {MESH_ERROR_REL:g} x solution range "
        f"for meshes, {IMAGE_ERROR_REL:g} x range for images)",
    )
    g.add_argument(
        "--hmin",
        type=float,
        help=f"smallest size (default {MESH_HMIN_REL:g} L; images {IMAGE_HMIN:g} px); with --metric-field: clamp sizes",
    )
    g.add_argument(
        "--hmax", type=float, help=f"largest size (default {HMAX_REL:g} L); with --metric-field: clamp sizes"
    )
    g.add_argument(
        "--complexity",
        type=float,
        metavar="N",
        help="instead of C: L^p-normalise to complexity N = integral of sqrt(det M) (about N vertices)",
    )
    g.add_argument("--norm-order", type=float, default=1.0, metavar="P", help="p of the L^p normalisation (default 1)")
    g = parser.add_argument_group("metric operations")
    g.add_argument(
        "--smooth", type=int, default=0, metavar="N", help="Laplacian smoothing iterations, paper Eq. 14 (default 0)"
    )
    g.add_argument(
        "--relax", type=float, default=0.1, metavar="W", help="relaxation factor of the smoothing (default 0.1)"
    )
    g.add_argument(
        "--hgrad",
        type=float,
        nargs="?",
        const=1.3,
        default=None,
        metavar="H",
        help=(
            "MMG-style gradation, sizes grow by at most H per unit of the metric as read, before "
            "--size-scale S (H^S per unit of the traced metric; bare --hgrad: 1.3; default: none)"
        ),
    )
    g.add_argument(
        "--intersect", metavar="SOURCE2", help="intersect with the metric of another source (its own default choice)"
    )
    g.add_argument("--max-anisotropy", type=float, metavar="A", help="clamp the size ratio h2/h1 to at most A")
    g.add_argument(
        "--fix-spd", action="store_true", help="clamp the eigenvalues of non-SPD file tensors instead of failing"
    )
    g.add_argument(
        "--interpolation",
        choices=list(INTERPOLATIONS),
        default="linear",
        help="inside triangles/cells: term by term (linear, the paper's) or log-Euclidean (log)",
    )
    g = parser.add_argument_group("limits on the work (refused before it starts; raise them for bigger runs)")
    g.add_argument(
        "--max-pixels", type=float, metavar="N", help=f"largest image, in pixels (default {LIMITS['max_pixels']:.3g})"
    )
    g.add_argument(
        "--max-smooth-work",
        type=float,
        metavar="N",
        help=f"largest --smooth iterations x vertices (default {LIMITS['max_smooth_work']:.3g})",
    )
    g.add_argument(
        "--max-filter-work",
        type=float,
        metavar="N",
        help=f"largest image pixels x Gaussian taps 2*ceil(4 sigma)+1 (default {LIMITS['max_filter_work']:.3g})",
    )


def options_from_args(args):
    """The keyword options of :func:`engine.sources.load_source` found on an argparse namespace."""
    from ..sources import OPTION_DEFAULTS

    return {k: getattr(args, k, v) for k, v in OPTION_DEFAULTS.items()}


def field_from_args(args):
    """The field described by parsed CLI arguments (see :func:`add_source_arguments`)."""
    from ..sources import load_field

    return load_field(
        args.source,
        eps=getattr(args, "eps", 0.01),
        size_scale=getattr(args, "size_scale", 1.0),
        **options_from_args(args),
    )


def source_inputs(args):
    """Every file a command's source options read (SOURCE, its companion, --sol, --intersect)."""
    from ..fields import ANALYTIC
    from ..io import input_files

    files = []
    if args.source not in ANALYTIC:
        files += input_files(args.source, getattr(args, "sol", None))
    other = getattr(args, "intersect", None)
    if other and other not in ANALYTIC:
        files += input_files(other)
    return files


def add_source3d_arguments(parser):
    """SOURCE positional and the options of the 3-D sources."""
    from ..fields3d import DEFAULT_BOX

    parser.add_argument("source", metavar="SOURCE", help="'spherical' or a 3-D grid file (.npz, see engine.fields3d)")
    parser.add_argument(
        "--center",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("X", "Y", "Z"),
        help="centre of the spherical metric (default 0 0 0)",
    )
    parser.add_argument(
        "--hr",
        default="0.08+0.06*r",
        metavar="EXPR",
        help="radial size h_r(r) as an expression of r, Euclidean (default 0.08+0.06*r)",
    )
    parser.add_argument(
        "--h-theta",
        type=float,
        default=15.0,
        metavar="DEG",
        help="polar angular size in degrees: h_theta = r*DEG (default 15)",
    )
    parser.add_argument(
        "--h-phi",
        type=float,
        default=24.0,
        metavar="DEG",
        help="azimuthal angular size in degrees: h_phi = r*sin(theta)*DEG (default 24)",
    )
    parser.add_argument(
        "--bbox",
        type=float,
        nargs=6,
        default=DEFAULT_BOX,
        metavar="V",
        help="domain box of the spherical metric: xmin ymin zmin xmax ymax zmax (default -1 -1 -1 1 1 1)",
    )
    parser.add_argument(
        "--size-scale", type=float, default=1.0, metavar="S", help="multiply every target size by S (M/S^2)"
    )


def field3d_from_args(args):
    """The field described by parsed arguments (see :func:`add_source3d_arguments`)."""
    from ..fields3d import load_field3d

    return load_field3d(
        args.source,
        center=args.center,
        hr=args.hr,
        h_theta=args.h_theta,
        h_phi=args.h_phi,
        bbox=args.bbox,
        size_scale=args.size_scale,
    )
