"""The one numba decorator the engine uses.

Kernels are compiled on first use and cached on disk (``cache=True``). The cache directory is
numba's default (next to the sources) unless ``NUMBA_CACHE_DIR`` is set *before* this module is
imported; the Makefile points it to ``.numba_cache/`` and the Blender add-on to the extension's
user directory.
"""

import numba

njit = numba.njit(cache=True, nogil=True, error_model="numpy")
