"""Binary Medit / libMeshb ``.meshb`` and ``.solb`` files (2-D), read and written.

The layout (the Gamma Mesh Format of libMeshb, as MMG, refine and ViZiR 4 write it), in
4-byte words:

- word 0: the code word 1, which also gives the byte order (1 read as 16777216: the other one);
- word 1: the version, 1 to 4. Reals are float32 in version 1, float64 from version 2;
  the "next keyword" positions are 4 bytes up to version 2, 8 bytes from version 3; counts and
  integers (vertex numbers, references) are 4 bytes up to version 3, 8 bytes in version 4;
- then keyword records: the keyword's code (4 bytes), the byte offset of the next keyword
  (0 after ``End``), the record count for keywords that have one and, for solutions, the number
  of fields and their types (4 bytes each); then the records.

Keywords read here: Dimension (3; its value is one 4-byte word), Vertices (4: x, y[, z] reals
and a reference), Edges (5), Triangles (6: 3 vertex numbers from 1 and a reference),
Quadrilaterals (7), SolAtVertices (62: types 1 scalar, 2 vector, 3 symmetric tensor m11 m12
m22), End (54). Other keywords are skipped through their next-keyword positions.

Every problem is a :class:`SourceError` naming the file, the keyword and the byte offset.
"""

import numpy as np

from ..errors import SourceError
from .atomic import write_atomic

KW_DIMENSION, KW_VERTICES, KW_EDGES, KW_TRIANGLES, KW_QUADS, KW_END, KW_SOL = 3, 4, 5, 6, 7, 54, 62
# keyword codes of libMeshb that matter for messages and for knowing which keywords carry a count
NAMES = {
    1: "MeshVersionFormatted",
    3: "Dimension",
    4: "Vertices",
    5: "Edges",
    6: "Triangles",
    7: "Quadrilaterals",
    8: "Tetrahedra",
    9: "Prisms",
    10: "Hexahedra",
    13: "Corners",
    14: "Ridges",
    15: "RequiredVertices",
    16: "RequiredEdges",
    17: "RequiredTriangles",
    18: "RequiredQuadrilaterals",
    49: "Pyramids",
    54: "End",
    59: "Tangents",
    60: "Normals",
    61: "TangentAtVertices",
    62: "SolAtVertices",
    63: "SolAtEdges",
    64: "SolAtTriangles",
    65: "SolAtQuadrilaterals",
    66: "SolAtTetrahedra",
    67: "SolAtPrisms",
    68: "SolAtHexahedra",
}
SOL_TYPES = {1: "scalar", 2: "vector", 3: "tensor"}
_ELEMENT_NODES = {KW_EDGES: 2, KW_TRIANGLES: 3, KW_QUADS: 4}
VERSIONS = (1, 2, 3, 4)
MAX_KEYWORD = 1000  # libMeshb 7 defines about 230 keywords


def is_binary(data):
    """True if ``data`` starts with libMeshb's code word 1 (either byte order)."""
    return data[:4] in (b"\x01\0\0\0", b"\0\0\0\x01")


class _Reader:
    """Walks the keyword records of a binary file held in memory."""

    def __init__(self, path, data):
        self.path, self.data, self.size = path, data, len(data)
        if self.size < 8:
            raise SourceError(
                f"{path}: {self.size} bytes: too short for a binary Medit file (an 8-byte header, "
                "then keywords); truncated?"
            )
        if data[:4] == b"\x01\0\0\0":
            self.bo = "<"
        elif data[:4] == b"\0\0\0\x01":
            self.bo = ">"
        else:
            raise SourceError(
                f"{path}: not a binary Medit (libMeshb) file: the first word at byte 0 is "
                f"{data[:4].hex()}, not the code word 1"
            )
        self.version = self._int(4, 4)
        if self.version not in VERSIONS:
            raise SourceError(f"{path}: byte 4: version {self.version} is not a libMeshb version (1 to 4)")
        v = self.version
        self.pos_size = 4 if v <= 2 else 8
        self.int_size = 4 if v <= 3 else 8
        self.real = np.dtype(f"{self.bo}f{4 if v == 1 else 8}")
        self.int = np.dtype(f"{self.bo}i{self.int_size}")

    def _int(self, offset, size):
        return int(np.frombuffer(self.data, f"{self.bo}i{size}", 1, offset)[0])

    def _need(self, offset, nbytes, what):
        if offset + nbytes > self.size:
            raise SourceError(
                f"{self.path}: byte {offset}: file ends early (truncated?) while reading {what}: "
                f"{nbytes} bytes needed, {max(self.size - offset, 0)} left"
            )

    def keywords(self):
        """Yield (code, name, offset of the record, offset after its code and next-keyword
        position, that position) for every keyword before End."""
        p, last, prev = 8, 0, None
        while True:
            self._need(p, 4 + self.pos_size, "a keyword header (no End keyword)")
            code = self._int(p, 4)
            nxt = self._int(p + 4, self.pos_size)
            name = NAMES.get(code, f"keyword {code}")
            if code == KW_END:
                return
            if not 1 <= code <= MAX_KEYWORD:
                raise SourceError(
                    f"{self.path}: byte {p}: {code} is not a keyword code"
                    + (f" ({prev} at byte {last} says its records end here; a corrupt file)" if prev else "")
                )
            if nxt < 0 or (nxt and nxt <= p):
                raise SourceError(
                    f"{self.path}: byte {p}: {name}: next-keyword position {nxt} does not lie "
                    "after this keyword (a corrupt file)"
                )
            if nxt > self.size:
                raise SourceError(
                    f"{self.path}: byte {p}: {name}: the next keyword should be at byte {nxt}, but the "
                    f"file has {self.size} bytes (truncated?)"
                )
            yield code, name, p, p + 4 + self.pos_size, nxt
            if nxt == 0:
                return
            last, prev, p = p, name, nxt

    def count(self, offset, name):
        self._need(offset, self.int_size, f"the {name} count")
        n = self._int(offset, self.int_size)
        if n < 0:
            raise SourceError(f"{self.path}: byte {offset}: {name}: negative count {n}")
        return n, offset + self.int_size

    def records(self, offset, n, dtype, name, end):
        """n records of ``dtype`` at ``offset``, which must end by ``end`` (the next keyword)."""
        nbytes = n * dtype.itemsize
        if offset + nbytes > self.size:
            raise SourceError(
                f"{self.path}: byte {offset}: file ends early (truncated?) while reading {name}: "
                f"{n} records of {dtype.itemsize} bytes need {nbytes} bytes, "
                f"{max(self.size - offset, 0)} left"
            )
        if end and offset + nbytes > end:
            raise SourceError(
                f"{self.path}: byte {offset}: {name}: {n} records of {dtype.itemsize} bytes run past "
                f"the next keyword at byte {end} (a corrupt file)"
            )
        return np.frombuffer(self.data, dtype, n, offset)


def _scan_keywords(path, data, want_sol):
    r = _Reader(path, data)
    dim, blocks = None, {}
    for code, name, at, p, nxt in r.keywords():
        if code == KW_DIMENSION:
            r._need(p, 4, "the Dimension value")
            dim = r._int(p, 4)
            if dim not in (2, 3):
                raise SourceError(f"{path}: byte {p}: Dimension {dim} is not supported (2-D meshes only)")
            continue
        if code not in (KW_VERTICES, KW_TRIANGLES, KW_QUADS, KW_EDGES, KW_SOL) or (code == KW_SOL) != want_sol:
            if want_sol and 63 <= code <= 68:
                raise SourceError(f"{path}: byte {at}: {name} is not supported (only SolAtVertices)")
            continue
        if dim is None:
            raise SourceError(f"{path}: byte {at}: {name} before Dimension")
        n, p = r.count(p, name)
        if code == KW_VERTICES:
            dt = np.dtype([("x", r.real, (dim,)), ("ref", r.int)])
            blocks[code] = r.records(p, n, dt, name, nxt)
        elif code == KW_SOL:
            r._need(p, 4, "the number of solution fields")
            nf = r._int(p, 4)
            if nf < 1:
                raise SourceError(f"{path}: byte {p}: SolAtVertices with {nf} fields")
            r._need(p + 4, 4 * nf, "the solution field types")
            types = [int(t) for t in np.frombuffer(data, f"{r.bo}i4", nf, p + 4)]
            for k, t in enumerate(types):
                if t not in SOL_TYPES:
                    raise SourceError(
                        f"{path}: byte {p + 4 + 4 * k}: field f{k} has type {t}; supported: 1 scalar, "
                        "2 vector, 3 symmetric tensor"
                    )
            if dim != 2:
                raise SourceError(f"{path}: a 3-D solution (Dimension 3); 2-D only")
            width = sum({1: 1, 2: dim, 3: dim * (dim + 1) // 2}[t] for t in types)
            rec = r.records(p + 4 + 4 * nf, n, np.dtype((r.real, (width,))), name, nxt)
            blocks[code] = (rec, types, at)
        else:
            width = _ELEMENT_NODES[code] + 1
            blocks[code] = (r.records(p, n, np.dtype((r.int, (width,))), name, nxt), at)
    if dim is None:
        raise SourceError(f"{path}: no Dimension keyword (not a Medit file?)")
    return dim, blocks


def read_meshb(path, data=None):
    """A :class:`engine.io.medit.MeditMesh` from a ``.meshb``."""
    from .medit import MeditMesh

    path = str(path)
    if data is None:
        from ._text import read_bytes

        data = read_bytes(path)
    dim, blocks = _scan_keywords(path, data, want_sol=False)
    if KW_VERTICES not in blocks:
        raise SourceError(f"{path}: no Vertices keyword")
    rec = blocks[KW_VERTICES]
    xyz = rec["x"].astype(np.float64)
    count = len(xyz)
    if dim == 3 and count and np.ptp(xyz[:, 2]) > 1e-12 * max(1.0, np.abs(xyz).max()):
        raise SourceError(f"{path}: a 3-D mesh whose vertices are not in a plane z = const; 2-D meshes only")
    vertices = np.ascontiguousarray(xyz[:, :2])
    refs = rec["ref"].astype(np.int64)

    def elements(code, label):
        nodes = _ELEMENT_NODES[code]
        if code not in blocks:
            return np.zeros((0, nodes), np.int64)
        arr, at = blocks[code]
        idx = arr[:, :nodes].astype(np.int64) - 1
        bad = (idx < 0) | (idx >= count)
        if bad.any():
            r = int(np.flatnonzero(bad.any(axis=1))[0])
            raise SourceError(
                f"{path}: {NAMES[code]} at byte {at}: {label} {r + 1} uses vertex "
                f"{idx[r][bad[r]][0] + 1}, but the file has {count} vertices (1..{count})"
            )
        return idx

    return MeditMesh(
        vertices,
        elements(KW_TRIANGLES, "triangle"),
        elements(KW_QUADS, "quadrilateral"),
        elements(KW_EDGES, "edge"),
        refs,
        dim,
        path,
    )


def read_solb(path, data=None, n_vertices=None):
    """The SolAtVertices fields of a ``.solb``: list of (name, kind, array), as
    :func:`engine.io.medit.read_sol`."""
    from .medit import sol_fields

    path = str(path)
    if data is None:
        from ._text import read_bytes

        data = read_bytes(path)
    dim, blocks = _scan_keywords(path, data, want_sol=True)
    if KW_SOL not in blocks:
        raise SourceError(f"{path}: no SolAtVertices keyword")
    rec, types, at = blocks[KW_SOL]
    if n_vertices is not None and len(rec) != n_vertices:
        raise SourceError(
            f"{path}: SolAtVertices at byte {at}: the solution has {len(rec)} vertices but the mesh has {n_vertices}"
        )
    return sol_fields(rec.astype(np.float64), types, dim)


# ----------------------------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------------------------
class _Writer:
    def __init__(self, version, byteorder):
        if version not in VERSIONS:
            raise SourceError(f"libMeshb version {version!r} is not 1, 2, 3 or 4")
        self.bo = {"little": "<", "big": ">", "<": "<", ">": ">"}[byteorder]
        self.version = version
        self.pos_size = 4 if version <= 2 else 8
        self.int = np.dtype(f"{self.bo}i{4 if version <= 3 else 8}")
        self.real = np.dtype(f"{self.bo}f{4 if version == 1 else 8}")
        self.parts = [np.array([1, version], f"{self.bo}i4").tobytes()]
        self.size = 8

    def keyword(self, code, payload):
        """One record: code, next position (this record's end), payload bytes."""
        end = self.size + 4 + self.pos_size + len(payload)
        nxt = 0 if code == KW_END else end
        head = np.array([code], f"{self.bo}i4").tobytes() + np.array([nxt], f"{self.bo}i{self.pos_size}").tobytes()
        self.parts += [head, payload]
        self.size = end

    def counted(self, code, n, body, extra=b""):
        self.keyword(code, np.array([n], self.int).tobytes() + extra + body)

    def finish(self):
        self.keyword(KW_END, b"")
        return b"".join(self.parts)


def _check_int_range(w, arrays):
    if w.int.itemsize == 4:
        for a in arrays:
            if len(a) and (a.max() > 2**31 - 1 or a.min() < -(2**31)):
                raise SourceError(f"libMeshb version {w.version} stores 32-bit integers; the mesh needs version 4")


def meshb_bytes(vertices, triangles, quadrilaterals=None, vertex_refs=None, version=2, byteorder="little"):
    """The ``.meshb`` bytes for 2-D vertices and 0-based triangles (and quadrilaterals)."""
    w = _Writer(version, byteorder)
    v = np.asarray(vertices, dtype=np.float64)[:, :2]
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    refs = np.zeros(len(v), np.int64) if vertex_refs is None else np.asarray(vertex_refs, np.int64)
    q = (
        None
        if quadrilaterals is None or not len(quadrilaterals)
        else np.asarray(quadrilaterals, np.int64).reshape(-1, 4)
    )
    _check_int_range(w, [refs, t + 1] + ([q + 1] if q is not None else []) + [np.array([len(v), len(t)])])
    w.keyword(KW_DIMENSION, np.array([2], f"{w.bo}i4").tobytes())
    rec = np.empty(len(v), np.dtype([("x", w.real, (2,)), ("ref", w.int)]))
    rec["x"] = v
    rec["ref"] = refs
    w.counted(KW_VERTICES, len(v), rec.tobytes())
    w.counted(KW_TRIANGLES, len(t), np.column_stack([t + 1, np.zeros(len(t), np.int64)]).astype(w.int).tobytes())
    if q is not None:
        w.counted(KW_QUADS, len(q), np.column_stack([q + 1, np.zeros(len(q), np.int64)]).astype(w.int).tobytes())
    return w.finish()


def solb_bytes(fields, version=2, byteorder="little"):
    """The ``.solb`` bytes for a list of (name, kind, array) with the same vertex count."""
    from .medit import sol_columns

    cols, types, n = sol_columns(fields)
    w = _Writer(version, byteorder)
    _check_int_range(w, [np.array([n])])
    w.keyword(KW_DIMENSION, np.array([2], f"{w.bo}i4").tobytes())
    extra = np.array([len(types)] + types, f"{w.bo}i4").tobytes()
    w.counted(KW_SOL, n, np.ascontiguousarray(cols, dtype=w.real).tobytes(), extra)
    return w.finish()


def write_meshb(path, vertices, triangles, quadrilaterals=None, vertex_refs=None, version=2, byteorder="little"):
    """Write a 2-D binary ``.meshb`` atomically."""
    data = meshb_bytes(vertices, triangles, quadrilaterals, vertex_refs, version, byteorder)
    write_atomic(path, lambda f: f.write(data))


def write_solb(path, fields, version=2, byteorder="little"):
    """Write a binary ``.solb`` (SolAtVertices) atomically."""
    data = solb_bytes(fields, version, byteorder)
    write_atomic(path, lambda f: f.write(data))
