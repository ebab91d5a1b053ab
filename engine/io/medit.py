"""Medit / MMG ASCII ``.mesh`` and ``.sol`` files (2-D), read and written.

``.mesh``: ``MeshVersionFormatted v``, ``Dimension 2`` (3 accepted when z is constant), then
keyword blocks ``Vertices N`` (x y ref), ``Triangles N`` (i j k ref, 1-based),
``Quadrilaterals N`` (i j k l ref), ``Edges N`` ... and ``End``. Unknown blocks are skipped.

``.sol``: ``SolAtVertices``, N, then the number of fields and their types (1 scalar, 2 vector,
3 symmetric tensor stored ``m11 m12 m22``), then one record per vertex holding every field.
Fields are named ``f0``, ``f1``, ... in file order.

Numbers are written with 17 significant digits, so write → read round-trips bit for bit.
Coordinates and tensors are in the file's own (Euclidean) units; tensors are metrics in
1/length².
"""

import io as _io
import re

import numpy as np

from ..errors import SourceError
from . import meshb
from ._text import Fallback, Tokens, is_keyword, parse_ints, parse_numbers, read_bytes
from .atomic import write_atomic

# entries per record (after the count) for the element keywords, as a function of dimension
_WIDTH = {
    "vertices": lambda d: d + 1,
    "edges": lambda d: 3,
    "triangles": lambda d: 4,
    "quadrilaterals": lambda d: 5,
    "tetrahedra": lambda d: 5,
    "prisms": lambda d: 7,
    "hexahedra": lambda d: 9,
    "corners": lambda d: 1,
    "requiredvertices": lambda d: 1,
    "ridges": lambda d: 1,
    "requirededges": lambda d: 1,
    "requiredtriangles": lambda d: 1,
    "normals": lambda d: d,
    "normalatvertices": lambda d: 2,
    "tangents": lambda d: d,
    "tangentatvertices": lambda d: 2,
}
SOL_TYPES = {1: "scalar", 2: "vector", 3: "tensor"}


class MeditMesh:
    """What a ``.mesh`` file holds: ``vertices`` (N, 2) float, ``vertex_refs`` (N,) int,
    ``triangles`` (T, 3) and ``quadrilaterals`` (Q, 4) 0-based int64, ``edges`` (E, 2)
    0-based, ``dimension`` (2 or 3) and ``path``."""

    def __init__(self, vertices, triangles, quadrilaterals=None, edges=None, vertex_refs=None, dimension=2, path=""):
        self.vertices = vertices
        self.triangles = triangles
        self.quadrilaterals = np.zeros((0, 4), np.int64) if quadrilaterals is None else quadrilaterals
        self.edges = np.zeros((0, 2), np.int64) if edges is None else edges
        self.vertex_refs = np.zeros(len(vertices), np.int64) if vertex_refs is None else vertex_refs
        self.dimension = dimension
        self.path = path


def _ascii_text(path, data):
    """The text of a file already read (None: let :class:`Tokens` read it)."""
    if data is None:
        return None
    if b"\0" in data[:4096]:
        raise SourceError(f"{path}: binary file; only the ASCII form of this format is supported")
    return data.decode("latin-1")


# fast path: walk the keywords with a regular expression, parse each block's numbers with numpy
_WORD = re.compile(rb"\s*(\S+)")
_NEXT_KEYWORD = re.compile(rb"\n[ \t\r\f\v]*[A-Za-z]")
_LETTER_TOKEN = re.compile(rb"(?:^|\s)[A-Za-z]")
_PARSED = {
    "vertices": np.float64,
    "triangles": np.int64,
    "quadrilaterals": np.int64,
    "edges": np.int64,
    "solatvertices": np.float64,
}


def _fast_walk(data, sol):
    """(dimension, {keyword: (count, width) array}) of a Medit text, or :class:`Fallback` for
    anything unusual (the token reader then gives the exact result or error)."""
    if b"\0" in data[:4096]:
        raise Fallback()
    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    pos, dim, blocks, n = 0, None, {}, len(data)

    def word():
        nonlocal pos
        m = _WORD.match(data, pos)
        if m is None:
            return None
        pos = m.end()
        return m.group(1)

    def integer():
        w = word()
        try:
            return int(w)
        except (TypeError, ValueError):
            raise Fallback() from None

    while True:
        w = word()
        if w is None:
            break
        if not w[:1].isalpha():
            raise Fallback()
        key = w.decode("latin-1").lower()
        if key == "end":
            break
        if key == "meshversionformatted":
            integer()
            continue
        if key == "dimension":
            dim = integer()
            if dim not in (2, 3):
                raise Fallback()
            continue
        if dim is None:
            raise Fallback()
        m = _NEXT_KEYWORD.search(data, pos)
        if sol and key == "solatvertices":
            count, nf = integer(), integer()
            types = [integer() for _ in range(max(nf, 0))]
            if nf < 1 or any(t not in SOL_TYPES for t in types) or dim != 2:
                raise Fallback()
            width = sum(_sol_width(t, dim) for t in types)
        elif not sol and key in _WIDTH:
            count, width, types = integer(), _WIDTH[key](dim), None
        elif sol and key.startswith("solat"):
            raise Fallback()
        else:  # unknown block: numbers up to the next keyword
            end = m.start() if m else n
            if _LETTER_TOKEN.search(data, pos, end):
                raise Fallback()
            pos = end
            continue
        if count < 0:
            raise Fallback()
        end = m.start() if m else n
        region = data[pos:end]
        if key in _PARSED:
            if _PARSED[key] is np.int64:
                arr = parse_ints(region, count * width)
            else:
                arr = parse_numbers(region, _PARSED[key])
            if arr.size != count * width:
                raise Fallback()
            blocks[key] = (arr.reshape(count, width), types)
        elif _LETTER_TOKEN.search(region) or len(region.split()) != count * width:
            raise Fallback()
        pos = end
    if dim is None:
        raise Fallback()
    return dim, blocks


def _fast_mesh(path, data):
    dim, blocks = _fast_walk(data, sol=False)
    if "vertices" not in blocks:
        raise Fallback()
    rec = blocks["vertices"][0]
    count = len(rec)
    if dim == 3:
        z = rec[:, 2]
        if count and np.ptp(z) > 1e-12 * max(1.0, np.abs(rec[:, :3]).max()):
            raise Fallback()
    vertices = np.ascontiguousarray(rec[:, :2])
    refs = rec[:, dim].astype(np.int64)

    def elements(key, nodes):
        if key not in blocks:
            return np.zeros((0, nodes), np.int64)
        idx = blocks[key][0][:, :nodes] - 1
        if len(idx) and (idx.min() < 0 or idx.max() >= count):
            raise Fallback()
        return np.ascontiguousarray(idx)

    return MeditMesh(
        vertices, elements("triangles", 3), elements("quadrilaterals", 4), elements("edges", 2), refs, dim, path
    )


def _fast_sol(path, data, n_vertices):
    dim, blocks = _fast_walk(data, sol=True)
    if "solatvertices" not in blocks:
        raise Fallback()
    rec, types = blocks["solatvertices"]
    if n_vertices is not None and len(rec) != n_vertices:
        raise Fallback()
    return sol_fields(rec, types, dim)


def sol_fields(rec, types, dim=2):
    """(name, kind, array) per field of (N, width) SolAtVertices records; names f0, f1, ..."""
    fields = []
    col = 0
    for k, t in enumerate(types):
        w = _sol_width(t, dim)
        arr = np.ascontiguousarray(rec[:, col : col + w], dtype=np.float64)
        fields.append((f"f{k}", SOL_TYPES[t], arr[:, 0].copy() if w == 1 else arr))
        col += w
    return fields


def _header(tok, path, kinds):
    """Walk the keywords; return (dimension, {keyword: (first token of data, count)})."""
    dim = None
    blocks = {}
    i = 0
    n = len(tok)
    while i < n:
        w = tok.words[i]
        if not is_keyword(w):
            raise SourceError(f"{tok.where(i)}: unexpected {w!r} (expected a keyword such as Vertices or End)")
        key = w.lower()
        if key == "end":
            break
        if key == "meshversionformatted":
            tok.integer(i + 1, "MeshVersionFormatted")
            i += 2
            continue
        if key == "dimension":
            dim = tok.integer(i + 1, "Dimension")
            if dim not in (2, 3):
                raise SourceError(f"{tok.where(i + 1)}: Dimension {dim} is not supported (2-D meshes only)")
            i += 2
            continue
        if dim is None:
            raise SourceError(f"{tok.where(i)}: {w} before Dimension")
        if key in kinds:
            count, start, width = kinds[key](tok, i, dim)
            blocks[key] = (start, count, width, i)
            i = start + count * width
            continue
        # unknown block: skip its numbers up to the next keyword
        i += 1
        while i < n and not is_keyword(tok.words[i]):
            i += 1
    if dim is None:
        raise SourceError(f"{path}: no Dimension keyword (not a Medit file?)")
    return dim, blocks


def _element_block(tok, i, dim):
    key = tok.words[i].lower()
    count = tok.integer(i + 1, f"{tok.words[i]} count")
    if count < 0:
        raise SourceError(f"{tok.where(i + 1)}: negative {tok.words[i]} count {count}")
    return count, i + 2, _WIDTH[key](dim)


def read_mesh(path):
    """Read a Medit ``.mesh`` (ASCII) or ``.meshb`` (binary, recognised by its first word).
    Returns a :class:`MeditMesh`.

    Errors (:class:`SourceError`) name the file and line (binary: keyword and byte offset):
    truncated blocks, non-numbers, vertex indices out of range, a missing Vertices block,
    non-planar 3-D vertices.
    """
    path = str(path)
    data = read_bytes(path)
    if meshb.is_binary(data) or path.lower().endswith(".meshb"):
        return meshb.read_meshb(path, data)
    try:
        return _fast_mesh(path, data)
    except Fallback:
        pass
    return _read_mesh_tokens(path, data)


def _read_mesh_tokens(path, data=None):
    """The token-by-token reader: slow, but it knows the line of every word (errors)."""
    tok = Tokens(path, _ascii_text(path, data))
    kinds = {k: _element_block for k in _WIDTH}
    dim, blocks = _header(tok, path, kinds)
    if "vertices" not in blocks:
        raise SourceError(f"{path}: no Vertices block")
    start, count, width, _ = blocks["vertices"]
    rec = tok.numbers(start, count * width, f"Vertices ({count} records of {width} numbers)").reshape(count, width)
    xyz = rec[:, :dim]
    if dim == 3:
        z = xyz[:, 2]
        if count and np.ptp(z) > 1e-12 * max(1.0, np.abs(xyz).max()):
            raise SourceError(f"{path}: a 3-D mesh whose vertices are not in a plane z = const; 2-D meshes only")
    vertices = np.ascontiguousarray(xyz[:, :2])
    refs = rec[:, dim].astype(np.int64)

    def elements(key, nodes, label):
        if key not in blocks:
            return np.zeros((0, nodes), np.int64)
        start, cnt, width, kw = blocks[key]
        arr = tok.numbers(start, cnt * width, f"{key.capitalize()} ({cnt} records of {width} numbers)").reshape(
            cnt, width
        )
        corners = arr[:, :nodes]
        whole = np.isfinite(corners) & (corners == np.round(corners))
        if not whole.all():
            r, c = (int(v) for v in np.argwhere(~whole)[0])
            raise SourceError(
                f"{tok.where(start + r * width + c)}: {label} {r + 1}: vertex number "
                f"{tok.words[start + r * width + c]!r} is not an integer"
            )
        idx = corners.astype(np.int64) - 1
        bad = (idx < 0) | (idx >= count)
        if bad.any():
            r = int(np.flatnonzero(bad.any(axis=1))[0])
            raise SourceError(
                f"{tok.where(start + r * width)}: {label} {r + 1} uses vertex {idx[r][bad[r]][0] + 1}, "
                f"but the file has {count} vertices (1..{count})"
            )
        return idx

    return MeditMesh(
        vertices,
        elements("triangles", 3, "triangle"),
        elements("quadrilaterals", 4, "quadrilateral"),
        elements("edges", 2, "edge"),
        refs,
        dim,
        path,
    )


def _sol_block(tok, i, dim):
    count = tok.integer(i + 1, "SolAtVertices count")
    nf = tok.integer(i + 2, "number of solution fields")
    if nf < 1:
        raise SourceError(f"{tok.where(i + 2)}: SolAtVertices with {nf} fields")
    types = [tok.integer(i + 3 + k, f"type of field {k}") for k in range(nf)]
    for k, t in enumerate(types):
        if t not in SOL_TYPES:
            raise SourceError(
                f"{tok.where(i + 3 + k)}: field f{k} has type {t}; supported: 1 scalar, 2 vector, 3 symmetric tensor"
            )
    width = sum(_sol_width(t, dim) for t in types)
    tok._sol_types = types
    return count, i + 3 + nf, width


def _sol_width(sol_type, dim):
    return {1: 1, 2: dim, 3: dim * (dim + 1) // 2}[sol_type]


def read_sol(path, n_vertices=None):
    """Read a Medit ``.sol`` (ASCII) or ``.solb`` (binary) with ``SolAtVertices``: list of
    (name, kind, array).

    ``kind`` is "scalar" (array (N,)), "vector" (N, 2) or "tensor" (N, 3) = (m11, m12, m22).
    ``n_vertices``: the mesh's vertex count; a different count is an error naming both.
    """
    path = str(path)
    data = read_bytes(path)
    if meshb.is_binary(data) or path.lower().endswith(".solb"):
        return meshb.read_solb(path, data, n_vertices)
    try:
        return _fast_sol(path, data, n_vertices)
    except Fallback:
        pass
    return _read_sol_tokens(path, n_vertices, data)


def _read_sol_tokens(path, n_vertices=None, data=None):
    tok = Tokens(path, _ascii_text(path, data))
    kinds = {"solatvertices": _sol_block}
    for other in ("solatedges", "solattriangles", "solatquadrilaterals", "solattetrahedra"):
        kinds[other] = _unsupported_sol
    dim, blocks = _header(tok, path, kinds)
    if "solatvertices" not in blocks:
        raise SourceError(f"{path}: no SolAtVertices block")
    start, count, width, kw = blocks["solatvertices"]
    if dim == 3:
        raise SourceError(f"{path}: a 3-D solution (Dimension 3); 2-D only")
    if n_vertices is not None and count != n_vertices:
        raise SourceError(f"{tok.where(kw + 1)}: the solution has {count} vertices but the mesh has {n_vertices}")
    rec = tok.numbers(start, count * width, f"SolAtVertices ({count} records of {width} numbers)").reshape(count, width)
    fields = []
    col = 0
    for k, t in enumerate(tok._sol_types):
        w = _sol_width(t, dim)
        arr = np.ascontiguousarray(rec[:, col : col + w])
        fields.append((f"f{k}", SOL_TYPES[t], arr[:, 0].copy() if w == 1 else arr))
        col += w
    return fields


def _unsupported_sol(tok, i, dim):
    raise SourceError(f"{tok.where(i)}: {tok.words[i]} is not supported (only SolAtVertices)")


def _fmt_rows(f, arr, int_cols=0):
    """Write rows with %.17g floats (exact round trip) and trailing integer columns."""
    fmt = " ".join(["%.17g"] * (arr.shape[1] - int_cols) + ["%d"] * int_cols)
    _savetxt(f, arr, fmt)


def _savetxt(f, arr, fmt, rows=100000):
    """``np.savetxt(f, arr, fmt=fmt)``, the same bytes, but formatted a block of rows at a time
    (one % operation per block instead of one per row)."""
    arr = np.asarray(arr)
    line = fmt + "\n"
    for start in range(0, len(arr), rows):
        block = arr[start : start + rows]
        f.write(((line * len(block)) % tuple(block.ravel().tolist())).encode("latin-1"))


def mesh_bytes(vertices, triangles, quadrilaterals=None, vertex_refs=None):
    """The ``.mesh`` text (bytes) for 2-D vertices and 0-based triangles."""
    v = np.asarray(vertices, dtype=np.float64)[:, :2]
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    refs = np.zeros(len(v)) if vertex_refs is None else np.asarray(vertex_refs)
    f = _io.BytesIO()
    f.write(b"MeshVersionFormatted 2\n\nDimension 2\n\nVertices\n%d\n" % len(v))
    _fmt_rows(f, np.column_stack([v, refs]), 1)
    f.write(b"\nTriangles\n%d\n" % len(t))
    _savetxt(f, np.column_stack([t + 1, np.zeros(len(t), np.int64)]), "%d %d %d %d")
    if quadrilaterals is not None and len(quadrilaterals):
        q = np.asarray(quadrilaterals, dtype=np.int64)
        f.write(b"\nQuadrilaterals\n%d\n" % len(q))
        _savetxt(f, np.column_stack([q + 1, np.zeros(len(q), np.int64)]), "%d %d %d %d %d")
    f.write(b"\nEnd\n")
    return f.getvalue()


def sol_columns(fields):
    """(N, width) float64 records, the Medit types and N of a list of (name, kind, array)."""
    if not fields:
        raise SourceError("nothing to write: no solution fields")
    cols, types = [], []
    n = len(fields[0][2])
    for name, kind, arr in fields:
        a = np.asarray(arr, dtype=np.float64).reshape(len(arr), -1)
        want = {"scalar": 1, "vector": 2, "tensor": 3}[kind]
        if a.shape != (n, want):
            raise SourceError(f"field {name}: a {kind} needs shape ({n}, {want}), got {a.shape}")
        cols.append(a)
        types.append({"scalar": 1, "vector": 2, "tensor": 3}[kind])
    return np.hstack(cols), types, n


def sol_bytes(fields):
    """The ``.sol`` text (bytes) for a list of (name, kind, array) with the same vertex count."""
    cols, types, n = sol_columns(fields)
    f = _io.BytesIO()
    f.write(b"MeshVersionFormatted 2\n\nDimension 2\n\nSolAtVertices\n%d\n" % n)
    f.write((" ".join(str(x) for x in [len(types)] + types) + "\n").encode())
    _fmt_rows(f, cols)
    f.write(b"\nEnd\n")
    return f.getvalue()


def write_mesh(path, vertices, triangles, quadrilaterals=None, vertex_refs=None):
    """Write a 2-D Medit ``.mesh`` atomically (nothing is left behind on error)."""
    data = mesh_bytes(vertices, triangles, quadrilaterals, vertex_refs)
    write_atomic(path, lambda f: f.write(data))


def write_sol(path, fields):
    """Write a ``.sol`` (SolAtVertices) atomically; ``fields`` is a list of (name, kind, array)."""
    data = sol_bytes(fields)
    write_atomic(path, lambda f: f.write(data))


# binary forms (engine.io.meshb), here too so that callers of medit find them
meshb_bytes, solb_bytes = meshb.meshb_bytes, meshb.solb_bytes
write_meshb, write_solb = meshb.write_meshb, meshb.write_solb
