"""Images (``.png``, ``.jpg``, anything Pillow reads) as a solution on the pixel grid.

Pixel centres are the grid nodes: node (i, j) is at (x, y) = (i, j) Euclidean units, 1 unit =
1 pixel, y up (row 0 of the array is the *bottom* row of the picture). The grey level is the
ITU-R 601 luma of the picture scaled to [0, 1] (0 black, 1 white).
"""

import numpy as np

from ..errors import SourceError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".gif", ".webp", ".pgm", ".ppm")


def read_grey(path):
    """Grey levels (ny, nx) float64 in [0, 1] with row 0 at the bottom (y up)."""
    from PIL import Image, UnidentifiedImageError

    path = str(path)
    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                grey = np.asarray(img, dtype=np.float64)
                top = 65535.0 if mode.startswith("I;16") else max(float(grey.max()), 1.0)
                grey = grey / top
            else:
                if mode in ("RGBA", "LA", "P", "PA"):
                    img = img.convert("RGB")
                grey = np.asarray(img.convert("F"), dtype=np.float64) / 255.0
    except FileNotFoundError:
        raise SourceError(f"{path}: no such file") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise SourceError(f"{path}: not a readable image ({exc})") from None
    if grey.ndim != 2 or grey.shape[0] < 3 or grey.shape[1] < 3:
        raise SourceError(f"{path}: image too small ({grey.shape}); at least 3×3 pixels")
    return np.ascontiguousarray(grey[::-1])
