"""The contact sheet: every rendered figure, in justified rows without empty cells (Pillow).

Figures are grouped in ROWS; the figures of a row are scaled to one height so that together
they fill the sheet's width (no empty cells whatever their aspect ratios), each with a short
title (TITLES) under it, shrunk until it fits its image's width (never cut).
"""

import os

from PIL import Image, ImageDraw, ImageFont

SHEET_WIDTH = 1200  # pixels
PAD = 12  # pixels
TITLE_PX = 15
MIN_TITLE_PX = 10
ROWS = ((5, 6), (7, 13, 11), (8, 9), (10, 12))  # wide figures together, tall ones together
TITLES = {
    5: "Fig. 5 · eq12: glyphs | MMG | Gmsh | pseudo-mesh",
    6: "Fig. 6 · eq13: glyphs | MMG | Gmsh | pseudo-mesh",
    7: "Fig. 7 · eq13: degenerate curves",
    8: "Fig. 8 · MMG supersonic NACA 0012",
    9: "Fig. 9 · raw, blank | smoothed | raw, filled",
    10: "Fig. 10 · SU2 transonic NACA 0012",
    11: "Fig. 11 · Riemann: photo | MMG | Gmsh; 0, 10, 100 smoothing it.",
    12: "Fig. 12 · SU2 laminar: leading edge | boundary layer",
    13: "Fig. 13 · tensor surfaces",
}


def _font(size):
    for name in ("DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def rows_of(numbers):
    """The figures in ``numbers`` grouped as in ROWS (figures not in ROWS: one row each at the end)."""
    rows = [[n for n in row if n in numbers] for row in ROWS]
    placed = {n for row in rows for n in row}
    rows += [[n] for n in numbers if n not in placed]
    return [r for r in rows if r]


def fit_title(draw, text, width):
    """(font, size) of the largest title size ≤ TITLE_PX whose text fits ``width`` pixels."""
    for size in range(TITLE_PX, MIN_TITLE_PX - 1, -1):
        font = _font(size)
        if draw.textlength(text, font=font) <= width:
            return font, size
    return _font(MIN_TITLE_PX), MIN_TITLE_PX


def layout(sizes, numbers):
    """Per row: (row height, [(number, x, width)]) for images of ``sizes`` {n: (w, h)}."""
    out = []
    for row in rows_of(numbers):
        aspect = sum(sizes[n][0] / sizes[n][1] for n in row)
        avail = SHEET_WIDTH - (len(row) + 1) * PAD
        h = avail / aspect
        x, cells = PAD, []
        for k, n in enumerate(row):
            w = avail - sum(c[2] for c in cells) if k == len(row) - 1 else int(round(h * sizes[n][0] / sizes[n][1]))
            cells.append((n, x, w))
            x += w + PAD
        out.append((int(round(h)), cells))
    return out


def contact_sheet(out, summaries, name="contact_sheet.png", colors=64):
    """Write ``out/name`` from the figures of ``summaries`` (from render_figure); returns its path.
    The layout (pixel boxes of each image and title) is also written as ``name``.json."""
    import json

    images = {}
    for s in summaries:
        with Image.open(os.path.join(out, s["image"])) as im:
            images[s["figure"]] = im.convert("RGB")
    sizes = {n: im.size for n, im in images.items()}
    rows = layout(sizes, list(images))
    scratch = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    height = PAD + sum(h + TITLE_PX + 2 * PAD for h, _ in rows)
    sheet = Image.new("RGB", (SHEET_WIDTH, height), "white")
    draw = ImageDraw.Draw(sheet)
    boxes = []
    y = PAD
    for h, cells in rows:
        for n, x, w in cells:
            im = images[n].resize((w, h), Image.Resampling.LANCZOS)
            sheet.paste(im, (x, y))
            title = TITLES.get(n, f"Fig. {n}")
            font, size = fit_title(scratch, title, w)
            tw = draw.textlength(title, font=font)
            draw.text((x + (w - tw) / 2, y + h + PAD // 2), title, fill=(20, 20, 20), font=font)
            boxes.append(
                {"figure": n, "image_px": [x, y, x + w, y + h], "title": title, "title_px": size, "title_width": tw}
            )
        y += h + TITLE_PX + 2 * PAD
    path = os.path.join(out, name)
    # octree keeps the families' hues (median cut turned the thin blue lines grey)
    sheet.quantize(colors=colors, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(path, optimize=True)
    with open(os.path.splitext(path)[0] + ".json", "w") as fh:
        json.dump({"width": SHEET_WIDTH, "height": height, "cells": boxes}, fh, indent=1)
    return path
