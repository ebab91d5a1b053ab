"""Why a line end stopped: :class:`StopReason`, the codes of the ``stop_reason`` array.

Each line of a pseudo-mesh has two ends (``stop_reason`` int8 (L, 2): the end at the start of
its polyline, then the end at its last point), and each end has one code, as Teem's fiber stop
reasons. The values are stable: they go into files (``.npz``, ``.vtk`` cell data), so a code is
never renumbered; new reasons get new numbers.

====  ==============  ===========================================================================
code  name            the end
====  ==============  ===========================================================================
0     ``domain``      left the domain (ends on its boundary)
1     ``anisotropy``  the anisotropy (λ1 − λ2)/(λ1 + λ2) fell below ``min_anisotropy`` (isotropic
                      point, region or curve; also a singularity of the isotropic fill)
2     ``proximity``   came (and stayed) closer than d_p to a same-family line, or would have
                      crossed one (a "hanging node")
3     ``loop``        closed on itself
4     ``length``      reached ``max_length`` (metric) or ``max_points`` points
5     ``cancelled``   the caller cancelled (reserved: :func:`engine.placement.trace` raises
                      :class:`engine.errors.Cancelled` and returns no partial pseudo-mesh)
6     ``direction``   the eigenvector turned abruptly within a step (crossed a degenerate curve)
7     ``step``        the adaptive step underflowed (field too rough)
8     ``seed_end``    the start of a separatrix: the degenerate point it was seeded from (until
                      issue 12 reported as ``anisotropy``)
9     ``store_full``  the item store filled up during the step (until issue 12 reported as
                      ``length``)
====  ==============  ===========================================================================

A seed that makes no line has a :class:`SeedRejection` instead; a pseudo-mesh counts them by
reason in ``timings["seeds_rejected"]`` ({name: count}), next to ``timings["seeds_popped"]``.
Counted are the seeds popped from the heap and the separatrix starts, once each, when they are
dropped (a popped seed whose priority got worse goes back into the heap and is not dropped
yet); candidates filtered before they enter the heap (isotropic, outside, already covered) are
not seeds and are not counted, which is why ``isotropic`` is rare:

====  ==============  ===========================================================================
code  name            the seed
====  ==============  ===========================================================================
0     ``outside``     lies outside the domain (also: a separatrix seed with no direction)
1     ``isotropic``   the anisotropy there is below ``min_anisotropy`` (no direction to follow)
2     ``too_close``   a same-family line is nearer than ``d_accept`` (the common case)
3     ``too_short``   its line came out shorter than ``min_line_length`` (or, with an end on the
                      domain boundary, than ``min_boundary_line_length``) and was removed
====  ==============  ===========================================================================

numba kernels use the plain ``int`` constants below (``STOP_DOMAIN``, ``REJECT_OUTSIDE`` ...),
frozen as globals.
"""

from enum import IntEnum


class StopReason(IntEnum):
    DOMAIN = 0
    ANISOTROPY = 1
    PROXIMITY = 2
    LOOP = 3
    LENGTH = 4
    CANCELLED = 5
    DIRECTION = 6
    STEP = 7
    SEED_END = 8
    STORE_FULL = 9


STOP_DOMAIN = int(StopReason.DOMAIN)
STOP_ANISOTROPY = int(StopReason.ANISOTROPY)
STOP_PROXIMITY = int(StopReason.PROXIMITY)
STOP_LOOP = int(StopReason.LOOP)
STOP_LENGTH = int(StopReason.LENGTH)
STOP_CANCELLED = int(StopReason.CANCELLED)
STOP_DIRECTION = int(StopReason.DIRECTION)
STOP_STEP = int(StopReason.STEP)
STOP_SEED_END = int(StopReason.SEED_END)
STOP_STORE_FULL = int(StopReason.STORE_FULL)

# code -> name, as counted by PseudoMesh.stop_counts and shown by the report
STOP_REASONS = {int(reason): reason.name.lower() for reason in StopReason}


class SeedRejection(IntEnum):
    OUTSIDE = 0
    ISOTROPIC = 1
    TOO_CLOSE = 2
    TOO_SHORT = 3


REJECT_OUTSIDE = int(SeedRejection.OUTSIDE)
REJECT_ISOTROPIC = int(SeedRejection.ISOTROPIC)
REJECT_TOO_CLOSE = int(SeedRejection.TOO_CLOSE)
REJECT_TOO_SHORT = int(SeedRejection.TOO_SHORT)
N_REJECT = len(SeedRejection)
SEED_REJECTIONS = {int(reason): reason.name.lower() for reason in SeedRejection}
