"""A one-page visual report of a pseudo-mesh: ``python -m engine report RESULT.npz SOURCE -o report.png``.

The page (a PNG, or an HTML file with the same panels embedded as base64 PNGs and the numbers
as a table) has :data:`PANELS` panels, all from data the engine already computes:

1. the pseudo-mesh (major family blue, minor red, degenerate curves grey, degenerate points
   marked by kind);
2. the metric's anisotropy (λ1 − λ2)/(λ1 + λ2) on a grid;
3. coverage: the share of the metric area within one metric unit of a line of *both*
   families, per map cell, from the probes of :func:`engine.quality.pseudomesh_stats`
   (uncovered probes drawn as dots);
4. cell density: crossings of a major and a minor line per unit metric area ∫√det M, per map
   cell, on a log scale centred on 1.0 (a perfect unit pseudo-mesh): red too dense, blue too
   sparse;
5. the spacing histogram (metric units; the unit band [1/√2, √2] shaded), from ``stats``, and
   on a mesh or a grid the band by the metric's size growth per unit (``spacing.by_growth``);
6. the line-length histogram (metric units);
7. line ends by stop reason (the npz's ``stop_reason``);
8. degenerate points by kind (wedge, trisector) and the number of degenerate curves;
9. the numbers (the same as in ``stats``).

Python: :func:`build_report(pm, field, path)` (what the Blender add-on calls) writes ``path``
(``.png`` or ``.html``) atomically and returns the numbers and the panels' pixel boxes.
matplotlib with the Agg backend; nothing is shown on screen.
"""

import base64
import html
import io
import json
import math
import os

import numpy as np

# the cell-density measure lives in engine.crossings (stats uses it too); re-exported here
from .crossings import BIN_CELLS, MIN_BIN_AREA, _in_cells, _metric_area, crossings, density_cells  # noqa: F401
from .errors import EngineError, ParameterError
from .io.atomic import write_atomic
from .quality import DEFAULT_PROBES, UNIT_BAND, pseudomesh_stats
from .stops import STOP_REASONS

FAMILY_COLOURS = ("#0d38b3", "#c72410")  # major, minor: the figures' palette (scripts/figures/scene.py)
CURVE_COLOUR = "#8c8c8c"  # degenerate curves
KIND_NAMES = ("wedge", "trisector")
PANELS = (
    "pseudo-mesh",
    "anisotropy",
    "coverage",
    "cell density",
    "spacing",
    "line length",
    "stop reasons",
    "degenerate points",
    "numbers",
)
FORMATS = (".png", ".html")
MAP_CELLS = 48  # anisotropy map resolution along the longer side of the domain
DPI = 110
PAGE_INCHES = (12.0, 13.5)


class _Grid:
    """A map grid over the domain: MAP_CELLS cells along the longer side, square cells."""

    def __init__(self, bbox, cells=MAP_CELLS, sub=4):
        x0, y0, x1, y1 = (float(v) for v in bbox)
        w, h = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
        step = max(w, h) / cells
        self.nx, self.ny = max(1, int(math.ceil(w / step - 1e-9))), max(1, int(math.ceil(h / step - 1e-9)))
        self.x0, self.y0, self.step = x0, y0, step
        self.extent = (x0, x0 + self.nx * step, y0, y0 + self.ny * step)
        self.sub = sub

    def bin(self, xy, weights=None):
        """(ny, nx) sums of ``weights`` (default 1) of the points in each cell."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        i = np.clip(((xy[:, 0] - self.x0) / self.step).astype(np.int64), 0, self.nx - 1)
        j = np.clip(((xy[:, 1] - self.y0) / self.step).astype(np.int64), 0, self.ny - 1)
        w = np.ones(len(xy)) if weights is None else np.asarray(weights, dtype=np.float64)
        return np.bincount(j * self.nx + i, weights=w, minlength=self.nx * self.ny).reshape(self.ny, self.nx)

    def samples(self):
        """Centres of sub × sub sample points per cell: (ny·sub, nx·sub, 2)."""
        d = self.step / self.sub
        xs = self.x0 + (np.arange(self.nx * self.sub) + 0.5) * d
        ys = self.y0 + (np.arange(self.ny * self.sub) + 0.5) * d
        X, Y = np.meshgrid(xs, ys)
        return np.stack([X, Y], axis=-1)

    def coarsen(self, values, how="mean"):
        """(ny·sub, nx·sub) -> (ny, nx): mean (NaN ignored: NaN where all are) or sum."""
        v = values.reshape(self.ny, self.sub, self.nx, self.sub)
        if how == "sum":
            return np.nansum(v, axis=(1, 3))
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(v).sum(axis=(1, 3))
            s = np.nansum(v, axis=(1, 3))
            return np.where(ok > 0, s / np.maximum(ok, 1), np.nan)


def metric_maps(field, grid):
    """Anisotropy per map cell (mean over the cell's samples inside the domain; NaN outside)."""
    from .eigen import anisotropy as tensor_anisotropy

    xy = grid.samples()
    t = field.metric(xy.reshape(-1, 2))
    inside = np.isfinite(t).all(axis=1)
    aniso = np.full(len(t), np.nan)
    if inside.any():
        aniso[inside] = tensor_anisotropy(np.ascontiguousarray(t[inside]))
    return {"anisotropy": grid.coarsen(aniso.reshape(xy.shape[:2]))}


# ==============================================================================================
# the numbers
# ==============================================================================================
def _degenerate(pm):
    ex = pm.extras
    out = {"computed": "degenerate_kind" in ex or "degenerate_curves_offsets" in ex}
    kinds = np.asarray(ex.get("degenerate_kind", np.zeros(0, np.int8))).astype(np.int64)
    for k, name in enumerate(KIND_NAMES):
        out[name] = int((kinds == k).sum())
    offs = ex.get("degenerate_curves_offsets")
    out["curves"] = int(max(len(offs) - 1, 0)) if offs is not None else 0
    offs = ex.get("isotropic_regions_offsets")
    out["isotropic_regions"] = int(max(len(offs) - 1, 0)) if offs is not None else 0
    return out


def growth_label(growth):
    """One bin [lo, hi] (hi None: open) of ``spacing.by_growth``: "1.3-2", "> 4"."""
    lo, hi = growth
    return f"> {lo:g}" if hi is None else f"{lo:g}-{hi:g}"


def growth_key(growth):
    """The numbers' name of the spacing band in one bin of ``spacing.by_growth``:
    "in band, size growth 1.3-2" (per metric unit)."""
    return f"in band, size growth {growth_label(growth)}"


def report_numbers(pm, stats, n_crossings, unit_cells):
    """The report's numbers (a flat dict); every one but the last group comes from ``stats``."""
    s, c, f = stats["spacing"], stats["coverage"], stats["fragmentation"]
    a, n = stats["alignment"], stats["counts"]
    nums = {
        "lines": n["lines"],
        "points": n["points"],
        "major lines": n["major"]["lines"],
        "minor lines": n["minor"]["lines"],
        "spacing median": s["median"],
        "spacing p10": s["p10"],
        "spacing p90": s["p90"],
        "spacing in unit band": s["share_unit_band"],
        "spacing values": s["n"],
        "coverage major": c["major"],
        "coverage minor": c["minor"],
        "coverage probes": c["probes"],
        "alignment p50 (deg)": a["p50"],
        "alignment p95 (deg)": a["p95"],
        "median line length": f["median_line_length"],
        "mean line length": f["mean_line_length"],
        "total line length": f["total_length"],
    }
    for row in s.get("by_growth", ()):  # a mesh or a grid: the band by the metric's size growth
        nums[growth_key(row["growth"])] = row["share_unit_band"]
    for reason in STOP_REASONS.values():
        nums[f"ends: {reason}"] = int(n["stop_reasons"].get(reason, 0))
    deg = _degenerate(pm)
    nums.update(
        {
            "wedges": deg["wedge"],
            "trisectors": deg["trisector"],
            "degenerate curves": deg["curves"],
            "isotropic regions": deg["isotropic_regions"],
        }
    )
    nums.update(
        {
            "crossings": int(n_crossings),
            "metric area": float(unit_cells),
            "cell density": (float(n_crossings / unit_cells) if unit_cells > 0 else None),
        }
    )
    return nums


def _fmt(v):
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return f"{int(v)}"
    v = float(v)
    if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        return f"{v:.2e}"
    return f"{v:.4f}" if abs(v) < 10 else f"{v:.1f}"


# ==============================================================================================
# the page
# ==============================================================================================
def _cells_collection(corner, size, values, cmap, norm):
    from matplotlib.collections import PolyCollection

    x, y = corner[:, 0], corner[:, 1]
    w, h = size[:, 0], size[:, 1]
    quads = np.stack(
        [np.stack([x, y], 1), np.stack([x + w, y], 1), np.stack([x + w, y + h], 1), np.stack([x, y + h], 1)], axis=1
    )
    cmap = cmap.with_extremes(bad="#e6e6e6")
    pc = PolyCollection(
        quads, array=np.ma.masked_invalid(values), cmap=cmap, norm=norm, edgecolors="none", antialiased=False
    )
    return pc


def _draw(pm, field, stats, cross, maps, grid, cells, nums):
    """The matplotlib figure and its panel axes (one per :data:`PANELS` entry) + colour-bar axes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LogNorm, Normalize

    fig = plt.figure(figsize=PAGE_INCHES, dpi=DPI, layout="constrained")
    src = stats["source"].get("name", "?")
    fig.suptitle(f"Pseudo-mesh report: {src}  ({nums['lines']} lines, {nums['points']} points)", fontsize=14)
    gs = fig.add_gridspec(3, 3)
    axes = [fig.add_subplot(gs[i // 3, i % 3]) for i in range(len(PANELS))]
    cbars = {}
    x0, y0, x1, y1 = (float(v) for v in field.bbox)

    def frame(ax, title):
        ax.set_title(title, fontsize=10)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)

    def faint_lines(ax):
        ax.add_collection(LineCollection(list(pm.lines()), colors="#000000", alpha=0.12, linewidths=0.3))

    # 1 pseudo-mesh
    ax = axes[0]
    handles = []
    for fam in (0, 1):
        segs = [pm.line(i) for i in range(pm.n_lines) if pm.family[i] == fam]
        handles.append(
            ax.add_collection(
                LineCollection(
                    segs, colors=FAMILY_COLOURS[fam], linewidths=0.5, label=("major family", "minor family")[fam]
                )
            )
        )
    ex = pm.extras
    if "degenerate_curves_offsets" in ex and len(ex["degenerate_curves_offsets"]) > 1:
        cp, co = ex["degenerate_curves_points"], ex["degenerate_curves_offsets"]
        handles.append(
            ax.add_collection(
                LineCollection(
                    [cp[co[i] : co[i + 1]] for i in range(len(co) - 1)],
                    colors=CURVE_COLOUR,
                    linewidths=1.6,
                    label="degenerate curves",
                )
            )
        )
    kinds = np.asarray(ex.get("degenerate_kind", np.zeros(0))).astype(int)
    dpts = np.asarray(ex.get("degenerate_points", np.zeros((0, 2)))).reshape(-1, 2)
    for k, (marker, name) in enumerate((("o", "wedge"), ("^", "trisector"))):
        sel = kinds == k
        if sel.any():
            handles.append(
                ax.scatter(
                    dpts[sel, 0],
                    dpts[sel, 1],
                    s=14,
                    marker=marker,
                    facecolors="none",
                    edgecolors="k",
                    linewidths=0.7,
                    label=name,
                    zorder=3,
                )
            )
    frame(ax, "pseudo-mesh")
    ax.legend(
        handles=handles,
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.07),
        ncol=min(3, len(handles)),
        frameon=False,
    )

    # 2 anisotropy
    ax = axes[1]
    im = ax.imshow(
        maps["anisotropy"],
        origin="lower",
        extent=grid.extent,
        cmap="viridis",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    frame(ax, "metric anisotropy (λ1 − λ2)/(λ1 + λ2)")
    cbars["anisotropy"] = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)

    corner, size, area = cells
    # 3 coverage
    ax = axes[2]
    arr = stats["arrays"]
    pxy, pw, cov = arr["probe_xy"], arr["probe_weight"], arr["probe_covered"]
    both = cov.all(axis=1)
    wsum = _in_cells(pxy, corner, size, pw)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(wsum > 0, _in_cells(pxy, corner, size, pw * both) / wsum, np.nan)
    pc = ax.add_collection(_cells_collection(corner, size, share, matplotlib.colormaps["Reds_r"], Normalize(0.0, 1.0)))
    faint_lines(ax)
    miss = ~both
    if miss.any():
        ax.scatter(
            pxy[miss, 0],
            pxy[miss, 1],
            s=3,
            c="k",
            linewidths=0,
            label=f"{int(miss.sum())} probes not covered by both families",
        )
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.07), frameon=False)
    frame(ax, f"coverage (major {_pct(nums['coverage major'])}, minor {_pct(nums['coverage minor'])})")
    cbars["coverage"] = fig.colorbar(pc, ax=ax, fraction=0.046, pad=0.03, label="share covered by both")

    # 4 cell density
    ax = axes[3]
    counts = _in_cells(cross, corner, size)
    with np.errstate(invalid="ignore", divide="ignore"):
        dens = np.where(area >= MIN_BIN_AREA, counts / np.maximum(area, 1e-300), np.nan)
    dens = np.where(np.isfinite(dens), np.clip(dens, 1 / 8, 8), np.nan)
    pc = ax.add_collection(
        _cells_collection(corner, size, dens, matplotlib.colormaps["RdBu_r"], LogNorm(vmin=1 / 8, vmax=8))
    )
    faint_lines(ax)
    frame(ax, f"cell density: crossings / ∫√det M (all: {_fmt(nums['cell density'])})")
    cb = fig.colorbar(
        pc,
        ax=ax,
        fraction=0.046,
        pad=0.03,
        ticks=[1 / 8, 1 / 4, 1 / 2, 1, 2, 4, 8],
        label="red too dense, blue too sparse",
    )
    cb.ax.set_yticklabels(["⅛", "¼", "½", "1", "2", "4", "8"], fontsize=7)
    cbars["cell density"] = cb

    # 5 spacing histogram
    ax = axes[4]
    sp = arr["spacing"]
    sp = sp[np.isfinite(sp)]
    ax.axvspan(UNIT_BAND[0], UNIT_BAND[1], color="#d9ead3", zorder=0, label="unit band [1/√2, √2]")
    if len(sp):
        ax.hist(np.clip(sp, 0, 3), bins=np.linspace(0, 3, 61), color="#555555", zorder=1)
    ax.axvline(1.0, color="k", lw=0.8, ls="--")
    ax.set_title(
        f"spacing (metric units): median {_fmt(nums['spacing median'])}, {_pct(nums['spacing in unit band'])} in band",
        fontsize=10,
    )
    ax.set_xlabel("spacing to the nearest same-family line", fontsize=8)
    ax.set_ylabel("samples", fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    by_growth = stats["spacing"].get("by_growth")
    if by_growth:  # where the metric's sizes grow fast, lines follow only by ending: the band falls
        parts = [f"{growth_label(r['growth'])}: {_pct(r['share_unit_band'])}" for r in by_growth]
        ax.text(
            0.98,
            0.62,
            "in band by size growth\nper metric unit\n" + "\n".join(parts),
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=7,
        )
    ax.tick_params(labelsize=7)

    # 6 line lengths
    ax = axes[5]
    lengths = pm.line_lengths_metric() if np.isfinite(pm.arclength).all() else np.zeros(0)
    for fam in (0, 1):
        v = lengths[pm.family == fam] if len(lengths) else lengths
        if len(v):
            hi = max(float(np.percentile(lengths, 99)), 1.0)
            ax.hist(
                np.clip(v, 0, hi),
                bins=np.linspace(0, hi, 41),
                histtype="step",
                lw=1.3,
                color=FAMILY_COLOURS[fam],
                label=("major", "minor")[fam],
            )
    ax.set_title(f"line length (metric units): median {_fmt(nums['median line length'])}", fontsize=10)
    ax.set_xlabel("metric length of a line", fontsize=8)
    ax.set_ylabel("lines", fontsize=8)
    if len(lengths):
        ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)

    # 7 stop reasons
    ax = axes[6]
    names = list(STOP_REASONS.values())
    vals = [nums[f"ends: {r}"] for r in names]
    bars = ax.barh(names, vals, color="#555555")
    ax.bar_label(bars, fontsize=7, padding=2)
    ax.invert_yaxis()
    ax.set_title(f"line ends by stop reason ({2 * nums['lines']} ends)", fontsize=10)
    ax.set_xlim(0, max(vals + [1]) * 1.18)
    ax.tick_params(labelsize=7)

    # 8 degenerate points
    ax = axes[7]
    names = ["wedges", "trisectors", "degenerate curves", "isotropic regions"]
    vals = [nums[k] for k in names]
    bars = ax.barh(names, vals, color=["#555555", "#555555", CURVE_COLOUR, "#bbbbbb"])
    ax.bar_label(bars, fontsize=7, padding=2)
    ax.invert_yaxis()
    ax.set_xlim(0, max(vals + [1]) * 1.18)
    deg = _degenerate(pm)
    ax.set_title("degenerate points by kind" + ("" if deg["computed"] else " (not in this file)"), fontsize=10)
    ax.tick_params(labelsize=7)

    # 9 numbers
    ax = axes[8]
    ax.axis("off")
    keys = [
        "spacing median",
        "spacing p10",
        "spacing p90",
        "spacing in unit band",
        "coverage major",
        "coverage minor",
        "alignment p95 (deg)",
        "median line length",
        "crossings",
        "metric area",
        "cell density",
        "major lines",
        "minor lines",
    ]
    rows = [[k, _fmt(nums[k])] for k in keys]
    tab = ax.table(
        cellText=rows, colLabels=["measure", "value"], loc="upper center", cellLoc="left", colWidths=[0.62, 0.34]
    )
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    tab.scale(1.0, 1.22)
    ax.set_title("numbers (as `stats`)", fontsize=10)
    assert len(axes) == len(PANELS), f"report: {len(axes)} panels, expected {len(PANELS)}"
    return fig, axes, cbars


def _pct(v):
    return "–" if v is None else f"{100.0 * v:.1f} %"


def _panel_boxes(fig, axes, cbars):
    """Pixel boxes (c0, r0, c1, r1; rows from the top) of each panel: the axes' own area, and
    the extended area with titles, labels and colour bar (for the HTML crops)."""
    fig.canvas.draw()
    fig.set_layout_engine("none")  # the boxes stay where the layout put them
    renderer = fig.canvas.get_renderer()
    H = fig.bbox.height
    out = []
    for name, ax in zip(PANELS, axes):
        p = ax.get_window_extent(renderer)
        t = ax.get_tightbbox(renderer)
        if name in cbars:
            from matplotlib.transforms import Bbox

            t = Bbox.union([t, cbars[name].ax.get_tightbbox(renderer)])
        box = [int(math.floor(p.x0)), int(math.floor(H - p.y1)), int(math.ceil(p.x1)), int(math.ceil(H - p.y0))]
        ext = [
            max(0, int(t.x0) - 4),
            max(0, int(H - t.y1) - 4),
            min(int(fig.bbox.width), int(t.x1) + 4),
            min(int(H), int(H - t.y0) + 4),
        ]
        out.append({"name": name, "box_px": box, "extended_px": ext})
    return out


def render(pm, field, probes=DEFAULT_PROBES, seed=0, **stats_options):
    """Everything the report shows: (png bytes, numbers dict, panels [{name, box_px, extended_px}],
    stats dict). ``probes``, ``seed`` and ``stats_options`` go to
    :func:`engine.quality.pseudomesh_stats`. Raises :class:`EngineError` if ``pm`` does not match
    ``field``."""
    check_match(pm, field)
    stats = pseudomesh_stats(pm, field, probes=probes, seed=seed, details=True, **stats_options)
    cross = crossings(pm)
    unit_cells = float(field.unit_cells())
    nums = report_numbers(pm, stats, len(cross), unit_cells)
    grid = _Grid(field.bbox)
    maps = metric_maps(field, grid)
    cells = density_cells(field)
    fig, axes, cbars = _draw(pm, field, stats, cross, maps, grid, cells, nums)
    try:
        panels = _panel_boxes(fig, axes, cbars)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return buf.getvalue(), nums, panels, stats


def check_match(pm, field):
    """Refuse a pseudo-mesh that was not traced from ``field`` (another source recorded in its
    meta, or most of it outside the field's domain)."""
    name = (pm.source or {}).get("name")
    want = field.describe().get("name")
    if name is not None and want is not None and name != want and os.path.basename(str(want)) != name:
        raise EngineError(f"the pseudo-mesh was traced from {name!r}, not from {want!r}: give its source")
    if pm.n_points == 0:
        raise EngineError("the pseudo-mesh has no lines: nothing to report")
    mid = pm.points
    inside = np.isfinite(field.metric(mid)).all(axis=1)
    if inside.mean() < 0.95:
        raise EngineError(
            f"{100 * (1 - inside.mean()):.0f} % of the pseudo-mesh's points are outside the domain "
            f"of {want!r}: the source does not match the pseudo-mesh"
        )


def html_page(png, nums, panels, title):
    """The HTML report: each panel cropped from the page PNG (base64) and the numbers as a table."""
    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        page = im.convert("RGB")
        crops = []
        for p in panels:
            buf = io.BytesIO()
            page.crop(tuple(p["extended_px"])).save(buf, format="PNG", optimize=True)
            crops.append((p["name"], base64.b64encode(buf.getvalue()).decode("ascii")))
    figs = "\n".join(
        f'<figure><img alt="{html.escape(n)}" src="data:image/png;base64,{b}">'
        f"<figcaption>{html.escape(n)}</figcaption></figure>"
        for n, b in crops
        if n != "numbers"
    )
    rows = "\n".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(_fmt(v))}</td></tr>" for k, v in nums.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:2em;color:#222}} .grid{{display:flex;flex-wrap:wrap;gap:1em}}
figure{{margin:0}} img{{max-width:420px}} table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:2px 8px}}
td:last-child{{text-align:right;font-variant-numeric:tabular-nums}}</style></head>
<body><h1>{html.escape(title)}</h1>
<div class="grid">
{figs}
</div>
<h2>Numbers</h2>
<p>Spacing and line lengths in metric units; coverage as shares of the metric area; cell density =
crossings of a major and a minor line per unit of ∫√det M (1.0 for a perfect unit pseudo-mesh).</p>
<table id="numbers"><tr><th>measure</th><th>value</th></tr>
{rows}
</table>
<script type="application/json" id="numbers-json">{html.escape(json.dumps(nums))}</script>
</body></html>
"""


def build_report(pm, field, path, probes=DEFAULT_PROBES, seed=0, **stats_options):
    """Write the report of pseudo-mesh ``pm`` against ``field`` to ``path`` (``.png`` or ``.html``,
    atomically). Returns {"path", "numbers", "panels"}; raises :class:`EngineError` on a bad
    extension, a pseudo-mesh that does not match the field, or an unwritable path."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ParameterError(f"{path}: a report is {' or '.join(FORMATS)}, not {ext or '(no extension)'!r}")
    png, nums, panels, _ = render(pm, field, probes=probes, seed=seed, **stats_options)
    write_report(path, png, nums, panels, pm)
    return {"path": path, "numbers": nums, "panels": panels}


def write_report(path, png, nums, panels, pm):
    """Write a rendered report (:func:`render`'s outputs) to ``path``: the PNG, or the HTML page
    embedding it (by the suffix), atomically."""
    if path.lower().endswith(".html"):
        title = f"Pseudo-mesh report: {(pm.source or {}).get('name', '?')}"
        data = html_page(png, nums, panels, title).encode("utf-8")
    else:
        data = png
    write_atomic(path, lambda f: f.write(data))
