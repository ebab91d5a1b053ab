"""The contact sheet: every rendered figure scaled to one width, stacked with its title (Pillow)."""

import os

from PIL import Image, ImageDraw, ImageFont

SHEET_WIDTH = 1200       # pixels
COLUMNS = 3
PAD = 12                 # pixels
TITLE_PX = 14
MAX_ASPECT = 0.8         # thumbnails at most this high relative to the cell width
ASCII = str.maketrans({"ε": "eps", "ω": "w", "–": "-", "×": "x"})   # glyphs the default font lacks


def _font(size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:        # Pillow < 10.1
        return ImageFont.load_default()


def contact_sheet(out, summaries, name="contact_sheet.png", colors=64):
    """Write ``out/name``: the figures of ``summaries`` (from render_figure) in COLUMNS columns."""
    cell_w = (SHEET_WIDTH - (COLUMNS + 1) * PAD) // COLUMNS
    font = _font(TITLE_PX)
    cells = []
    for s in summaries:
        with Image.open(os.path.join(out, s["image"])) as im:
            im = im.convert("RGB")
            f = min(1.0, cell_w / im.width, MAX_ASPECT * cell_w / im.height)   # shrink to the cell, never enlarge
            w, h = max(1, round(im.width * f)), max(1, round(im.height * f))
            title = f"Fig. {s['figure']}: {s['doc'].splitlines()[0] if s['doc'] else ''}"
            cells.append((title.translate(ASCII), im.resize((w, h), Image.Resampling.LANCZOS) if f < 1 else im))
    rows = [cells[i:i + COLUMNS] for i in range(0, len(cells), COLUMNS)]
    row_h = [max(c[1].height for c in row) + TITLE_PX + 2 * PAD for row in rows]
    sheet = Image.new("RGB", (SHEET_WIDTH, sum(row_h) + PAD), "white")
    draw = ImageDraw.Draw(sheet)
    y = PAD
    for row, rh in zip(rows, row_h):
        for k, (title, im) in enumerate(row):
            x = PAD + k * (cell_w + PAD)
            draw.text((x, y), _fit(draw, title, font, cell_w), fill=(20, 20, 20), font=font)
            sheet.paste(im, (x + (cell_w - im.width) // 2, y + TITLE_PX + PAD // 2))
        y += rh
    path = os.path.join(out, name)
    sheet.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(path, optimize=True)
    return path


def _fit(draw, text, font, width):
    """``text`` cut (with an ellipsis) to fit ``width`` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"
