"""SU2 native ``.su2`` meshes (read with meshio) and CSV / tab-separated restart files.

A restart has a header line of column names (quoted or not) and one row per mesh point, row i
being point i. Columns are taken by name. ``mach`` is always provided: the ``Mach`` column when
the file has one, otherwise derived from the conservative variables with γ = 1.4:
u = m/ρ, p from the ``Pressure`` column or p = (γ − 1)(ρE − ½|m|²/ρ), Mach = |u| / √(γ p / ρ).
"""

import io as _io
import os
import re

import numpy as np

from ..errors import SourceError
from ._meshio import failure_reason, quiet_meshio
from ._text import Fallback, parse_numbers, read_bytes, read_text

GAMMA = 1.4

# the names SU2 uses for the conservative variables, in order (rho, rho u, rho v, rho E)
_CONSERVATIVE = [
    ("Density", "Momentum_x", "Momentum_y", "Energy"),
    ("Conservative_1", "Conservative_2", "Conservative_3", "Conservative_4"),
]
RESTART_NAMES = ("solution_flow", "restart_flow")


def read_su2_mesh(path):
    """(vertices (N, 2), triangles (T, 3), quadrilaterals (Q, 4)) of a 2-D ``.su2`` mesh.

    A numpy reader of the 2-D subset (NDIME= 2, NELEM= with VTK types 5 triangle and 9 quad,
    NPOIN=, markers ignored) reads the usual files; anything else (3-D, other element types,
    several zones, odd layouts or errors) goes through meshio, whose messages are kept.
    """
    path = str(path)
    if not os.path.isfile(path):
        raise SourceError(f"{path}: no such file")
    try:
        v, t, q = _fast_su2(read_bytes(path))
    except Fallback:
        return _read_su2_meshio(path)
    n = len(v)
    if (len(t) and (t.min() < 0 or t.max() >= n)) or (len(q) and (q.min() < 0 or q.max() >= n)):
        raise SourceError(_bad_element_message(path, n))
    if len(t) + len(q) == 0:
        raise SourceError(f"{path}: no triangles or quadrilaterals")
    return v, t, q


_SU2_SECTION = re.compile(rb"^[ \t]*(NDIME|NELEM|NPOIN|NMARK|NZONE)[ \t]*=[ \t]*([^\n]*)$", re.M)


def _fast_su2(data):
    """(vertices, triangles, quadrilaterals) or :class:`Fallback`."""
    if b"\0" in data[:4096]:
        raise Fallback()
    if b"%" in data:
        data = re.sub(rb"%[^\n]*", b"", data)
    marks = {}
    for name in (b"NDIME", b"NELEM", b"NPOIN", b"NMARK", b"NZONE"):
        at = data.find(name)
        if at < 0:
            continue
        if data.find(name, at + 1) >= 0:
            raise Fallback()  # several zones, or a marker named like a keyword
        m = _SU2_SECTION.match(data, data.rfind(b"\n", 0, at) + 1)
        if m is None:
            raise Fallback()
        marks[name] = m
    if b"NZONE" in marks or not {b"NDIME", b"NELEM", b"NPOIN"} <= set(marks):
        raise Fallback()
    try:
        dim = int(marks[b"NDIME"].group(2).split()[0])
        nelem = int(marks[b"NELEM"].group(2).split()[0])
        npoin = int(marks[b"NPOIN"].group(2).split()[0])
    except (ValueError, IndexError):
        raise Fallback() from None
    if dim != 2 or nelem < 1 or npoin < 1:
        raise Fallback()
    starts = sorted(m.start() for m in marks.values())

    def region(name):
        m = marks[name]
        later = [s for s in starts if s > m.start()]
        return data[m.end() : later[0] if later else len(data)]

    elem = parse_numbers(region(b"NELEM"), np.int64)
    pts = parse_numbers(region(b"NPOIN"), np.float64)
    # points: x y and an optional index, the same on every line
    if len(pts) == 3 * npoin:
        v = pts.reshape(npoin, 3)[:, :2]
    elif len(pts) == 2 * npoin:
        v = pts.reshape(npoin, 2)
    else:
        raise Fallback()
    # elements: type, nodes, and an optional index (as on the first line)
    first_line = region(b"NELEM").lstrip().split(b"\n", 1)[0].split()
    nodes = _SU2_NODES.get(int(elem[0])) if len(elem) else None
    if nodes is None or len(first_line) not in (nodes + 1, nodes + 2):
        raise Fallback()
    extra = len(first_line) - nodes  # 1 (type) or 2 (type, index)
    stride = nodes + extra
    if len(elem) == nelem * stride and (elem[::stride] == elem[0]).all():
        rec = elem.reshape(nelem, stride)
        types, offsets = rec[:, 0], np.arange(nelem) * stride
    else:  # mixed types: walk the records
        types, offsets, i = [], [], 0
        while i < len(elem):
            k = _SU2_NODES.get(int(elem[i]))
            if k is None:
                raise Fallback()
            types.append(int(elem[i]))
            offsets.append(i)
            i += k + extra
        if i != len(elem) or len(types) != nelem:
            raise Fallback()
        types, offsets = np.array(types), np.array(offsets)
    if (types == 3).any():
        raise Fallback()  # line elements in NELEM: let meshio decide
    out = []
    for kind, k in ((5, 3), (9, 4)):
        sel = offsets[types == kind]
        out.append(elem[sel[:, None] + np.arange(1, k + 1)[None, :]].astype(np.int64).reshape(-1, k))
    return np.ascontiguousarray(v, dtype=np.float64), out[0], out[1]


def _read_su2_meshio(path):
    import meshio

    sink = _io.StringIO()
    try:
        with quiet_meshio(sink):
            mesh = meshio.read(path, file_format="su2")
    except SourceError:
        raise
    except (Exception, SystemExit) as exc:  # meshio raises many kinds (ReadError, ValueError, ...), or exits
        raise SourceError(f"{path}: not a readable SU2 mesh ({failure_reason(exc, sink)}; truncated?)") from None
    v, t, q = _cells_of(mesh, path)
    n = len(v)
    if (len(t) and (t.min() < 0 or t.max() >= n)) or (len(q) and (q.min() < 0 or q.max() >= n)):
        raise SourceError(_bad_element_message(path, n))
    return v, t, q


# SU2 element types: VTK numbers -> number of points (the 2-D ones)
_SU2_NODES = {3: 2, 5: 3, 9: 4}


def _bad_element_message(path, n_points):
    """Where the first element naming a point outside 0..N-1 is (SU2 counts points from 0)."""
    lines = read_text(path).splitlines()
    generic = f"{path}: an element uses a point outside 0..{n_points - 1} (the file has {n_points} points)"
    start = next((k for k, ln in enumerate(lines) if ln.strip().upper().startswith("NELEM")), None)
    if start is None:
        return generic
    try:
        count = int(lines[start].split("=", 1)[1].split()[0])
    except (IndexError, ValueError):
        return generic
    k = 0
    for j in range(start + 1, len(lines)):
        words = lines[j].split("%", 1)[0].split()
        if not words:
            continue
        if k >= count:
            break
        try:
            kind = int(words[0])
            ids = [int(w) for w in words[1 : 1 + _SU2_NODES.get(kind, 0)]]
        except ValueError:
            return f"{path}:{j + 1}: element {k}: not a list of integers"
        bad = [i for i in ids if not 0 <= i < n_points]
        if bad:
            shape = {3: "line", 5: "triangle", 9: "quadrilateral"}.get(kind, f"type {kind}")
            return (
                f"{path}:{j + 1}: element {k} (a {shape}) uses point {bad[0]}, but the file has {n_points} "
                f"points (0..{n_points - 1}, SU2 counts from 0)"
            )
        k += 1
    return generic


def _cells_of(mesh, path):
    pts = np.asarray(mesh.points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 2:
        raise SourceError(f"{path}: no 2-D points")
    tris, quads = [], []
    for block in mesh.cells:
        if block.type == "triangle":
            tris.append(np.asarray(block.data, np.int64))
        elif block.type == "quad":
            quads.append(np.asarray(block.data, np.int64))
        elif block.type in ("triangle6", "quad8", "quad9", "tetra", "hexahedron", "wedge", "pyramid"):
            raise SourceError(
                f"{path}: {block.type} cells are not supported (linear 2-D triangles and quadrilaterals only)"
            )
    t = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    q = np.concatenate(quads) if quads else np.zeros((0, 4), np.int64)
    if pts.shape[1] == 3 and len(pts) and np.ptp(pts[:, 2]) > 1e-12 * max(1.0, np.abs(pts).max()):
        raise SourceError(f"{path}: points are not in a plane z = const; 2-D meshes only")
    if len(t) + len(q) == 0:
        raise SourceError(f"{path}: no triangles or quadrilaterals")
    return np.ascontiguousarray(pts[:, :2]), t, q


def find_restart(mesh_path):
    """The restart next to a mesh: ``solution_flow``/``restart_flow`` or the mesh's stem, .csv/.dat."""
    folder = os.path.dirname(os.path.abspath(mesh_path))
    stem = os.path.splitext(os.path.basename(mesh_path))[0]
    for name in RESTART_NAMES + (stem,):
        for ext in (".csv", ".dat"):
            p = os.path.join(folder, name + ext)
            if os.path.isfile(p):
                return p
    return None


def read_restart(path, n_points=None):
    """Columns of an SU2 restart: dict name -> (N,) float64 (the file's order), plus notes.

    Returns (columns, notes). ``n_points``: the mesh's point count; a different row count is an
    error naming both. Errors name the file and line (short rows, non-numbers).
    """
    path = str(path)
    text = read_text(path)
    lines = text.splitlines()
    if not lines:
        raise SourceError(f"{path}: empty restart file")
    header = lines[0]
    sep = "," if "," in header else None
    names = [h.strip().strip('"').strip("'") for h in (header.split(sep) if sep else header.split())]
    names = [n for n in names if n]
    if not names or any(_is_number(n) for n in names):
        raise SourceError(f"{path}:1: the first line must hold the column names, got {header[:80]!r}")
    body = lines[1:]
    while body and not body[-1].strip():
        body.pop()
    ncol = len(names)
    rows = []
    for k, line in enumerate(body):
        parts = line.replace(",", " ").split() if sep else line.split()
        if len(parts) != ncol:
            raise SourceError(
                f"{path}:{k + 2}: row {k} has {len(parts)} values but the header names {ncol} columns"
                + (" (truncated file?)" if k == len(body) - 1 else "")
            )
        rows.append(parts)
    try:
        data = np.array(rows, dtype=np.float64).reshape(len(rows), ncol)
    except ValueError:
        for k, parts in enumerate(rows):
            for j, w in enumerate(parts):
                if not _is_number(w):
                    raise SourceError(f"{path}:{k + 2}: column {names[j]!r}: {w!r} is not a number") from None
        raise
    if n_points is not None and len(data) != n_points:
        raise SourceError(f"{path}: the restart has {len(data)} rows but the mesh has {n_points} points")
    columns = {name: np.ascontiguousarray(data[:, j]) for j, name in enumerate(names)}
    notes = []
    if "mach" not in columns:
        if "Mach" in columns:
            columns["mach"] = columns["Mach"]
        else:
            mach, how = derived_mach(columns)
            if mach is not None:
                columns["mach"] = mach
                notes.append(f"mach derived from {how} with gamma = {GAMMA}")
    return columns, notes


def derived_mach(columns):
    """Mach number from conservative variables (and Pressure if present), γ = 1.4.

    Returns (mach (N,), description) or (None, reason) when the columns are missing.
    """
    for rho_k, mx_k, my_k, e_k in _CONSERVATIVE:
        if rho_k in columns and mx_k in columns and my_k in columns:
            rho = columns[rho_k]
            m2 = columns[mx_k] ** 2 + columns[my_k] ** 2
            if "Pressure" in columns:
                p = columns["Pressure"]
                how = f"{rho_k}, {mx_k}, {my_k} and Pressure"
            elif e_k in columns:
                p = (GAMMA - 1.0) * (columns[e_k] - 0.5 * m2 / rho)
                how = f"the conservative variables {rho_k}, {mx_k}, {my_k}, {e_k}"
            else:
                continue
            with np.errstate(divide="ignore", invalid="ignore"):
                mach = np.sqrt(m2) / rho / np.sqrt(GAMMA * p / rho)
            return mach, how
    return None, "no density/momentum/energy columns"


def _is_number(s):
    try:
        float(s)
        return True
    except ValueError:
        return False
