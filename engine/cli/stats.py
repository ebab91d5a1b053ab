"""``python -m engine stats OUT.npz SOURCE``: quality of a pseudo-mesh, as JSON on stdout."""

import json
import os
import sys

from .source_options import add_source_arguments, field_from_args

HELP = "quality of a pseudo-mesh: spacing, coverage, alignment, crossings, cell density, fragmentation (JSON)"


def add_arguments(parser, measures=True):
    """The pseudo-mesh, its source and the measurement options (also used by ``report``, which
    takes every measure: ``measures=False`` leaves ``--measures`` out)."""
    from ..quality import DEFAULT_CUTOFF, DEFAULT_PROBES, DEFAULT_SAMPLE_STEP

    parser.add_argument("pseudomesh", metavar="OUT.npz", help="a pseudo-mesh written by `trace`")
    add_source_arguments(parser)
    # not given: the values the pseudo-mesh was traced with (its meta), else the sources' defaults
    parser.set_defaults(size_scale=None, eps=None)
    for action in parser._actions:
        if action.dest in ("size_scale", "eps") and action.help:
            action.help = action.help.split(" (default")[0] + " (default: as traced, from OUT.npz)"
    parser.add_argument(
        "--probes", type=int, default=DEFAULT_PROBES, help=f"about how many coverage probes (default {DEFAULT_PROBES})"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the coverage probes (default 0)")
    parser.add_argument(
        "--sample-step",
        type=float,
        default=DEFAULT_SAMPLE_STEP,
        metavar="X",
        help=f"metric units between spacing samples (default {DEFAULT_SAMPLE_STEP})",
    )
    parser.add_argument(
        "--cutoff",
        type=float,
        default=DEFAULT_CUTOFF,
        metavar="X",
        help=f"ignore spacing sides with no line within X metric units (default {DEFAULT_CUTOFF})",
    )
    parser.add_argument(
        "--isotropic",
        type=float,
        default=None,
        metavar="TAU",
        help="anisotropy below which a probe counts as isotropic (default: the pseudo-mesh's min_anisotropy)",
    )
    parser.add_argument("--indent", type=int, default=2, help="JSON indentation (default 2)")
    if measures:
        from ..quality import MEASURES

        parser.add_argument(
            "--measures",
            default=",".join(MEASURES),
            metavar="NAMES",
            help=f"comma-separated measures to take, of {', '.join(MEASURES)} (default: all; counts and "
            "fragmentation come with any)",
        )


def pseudomesh_and_field(args):
    """The pseudo-mesh of ``args.pseudomesh`` and its field; ``--size-scale`` and ``--eps`` not
    given are the ones it was traced with (its meta), when it was traced from this source."""
    from ..quality import load_pseudomesh

    pm = load_pseudomesh(args.pseudomesh)
    recorded = pm.source if pm.source.get("name") in (None, args.source, os.path.basename(args.source)) else {}
    if args.size_scale is None:
        args.size_scale = float(recorded.get("size_scale", 1.0))
    if args.eps is None:
        args.eps = float(recorded.get("eps", 0.01))
    return pm, field_from_args(args)


def measure_options(args):
    """The keyword options of :func:`engine.quality.pseudomesh_stats` from parsed arguments."""
    return dict(
        probes=args.probes,
        seed=args.seed,
        sample_step=args.sample_step,
        cutoff=args.cutoff,
        isotropic_threshold=args.isotropic,
    )


def run(args):
    from ..quality import pseudomesh_stats

    pm, field = pseudomesh_and_field(args)
    measures = [m.strip() for m in args.measures.split(",") if m.strip()]
    stats = pseudomesh_stats(pm, field, measures=measures, **measure_options(args))
    stats["pseudomesh"] = {"path": os.fspath(args.pseudomesh), "source": pm.source, "params": pm.params}
    json.dump(stats, sys.stdout, indent=args.indent if args.indent > 0 else None, allow_nan=False)
    sys.stdout.write("\n")
    return 0
