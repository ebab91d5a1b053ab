"""Writing a pseudo-mesh: ``.npz`` (the native format), ``.vtk`` (ParaView), ``.svg``/``.png`` (quick looks).

:func:`write_pseudomesh(pm, path)` chooses the format by the file extension (case-insensitive).
Every file is written atomically (:func:`engine.io.atomic.write_atomic`): a failed write leaves
nothing behind and never a half-written file.

- ``.npz``: :meth:`PseudoMesh.save_npz` (schema in :mod:`engine.pseudomesh`).
- ``.vtk``: legacy VTK 4.2 POLYDATA (binary by default, ``binary=False`` for ASCII). Points are
  (x, y, 0) in the pseudo-mesh's Euclidean coordinates; one LINES cell per line, in line order.
  Cell data: ``family`` (0 major, 1 minor), ``line_origin``, ``stop_start``/``stop_end`` (stop
  reasons of the two ends, :class:`engine.stops.StopReason`). Point data: ``anisotropy``
  ((λ1 − λ2)/(λ1 + λ2)), ``arclength`` (metric arc length from the line's start), ``h1``/``h2``
  (Euclidean target sizes); arrays that are entirely NaN (not computed) are left out.
- ``.svg``/``.png``: the lines seen from above, y up, aspect kept, white background, major lines
  in dark blue and minor lines in dark orange (:data:`FAMILY_COLOURS`), thin strokes. ``size``
  is the longer side in pixels.
"""

import io
import os

import numpy as np

from .errors import EngineError
from .io.atomic import write_atomic

FAMILY_COLOURS = ("#1f3d99", "#c0501a")  # major (family 0), minor (family 1)
BACKGROUND = "#ffffff"
DEFAULT_SIZE = 1600  # pixels on the longer side of a picture
DEFAULT_LINE_WIDTH = 1.0  # pixels


def supported_extensions():
    """The output extensions :func:`write_pseudomesh` understands, e.g. ``('.npz', ...)``."""
    return tuple(_WRITERS)


def write_pseudomesh(pm, path, **options):
    """Write pseudo-mesh ``pm`` to ``path``, the format chosen by its extension.

    Options: ``binary`` (vtk, default True); ``size`` (svg/png, longer side in pixels, default
    1600); ``line_width`` (svg/png, pixels, default 1). Raises :class:`EngineError` for an
    unknown extension (naming the supported ones) or an unwritable path.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    writer = _WRITERS.get(ext)
    if writer is None:
        got = f"extension {ext!r}" if ext else "no extension"
        raise EngineError(f"{path}: cannot write a pseudo-mesh with {got}; supported: {', '.join(_WRITERS)}")
    allowed = _OPTIONS[ext]
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise EngineError(
            f"{path}: option(s) {', '.join(unknown)} do not apply to {ext} output"
            + (f" (it takes {', '.join(sorted(allowed))})" if allowed else "")
        )
    writer(pm, path, **options)
    return path


# ----------------------------------------------------------------------------------------------
# npz
# ----------------------------------------------------------------------------------------------
def write_npz(pm, path):
    """The native format (see :mod:`engine.pseudomesh`)."""
    pm.save_npz(path)


# ----------------------------------------------------------------------------------------------
# legacy VTK
# ----------------------------------------------------------------------------------------------
def vtk_bytes(pm, binary=True):
    """The legacy VTK POLYDATA file of ``pm`` as bytes (see the module docstring)."""
    P, L = pm.n_points, pm.n_lines
    out = io.BytesIO()
    kind = b"BINARY" if binary else b"ASCII"
    title = (
        f"Metric Pseudo-Mesh: {L} tensor lines ({int((pm.family == 0).sum())} major, "
        f"{int((pm.family == 1).sum())} minor)"
    )
    out.write(
        b"# vtk DataFile Version 4.2\n"
        + title.encode("ascii", "replace")[:255]
        + b"\n"
        + kind
        + b"\nDATASET POLYDATA\n"
    )
    xyz = np.zeros((P, 3))
    xyz[:, :2] = pm.points
    out.write(f"POINTS {P} double\n".encode())
    _vtk_array(out, xyz, ">f8", binary, per_line=3)
    counts = np.diff(pm.offsets)
    cells = np.empty(L + P, np.int64)
    starts = pm.offsets[:-1] + np.arange(L)  # position of each cell's count
    cells[starts] = counts
    mask = np.ones(L + P, bool)
    mask[starts] = False
    cells[mask] = np.arange(P)
    out.write(f"LINES {L} {L + P}\n".encode())
    if binary:
        out.write(cells.astype(">i4").tobytes())
        out.write(b"\n")
    else:
        for i in range(L):
            out.write((" ".join(map(str, cells[starts[i] : starts[i] + counts[i] + 1])) + "\n").encode())
    cell_arrays = [
        ("family", pm.family),
        ("line_origin", pm.line_origin),
        ("stop_start", pm.stop_reason[:, 0]),
        ("stop_end", pm.stop_reason[:, 1]),
    ]
    out.write(f"CELL_DATA {L}\n".encode())
    _vtk_attributes(out, [(n, np.asarray(v).astype(np.int64)) for n, v in cell_arrays], binary)
    point_arrays = [
        ("anisotropy", pm.anisotropy),
        ("arclength", pm.arclength),
        ("h1", pm.sizes[:, 0]),
        ("h2", pm.sizes[:, 1]),
    ]
    point_arrays = [(n, np.asarray(v, np.float64)) for n, v in point_arrays if len(v) and not np.isnan(v).all()]
    if point_arrays:
        out.write(f"POINT_DATA {P}\n".encode())
        _vtk_attributes(out, point_arrays, binary)
    return out.getvalue()


def _vtk_attributes(out, arrays, binary):
    """The first array as the active SCALARS, the others in a FIELD block (VTK's readers load
    every FIELD array, but only the first SCALARS unless told otherwise)."""

    def vtk_type(values):
        return ("int", ">i4") if values.dtype.kind in "iub" else ("double", ">f8")

    name, values = arrays[0]
    tname, dtype = vtk_type(values)
    out.write(f"SCALARS {name} {tname} 1\nLOOKUP_TABLE default\n".encode())
    _vtk_array(out, values, dtype, binary)
    if len(arrays) > 1:
        out.write(f"FIELD FieldData {len(arrays) - 1}\n".encode())
        for name, values in arrays[1:]:
            tname, dtype = vtk_type(values)
            out.write(f"{name} 1 {len(values)} {tname}\n".encode())
            _vtk_array(out, values, dtype, binary)


def _vtk_array(out, values, dtype, binary, per_line=9):
    """Write ``values`` as big-endian binary or as ASCII, ``per_line`` numbers a line."""
    values = np.asarray(values)
    if binary:
        out.write(np.ascontiguousarray(values, dtype=dtype).tobytes())
        out.write(b"\n")
        return
    flat = values.reshape(-1).tolist()  # Python numbers: repr is the shortest exact form
    for k in range(0, len(flat), per_line):
        out.write((" ".join(map(repr, flat[k : k + per_line])) + "\n").encode())


def write_vtk(pm, path, binary=True):
    """Legacy VTK POLYDATA lines with cell array ``family`` (see the module docstring)."""
    data = vtk_bytes(pm, binary=binary)
    write_atomic(path, lambda f: f.write(data))


# ----------------------------------------------------------------------------------------------
# pictures
# ----------------------------------------------------------------------------------------------
class _PictureFrame:
    """Maps Euclidean (x, y) to picture pixels (u, v): y up, aspect kept, a small margin."""

    def __init__(self, bbox, size):
        x0, y0, x1, y1 = (float(v) for v in bbox)
        w, h = x1 - x0, y1 - y0
        if not (np.isfinite([w, h]).all() and max(w, h) > 0):
            w = h = 1.0
        w, h = max(w, 1e-12 * max(w, h)), max(h, 1e-12 * max(w, h))
        size = int(size)
        if size < 16:
            raise EngineError(f"picture size must be at least 16 pixels, got {size}")
        self.margin = max(2, size // 100)
        inner = size - 2 * self.margin
        self.scale = inner / max(w, h)
        self.width = int(round(w * self.scale)) + 2 * self.margin
        self.height = int(round(h * self.scale)) + 2 * self.margin
        self.x0, self.y1 = x0, y0 + h

    def pixels(self, xy):
        u = self.margin + (xy[:, 0] - self.x0) * self.scale
        v = self.margin + (self.y1 - xy[:, 1]) * self.scale
        return np.stack([u, v], axis=1)


def _picture_bbox(pm):
    if pm.n_points and np.isfinite(pm.bbox).all() and pm.bbox[2] >= pm.bbox[0] and pm.bbox[3] >= pm.bbox[1]:
        lo = np.minimum(pm.bbox[:2], pm.points.min(axis=0))
        hi = np.maximum(pm.bbox[2:], pm.points.max(axis=0))
        return (lo[0], lo[1], hi[0], hi[1])
    if pm.n_points:
        lo, hi = pm.points.min(axis=0), pm.points.max(axis=0)
        return (lo[0], lo[1], hi[0], hi[1])
    return tuple(pm.bbox) if np.isfinite(pm.bbox).all() else (0.0, 0.0, 1.0, 1.0)


def svg_text(pm, size=DEFAULT_SIZE, line_width=DEFAULT_LINE_WIDTH):
    """The SVG picture of ``pm`` as a string: one ``<polyline>`` per line, grouped by family."""
    frame = _PictureFrame(_picture_bbox(pm), size)
    uv = frame.pixels(pm.points) if pm.n_points else np.zeros((0, 2))
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{frame.width}" height="{frame.height}" '
        f'viewBox="0 0 {frame.width} {frame.height}">\n',
        f"<title>pseudo-mesh: {pm.n_lines} lines, {pm.n_points} points</title>\n",
        f'<rect width="100%" height="100%" fill="{BACKGROUND}"/>\n',
    ]
    names = ("major", "minor")
    for fam in (0, 1):
        parts.append(
            f'<g id="{names[fam]}" fill="none" stroke="{FAMILY_COLOURS[fam]}" '
            f'stroke-width="{line_width:g}" stroke-linejoin="round" stroke-linecap="round">\n'
        )
        for i in np.flatnonzero(pm.family == fam):
            seg = uv[pm.offsets[i] : pm.offsets[i + 1]]
            if len(seg) < 2:
                continue
            coords = " ".join(f"{u:.2f},{v:.2f}" for u, v in seg)
            parts.append(f'<polyline points="{coords}"/>\n')
        parts.append("</g>\n")
    parts.append("</svg>\n")
    return "".join(parts)


def write_svg(pm, path, size=DEFAULT_SIZE, line_width=DEFAULT_LINE_WIDTH):
    """SVG quick look (see the module docstring)."""
    data = svg_text(pm, size=size, line_width=line_width).encode("utf-8")
    write_atomic(path, lambda f: f.write(data))


def png_bytes(pm, size=DEFAULT_SIZE, line_width=DEFAULT_LINE_WIDTH):
    """The PNG picture of ``pm`` (matplotlib's Agg canvas, antialiased) as bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    frame = _PictureFrame(_picture_bbox(pm), size)
    dpi = 100.0
    fig = Figure(figsize=(frame.width / dpi, frame.height / dpi), dpi=dpi, facecolor=BACKGROUND)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(0, frame.width)
    ax.set_ylim(frame.height, 0)  # pixel rows grow downwards; frame.pixels flips y
    uv = frame.pixels(pm.points) if pm.n_points else np.zeros((0, 2))
    width_pt = line_width * 72.0 / dpi
    for fam in (0, 1):
        lines = [
            uv[pm.offsets[i] : pm.offsets[i + 1]]
            for i in np.flatnonzero(pm.family == fam)
            if pm.offsets[i + 1] - pm.offsets[i] >= 2
        ]
        if lines:
            ax.add_collection(
                LineCollection(
                    lines, colors=FAMILY_COLOURS[fam], linewidths=width_pt, capstyle="round", joinstyle="round"
                )
            )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor=BACKGROUND)
    return buf.getvalue()


def write_png(pm, path, size=DEFAULT_SIZE, line_width=DEFAULT_LINE_WIDTH):
    """PNG quick look (see the module docstring)."""
    data = png_bytes(pm, size=size, line_width=line_width)
    write_atomic(path, lambda f: f.write(data))


_WRITERS = {".npz": write_npz, ".vtk": write_vtk, ".svg": write_svg, ".png": write_png}
_OPTIONS = {".npz": set(), ".vtk": {"binary"}, ".svg": {"size", "line_width"}, ".png": {"size", "line_width"}}
