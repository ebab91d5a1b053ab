"""The pseudo-mesh: the result of tracing, and its ``.npz`` file format.

Lines are polylines in Euclidean coordinates, stored CSR-style: line i is
``points[offsets[i]:offsets[i + 1]]``. ``family`` 0 = major (tangent to the eigenvector of the
largest eigenvalue, i.e. along the *smallest* target size h1), 1 = minor.

Per-vertex arrays (length P): ``anisotropy`` (λ1 − λ2)/(λ1 + λ2), ``sizes`` (h1, h2) Euclidean
target sizes (h1 ≤ h2), ``arclength`` metric arc length from the line's first point.
Per-line arrays (length L): ``family`` int8, ``stop_reason`` int8 (L, 2) why the line's first and
last ends stopped (:class:`engine.stops.StopReason`), ``line_origin`` int8 (0 ordinary seed,
1 separatrix). ``extras`` holds arrays other modules add (topology: ``degenerate_points`` ...).
"""

import json

import numpy as np

from .errors import EngineError
from .io.npz import json_entry, load_npz, save_npz
from .stops import STOP_LENGTH, STOP_REASONS

FAMILY_MAJOR, FAMILY_MINOR = 0, 1
ORIGIN_SEED, ORIGIN_SEPARATRIX = 0, 1

ENGINE_VERSION = "0.1.0"


class PseudoMesh:
    """Two families of tensor lines saturating a domain (see module docstring for arrays).

    Attributes: points, offsets, family, stop_reason, line_origin, anisotropy, sizes,
    arclength, bbox, params (dict), timings (dict, seconds), source (dict), extras (dict of
    arrays), messages (list of str: warnings for the user, e.g. "isotropic everywhere").
    """

    def __init__(
        self,
        points,
        offsets,
        family,
        bbox,
        stop_reason=None,
        line_origin=None,
        anisotropy=None,
        sizes=None,
        arclength=None,
        params=None,
        timings=None,
        source=None,
        extras=None,
        messages=None,
    ):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        self.offsets = np.ascontiguousarray(offsets, dtype=np.int64)
        self.family = np.ascontiguousarray(family, dtype=np.int8)
        L, P = len(self.family), len(self.points)
        self.bbox = np.asarray(bbox, dtype=np.float64).reshape(4)
        self.stop_reason = (
            np.full((L, 2), STOP_LENGTH, np.int8)
            if stop_reason is None
            else np.ascontiguousarray(stop_reason, dtype=np.int8).reshape(L, 2)
        )
        self.line_origin = (
            np.zeros(L, np.int8) if line_origin is None else np.ascontiguousarray(line_origin, dtype=np.int8)
        )
        self.anisotropy = np.full(P, np.nan) if anisotropy is None else np.asarray(anisotropy, np.float64)
        self.sizes = np.full((P, 2), np.nan) if sizes is None else np.asarray(sizes, np.float64).reshape(P, 2)
        self.arclength = np.full(P, np.nan) if arclength is None else np.asarray(arclength, np.float64)
        self.params = dict(params or {})
        self.timings = dict(timings or {})
        self.source = dict(source or {})
        self.extras = dict(extras or {})
        self.messages = list(messages or [])
        if len(self.offsets) != L + 1 or self.offsets[0] != 0 or self.offsets[-1] != P:
            raise EngineError("pseudo-mesh offsets must have L+1 entries from 0 to the number of points")

    # ------------------------------------------------------------------ access
    @property
    def n_lines(self):
        return len(self.family)

    @property
    def n_points(self):
        return len(self.points)

    def line(self, i):
        """Points (n, 2) of line i."""
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def lines(self, family=None):
        """Iterate over the point arrays of all lines (optionally of one family)."""
        for i in range(self.n_lines):
            if family is None or self.family[i] == family:
                yield self.line(i)

    def line_lengths_metric(self):
        """Metric length of every line (L,), from the per-vertex metric arc length."""
        ends = self.offsets[1:] - 1
        starts = self.offsets[:-1]
        return self.arclength[ends] - self.arclength[starts]

    def stop_counts(self):
        """{reason name: number of line ends} over both ends of all lines."""
        vals, counts = np.unique(self.stop_reason, return_counts=True)
        return {STOP_REASONS.get(int(v), str(v)): int(c) for v, c in zip(vals, counts)}

    def meta(self):
        """The JSON-serialisable description stored as ``meta`` in the npz."""
        return {
            "engine_version": ENGINE_VERSION,
            "source": self.source,
            "params": self.params,
            "timings": self.timings,
            "messages": self.messages,
            "counts": {
                "lines": self.n_lines,
                "points": self.n_points,
                "major_lines": int((self.family == 0).sum()),
                "minor_lines": int((self.family == 1).sum()),
            },
            "stop_reasons": self.stop_counts(),
        }

    def arrays(self):
        """All arrays of the npz schema, by name (``meta`` as a JSON string)."""
        out = {
            "points": self.points,
            "offsets": self.offsets,
            "family": self.family,
            "bbox": self.bbox,
            "stop_reason": self.stop_reason,
            "line_origin": self.line_origin,
            "anisotropy": self.anisotropy,
            "sizes": self.sizes,
            "arclength": self.arclength,
        }
        out.update(self.extras)
        out["meta"] = np.array(json.dumps(self.meta()))
        return out

    # ------------------------------------------------------------------ files
    def save_npz(self, path):
        """Write the npz (engine.io.npz) atomically."""
        save_npz(path, self.arrays())

    @classmethod
    def load_npz(cls, path):
        """Read a pseudo-mesh written by :meth:`save_npz` (errors name the file and the problem)."""
        z = load_npz(path, "pseudo-mesh", required=("points", "offsets", "family", "bbox"))
        names = set(z)
        meta = json_entry(z, "meta", path, default={})
        known = {
            "points",
            "offsets",
            "family",
            "bbox",
            "stop_reason",
            "line_origin",
            "anisotropy",
            "sizes",
            "arclength",
            "meta",
        }
        extras = {k: z[k] for k in sorted(names - known)}
        return cls(
            z["points"],
            z["offsets"],
            z["family"],
            z["bbox"],
            stop_reason=z.get("stop_reason"),
            line_origin=z.get("line_origin"),
            anisotropy=z.get("anisotropy"),
            sizes=z.get("sizes"),
            arclength=z.get("arclength"),
            params=meta.get("params"),
            timings=meta.get("timings"),
            source=meta.get("source"),
            extras=extras,
            messages=meta.get("messages"),
        )
