"""``python -m engine list``: the built-in analytic metrics, one per line (name, tab, what)."""

HELP = "list the built-in analytic metrics"


def add_arguments(parser):
    pass


def run(args):
    from ..fields import ANALYTIC

    for name, (_, text) in ANALYTIC.items():
        print(f"{name}\t{text}")
    return 0
