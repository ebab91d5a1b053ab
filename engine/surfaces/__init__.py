"""Tensor surfaces of a 3-D metric (paper §5, Fig. 13; notes/algorithms.md §8; issue 6).

A 3×3 SPD metric has three eigenvector fields. The tensor surfaces of family k are perpendicular
to e_k (tangent to the other two) and one metric unit apart along e_k. The method is general —
nothing here knows about spheres, cones or planes:

1. **Sample** the field at the nodes of a regular analysis grid (``resolution`` nodes along the
   longest side of the box) and eigen-decompose (``numpy.linalg.eigh``).
2. **Families and orientation by continuity.** A priority flood over the grid (most reliable
   edges first: Prim's order on the worst eigenvector alignment, and on the coherence of both
   nodes so that degenerate lines are crossed last) gives each node a permutation
   of its eigenvectors and signs that agree with the neighbour it was reached from. So a family
   keeps its identity where two target sizes cross, and every e_k gets a consistent sign away
   from degeneracies. Families are then numbered by their median size over the domain:
   family 0 has the smallest (as the 2-D major family), family 2 the largest.
3. **Phase fit.** The wanted potential ψ_k has ∇ψ_k = e_k / h_k (unit metric rate along e_k).
   Each grid edge ij gets the metric advance w_ij = ½(g_i + g_j)·(x_j − x_i), g = e_k/h_k,
   in metric units. Instead of a real potential (which cannot follow fields whose lines close,
   such as the azimuthal family, or with holonomy), we fit a circle-valued one: a complex field
   z = a·e^{2πiψ} minimising Σ_edges |z_j − e^{2πi w_ij} z_i|² (the lowest mode of a connection
   Laplacian, as in Knöppel et al.'s stripe patterns), by Gauss–Seidel relaxation from coarse to
   fine grids (coarse connections are compositions of fine ones, prolongation transports phases
   along the connection). Integer level sets of ψ are then the places where arg z = 0; the fit
   places vortices (|z| → 0) where no single-valued phase exists.
4. **Extraction.** Cell by cell ψ is unwrapped from its corners along the connection; cells
   whose 12 edges do not agree (a vortex passes through) or touch unusable edges are skipped.
   Integer levels are extracted by marching tetrahedra (6 tetrahedra per cube around the main
   diagonal, consistent across cells), vertices are welded per (grid edge, level), triangles
   are oriented with their normal along +e_k, and connected components are the surfaces.

How far from integrable (per family, in :attr:`FamilySurfaces.stats`):

- ``twist_*``: |n·(∇×n)|·h_k with n = e_k — the Frobenius obstruction: zero iff the planes
  orthogonal to e_k are tangent to surfaces. Dimensionless (per metric unit).
- ``curl_*``: |∇×(e_k/h_k)|·h_k² from the holonomy around grid faces — zero iff unit metric
  spacing is possible as well (the potential exists).
- ``fit_residual``: RMS over edges of the mismatch between the phase advance and w_ij, in metric
  units (cycles) per edge, and ``fit_relative`` the same divided by the RMS |w|.
- ``singular_cells`` (vortices / degenerate cells skipped), ``unresolved_edges`` (edges longer
  than ``max_edge_advance`` metric units or across an orientation break: raise ``resolution``).
"""

import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

import numpy as np

from ..errors import Cancelled, EngineError, ParameterError
from ..fields3d import eigen3, grid_nodes
from ..io.npz import json_entry, load_npz, save_npz

# the whole package's names, as when it was one module (engine.topology.X)
from .common import (
    _PERMS,  # noqa: F401
    DEFAULTS,
)
from .cutaway import AXES, CUT_MODES, cut_away, split_by_plane  # noqa: F401
from .extraction import (  # noqa: F401
    _CUBE_EDGES,
    _CUBE_EDGES_A,
    _TET_CASES,
    _TETS,
    _TREE,
    _TREE_A,
    _cell_alpha,
    _component_extents,
    _extents_kernel,
    _march,
    _node_advances,
    _tet_cases,
    compact_mesh,
    extract_levels,
    surface_components,
)
from .integrability import (
    _summary,  # noqa: F401
    integrability,
)
from .orientation import _best_perm, _coherence, _match_families, match_families  # noqa: F401
from .phase import (  # noqa: F401
    _coarsen,
    _connections,
    _degrees,
    _dot,
    _find_root,
    _gs_sweeps,
    _normalise_components,
    _phase_amplitude,
    _prolong,
    _union_find_labels,
    _unit_phasors,
    connected_components,
    edge_advances,
    fit_phase,
    phase_and_amplitude,
)


# ----------------------------------------------------------------------------------------------
# orchestration
# ----------------------------------------------------------------------------------------------
class FamilySurfaces:
    """The tensor surfaces of one family.

    verts (V, 3) float64 Euclidean, faces (F, 3) int64 (normals along +e_k, the direction of
    increasing potential), surface_id (F,) int32 (0 = largest surface), stats (dict, see
    :func:`integrability` plus counts).
    """

    def __init__(self, family, verts, faces, surface_id, stats):
        self.family = family
        self.verts = verts
        self.faces = faces
        self.surface_id = surface_id
        self.stats = stats

    @property
    def n_surfaces(self):
        return int(self.surface_id.max()) + 1 if len(self.surface_id) else 0

    def surface(self, sid):
        """(verts, faces) of surface ``sid`` alone."""
        return compact_mesh(self.verts, self.faces, self.surface_id == sid)


class SurfaceSet:
    """Result of :func:`tensor_surfaces`: one :class:`FamilySurfaces` per requested family."""

    def __init__(self, families, bbox, params, source, timings):
        self.families = families
        self.bbox = bbox
        self.params = params
        self.source = source
        self.timings = timings

    def family(self, k):
        for f in self.families:
            if f.family == k:
                return f
        raise KeyError(k)

    def save_npz(self, path):
        """Write ``verts_k``, ``faces_k``, ``surface_id_k`` per family k, plus ``families``,
        ``bbox`` and JSON strings ``params``, ``source``, ``stats`` (per family), atomically."""
        arrays = {
            "families": np.array([f.family for f in self.families], np.int64),
            "bbox": np.asarray(self.bbox, np.float64),
        }
        for f in self.families:
            arrays[f"verts_{f.family}"] = np.asarray(f.verts, np.float64)
            arrays[f"faces_{f.family}"] = np.asarray(f.faces, np.int64)
            arrays[f"surface_id_{f.family}"] = np.asarray(f.surface_id, np.int32)
        arrays["params"] = self.params
        arrays["source"] = self.source
        arrays["stats"] = {str(f.family): f.stats for f in self.families}
        arrays["timings"] = self.timings
        save_npz(path, arrays)


def load_surfaces_npz(path):
    """Read a file written by :meth:`SurfaceSet.save_npz` back into a :class:`SurfaceSet`."""
    z = load_npz(path, "tensor-surfaces", required=("families", "bbox", "params", "source", "stats", "timings"))
    fams = []
    stats = json_entry(z, "stats", path)
    for k in z["families"]:
        k = int(k)
        need = [f"verts_{k}", f"faces_{k}", f"surface_id_{k}"]
        missing = [n for n in need if n not in z]
        if missing:
            raise EngineError(f"{path}: not a tensor-surfaces file (array {missing[0]!r} is missing)")
        fams.append(FamilySurfaces(k, *(z[n] for n in need), stats.get(str(k), {})))
    return SurfaceSet(
        fams, z["bbox"], json_entry(z, "params", path), json_entry(z, "source", path), json_entry(z, "timings", path)
    )


def analysis_shape(bbox, resolution):
    """(nx, ny, nz): ``resolution`` nodes along the longest side, the others in proportion (≥ 2)."""
    n = int(resolution)
    if n < 4:
        raise ParameterError(f"resolution must be at least 4 nodes along the longest side, got {resolution!r}")
    ext = np.asarray(bbox[3:], float) - np.asarray(bbox[:3], float)
    return tuple(max(2, int(round((n - 1) * e / ext.max())) + 1) for e in ext)


def _check_params(families, min_alignment, max_edge_advance, min_faces):
    fams = tuple(int(k) for k in families)
    if not fams or any(k not in (0, 1, 2) for k in fams) or len(set(fams)) != len(fams):
        raise ParameterError(f"families must be distinct values among 0, 1, 2, got {families!r}")
    if not 0.0 <= min_alignment < 1.0:
        raise ParameterError(f"min_alignment must be in [0, 1), got {min_alignment!r}")
    if not 0.0 < max_edge_advance < 0.5:
        raise ParameterError(f"max_edge_advance must be in (0, 0.5) metric units, got {max_edge_advance!r}")
    if int(min_faces) < 1:
        raise ParameterError(f"min_faces must be at least 1, got {min_faces!r}")
    return fams


def _family_surfaces(
    k,
    u_k,
    h_k,
    checkpoint,
    spacing,
    nodes,
    shape,
    seed,
    min_alignment,
    max_edge_advance,
    min_faces,
    min_extent,
    coarse_sweeps,
    sweeps,
):
    """Surfaces of family k from its oriented vectors u_k (N, 3) and sizes h_k (N,) on the grid.

    Returns (FamilySurfaces, timings). ``checkpoint()`` raises Cancelled when asked to stop.
    """
    nz, ny, nx = shape
    timings = {}
    t2 = time.perf_counter()
    u = u_k.reshape(nz, ny, nx, 3)
    h = h_k.reshape(nz, ny, nx)
    g = u / h[..., None]
    vu = np.isfinite(h)
    ws, unresolved, n_edges = edge_advances(g, vu, u, spacing, min_alignment, max_edge_advance)
    checkpoint()
    z = fit_phase(ws, shape, seed=seed + k, coarse_sweeps=coarse_sweeps, sweeps=sweeps)
    timings[f"fit_{k}"] = time.perf_counter() - t2
    checkpoint()
    t3 = time.perf_counter()
    theta, amp = phase_and_amplitude(z)
    min_amp = 0.05
    verts, faces, singular = extract_levels(theta, amp, ws, nodes, 0.4, min_amp)
    checkpoint()
    sid, counts = surface_components(len(verts), faces)
    extent = _component_extents(verts, faces, sid, len(counts)) / spacing.max()
    keep = (counts[sid] >= int(min_faces)) & (extent[sid] >= float(min_extent)) if len(sid) else np.zeros(0, np.bool_)
    kept_ids = np.unique(sid[keep])  # ids are ranks by size: keeping a subset keeps the order
    verts, faces = compact_mesh(verts, faces, keep)
    rank = np.full(len(counts), -1, np.int64)
    rank[kept_ids] = np.arange(len(kept_ids))
    sid = rank[sid[keep]].astype(np.int32)
    counts = counts[kept_ids]
    timings[f"extract_{k}"] = time.perf_counter() - t3
    stats = integrability(u, h, ws, spacing, theta, amp, min_amp)
    stats.update(
        surfaces=int(len(counts)),
        faces=int(len(faces)),
        vertices=int(len(verts)),
        singular_cells=singular,
        unresolved_edges=unresolved,
        edges=n_edges,
        size_range=[float(np.nanmin(h)), float(np.nanmax(h))] if vu.any() else None,
        size_median=float(np.nanmedian(h)) if vu.any() else None,
    )
    return FamilySurfaces(k, verts, faces, sid, stats), timings


def tensor_surfaces(
    field,
    resolution=DEFAULTS["resolution"],
    families=DEFAULTS["families"],
    seed=DEFAULTS["seed"],
    min_alignment=DEFAULTS["min_alignment"],
    max_edge_advance=DEFAULTS["max_edge_advance"],
    min_faces=DEFAULTS["min_faces"],
    min_extent=DEFAULTS["min_extent"],
    coarse_sweeps=DEFAULTS["coarse_sweeps"],
    sweeps=DEFAULTS["sweeps"],
    workers=None,
    progress=None,
    cancel=None,
):
    """Tensor surfaces of a 3-D metric field (:mod:`engine.fields3d`), one set per family.

    resolution: analysis-grid nodes along the longest side of the field's box. min_alignment:
    |cos| below which neighbouring eigenvectors count as an orientation break. max_edge_advance:
    largest metric advance (cycles) a grid edge may carry. min_faces: smaller components are
    dropped as fragments, and so are surfaces less than min_extent grid cells across (largest
    bounding-box side), which the analysis grid cannot resolve. progress(fraction, message) and
    cancel() -> bool are optional; a True cancel raises :class:`engine.errors.Cancelled`; both are called from the calling thread only.
    workers: threads for the families (default: one per family, at most the CPU count); the
    result does not depend on it. Same inputs + seed -> same output.
    """
    fams = _check_params(families, min_alignment, max_edge_advance, min_faces)
    timings = {}
    t0 = time.perf_counter()

    def report(fraction, message):
        if cancel is not None and cancel():
            raise Cancelled("tensor surfaces cancelled")
        if progress is not None:
            progress(fraction, message)

    report(0.0, "sampling the metric")
    bbox = np.asarray(field.bbox, np.float64)
    nx, ny, nz = analysis_shape(bbox, resolution)
    nodes_grid = grid_nodes(bbox, (nx, ny, nz))
    shape = (nz, ny, nx)
    spacing = (bbox[3:] - bbox[:3]) / (np.array([nx, ny, nz]) - 1)
    nodes = nodes_grid.reshape(-1, 3)
    rows = field.metric(nodes)
    valid = np.isfinite(rows).all(axis=1)
    lam, vec = eigen3(rows)
    valid &= np.isfinite(lam).all(axis=1) & (lam > 0).all(axis=1)
    timings["sample"] = time.perf_counter() - t0

    report(0.05, "families by continuity")
    t1 = time.perf_counter()
    u_all, h_all = match_families(lam, vec, valid, shape)
    timings["families"] = time.perf_counter() - t1

    opts = dict(
        spacing=spacing,
        nodes=nodes,
        shape=shape,
        seed=seed,
        min_alignment=min_alignment,
        max_edge_advance=max_edge_advance,
        min_faces=min_faces,
        min_extent=min_extent,
        coarse_sweeps=coarse_sweeps,
        sweeps=sweeps,
    )
    stop = threading.Event()

    def checkpoint():
        if stop.is_set():
            raise Cancelled("tensor surfaces cancelled")

    n_workers = max(1, min(len(fams), int(workers) if workers else (os.cpu_count() or 1)))
    done_results = {}
    with ThreadPoolExecutor(max_workers=n_workers) as pool:  # numba kernels release the GIL
        pending = {pool.submit(_family_surfaces, k, u_all[k], h_all[k], checkpoint, **opts): k for k in fams}
        try:
            while pending:
                finished, _ = wait(list(pending), timeout=0.05, return_when=FIRST_COMPLETED)
                for fut in finished:
                    k = pending.pop(fut)
                    done_results[k] = fut.result()
                    if pending:
                        report(0.1 + 0.9 * len(done_results) / len(fams), f"family {k} done")
                if pending and cancel is not None and cancel():
                    raise Cancelled("tensor surfaces cancelled")
        except BaseException:
            stop.set()
            for fut in pending:
                fut.cancel()
            raise
    results = []
    for k in fams:
        fam, fam_timings = done_results[k]
        results.append(fam)
        timings.update(fam_timings)
    timings["total"] = time.perf_counter() - t0
    report(1.0, "done")
    params = dict(
        resolution=int(resolution),
        grid_shape=[nx, ny, nz],
        families=list(fams),
        seed=int(seed),
        min_alignment=float(min_alignment),
        max_edge_advance=float(max_edge_advance),
        min_faces=int(min_faces),
        min_extent=float(min_extent),
        coarse_sweeps=int(coarse_sweeps),
        sweeps=int(sweeps),
    )
    return SurfaceSet(results, bbox, params, field.describe(), timings)
