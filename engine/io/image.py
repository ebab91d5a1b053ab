"""Images (``.png``, ``.jpg``, anything Pillow reads) as a solution on the pixel grid.

Pixel centres are the grid nodes: node (i, j) is at (x, y) = (i, j) Euclidean units, 1 unit =
1 pixel, y up (row 0 of the array is the *bottom* row of the picture). The grey level is the
ITU-R 601 luma of the picture scaled to [0, 1] (0 black, 1 white).
"""

import numpy as np

from ..errors import SourceError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".gif", ".webp", ".pgm", ".ppm")


def read_grey(path, max_pixels=None):
    """Grey levels (ny, nx) float64 in [0, 1] with row 0 at the bottom (y up).

    ``max_pixels``: refuse larger images (from the header, before decoding them)."""
    import warnings

    from PIL import Image, UnidentifiedImageError

    path = str(path)
    bomb_limit = Image.MAX_IMAGE_PIXELS
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            if max_pixels is not None:
                # Pillow's own bomb check (in open) is replaced by ours, just below
                Image.MAX_IMAGE_PIXELS = None
            try:
                img = Image.open(path)
            finally:
                Image.MAX_IMAGE_PIXELS = bomb_limit
        with img:
            nx, ny = img.size
            if max_pixels is not None and nx * ny > max_pixels:
                raise SourceError(
                    f"{path}: the image has {nx} x {ny} = {nx * ny:.4g} pixels; the limit is {max_pixels:.4g} (decoding "
                    f"and tracing it would take about {200 * nx * ny / 1e9:.2g} GB): scale it down, or raise the limit "
                    "with --max-pixels N"
                )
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
    except SourceError:
        raise
    except FileNotFoundError:
        raise SourceError(f"{path}: no such file") from None
    except Image.DecompressionBombError as exc:
        raise SourceError(f"{path}: image too large ({exc}); raise the limit with --max-pixels N") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        raise SourceError(f"{path}: not a readable image ({exc})") from None
    except MemoryError:
        raise SourceError(f"{path}: out of memory while decoding the image") from None
    if grey.ndim != 2 or grey.shape[0] < 3 or grey.shape[1] < 3:
        raise SourceError(f"{path}: image too small ({grey.shape}); at least 3×3 pixels")
    return np.ascontiguousarray(grey[::-1])
