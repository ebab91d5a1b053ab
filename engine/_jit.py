"""The numba decorators the engine uses.

Kernels are compiled on first use and cached on disk (``cache=True``). The cache directory is
numba's default (next to the sources) unless ``NUMBA_CACHE_DIR`` is set *before* this module is
imported; the Makefile points it to ``.numba_cache/`` and the Blender add-on to the extension's
user directory.

``njit_inline`` is for the tiny functions called per integration stage (field evaluation,
eigenvectors): inlined at numba's IR level, so that the field-data tuple of arrays is not
re-passed (and reference-counted) on every call.
"""

import numba

njit = numba.njit(cache=True, nogil=True, error_model="numpy")
njit_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
