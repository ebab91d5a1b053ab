"""The engine's ``.npz`` files in one place: what each holds, the one writer and the one reader.

Every file is a numpy ``.npz`` (members deflated, or stored where deflating saves little) written atomically (engine.io.atomic: a temporary
file renamed into place, so an interrupted write leaves the old file or none) and read with
``allow_pickle=False``. Text and nested values (``meta``, ``params``, ...) are 0-d unicode arrays
holding JSON. Coordinates are Euclidean; lengths called *metric* are in metric units.

Formats (``[...]``: optional), by what writes them:

``pseudo-mesh`` — ``trace -o OUT.npz``; :class:`engine.pseudomesh.PseudoMesh` (save_npz / load_npz)
    points (P, 2), offsets (L+1,), family (L,), bbox (4,), meta (JSON: source, params, timings,
    messages, counts, stop reasons), [stop_reason (L, 2), line_origin (L,), anisotropy (P,),
    sizes (P, 2), arclength (P,) metric]; traced with topology, also the ``topology`` arrays
    below, and with the isotropic fill ``cross_singularities`` (S, 2),
    ``cross_singularity_valence`` (S,), ``cross_singularity_partner`` (S,) (README, "Output
    format", gives every dtype).
``topology`` — ``topology SOURCE -o OUT.npz``; :func:`engine.topology.save_topology`
    the arrays of :func:`engine.topology.topology_arrays` (degenerate points, kinds, partners,
    separatrix seeds, degenerate curves, isotropic regions and their area share), bbox (4,),
    meta (JSON: engine version, source, params, timings, counts, messages).
``surfaces`` — ``surfaces SOURCE -o OUT.npz``; :class:`engine.surfaces.SurfaceSet` (save_npz /
    :func:`engine.surfaces.load_surfaces_npz`)
    families (F,), bbox, and per family k: verts_k (V, 3), faces_k (T, 3), surface_id_k (T,);
    params, source, stats (per family), timings (JSON).
``3-D grid`` — an input of ``surfaces``; :func:`engine.fields3d.save_grid3d` / ``load_grid3d``
    format ("metric-pseudomesh-grid3d"), version, tensors (nz, ny, nx, 6), origin (3,),
    spacing (3,), [interpolation, name] (engine.fields3d's docstring has the details).
"""

import json
import os
import zipfile
import zlib

import numpy as np

from ..errors import EngineError
from .atomic import write_atomic


def save_npz(path, arrays):
    """Write ``arrays`` ({name: array, or a dict/list/str stored as JSON text}) to ``path``
    as a compressed ``.npz``, atomically."""
    stored = {}
    for name, value in arrays.items():
        if isinstance(value, (dict, list, str)):
            value = np.array(value if isinstance(value, str) else json.dumps(value))
        stored[name] = value
    write_atomic(path, lambda f: _write_members(f, stored))


STORE_RATIO = 0.85  # a member whose sample deflates to more than this share of it is stored
SAMPLE_BYTES = 1 << 16  # bytes of a member deflated to decide


def _write_members(f, arrays):
    """``np.savez_compressed``'s layout (one ``NAME.npy`` member per array, zip64), deflated at
    zlib level 1 instead of 6, except members that deflate poorly: those whose first
    SAMPLE_BYTES deflate to more than STORE_RATIO of their size are stored as they are.
    Coordinates and arc lengths are such members (a pseudo-mesh's points deflate to 0.95 of
    their size, at about 16 MB/s on this project's VM: 40 % of the write). A 134k-point
    pseudo-mesh: 0.58 s at level 6, 0.26 s at level 1, 0.1 s so, the file 5 % larger than at
    level 1."""
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, value in arrays.items():
            value = np.asanyarray(value)
            member = name + ".npy"
            if not _deflates(value):
                member = zipfile.ZipInfo(member)  # dated 1980-01-01, as a member opened by name
                member.compress_type = zipfile.ZIP_STORED
            with zf.open(member, "w", force_zip64=True) as out:
                np.lib.format.write_array(out, value, allow_pickle=False)


def _deflates(value):
    """Whether deflating ``value``'s bytes is worth it (see _write_members)."""
    if value.dtype.hasobject or value.nbytes <= SAMPLE_BYTES:
        return True
    sample = np.ascontiguousarray(value).reshape(-1).view(np.uint8)[:SAMPLE_BYTES].tobytes()
    return len(zlib.compress(sample, 1)) <= STORE_RATIO * len(sample)


def load_npz(path, what, required=(), error=EngineError):
    """{name: array} of the ``.npz`` at ``path``, a ``what`` file (e.g. "pseudo-mesh") that must
    hold the arrays ``required``. Every failure (no such file, a folder, not a zip, a corrupt
    member, a missing array) is an ``error`` naming the file and the problem."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise error(f"{path}: no such {what} file")
    if os.path.isdir(path):
        raise error(f"{path}: is a directory, not a {what} .npz file")
    if not zipfile.is_zipfile(path):
        raise error(f"{path}: not a {what} .npz file (not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise error(f"{path}: cannot read the {what} .npz ({exc})") from None
    for key in required:
        if key not in arrays:
            raise error(f"{path}: not a {what} file (array {key!r} is missing)")
    return arrays


def json_entry(arrays, key, path, default=None, error=EngineError):
    """The JSON value stored as text under ``key`` (``default`` when absent); malformed JSON is
    an ``error`` naming the file and the array."""
    if key not in arrays:
        return default
    try:
        return json.loads(str(arrays[key]))
    except (json.JSONDecodeError, TypeError) as exc:
        raise error(f"{os.fspath(path)}: array {key!r} is not valid JSON ({exc})") from None
