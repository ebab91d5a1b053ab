"""The numba decorators the engine uses.

Kernels are compiled on first use and cached on disk (``cache=True``). The cache directory is
numba's default (next to the sources) unless ``NUMBA_CACHE_DIR`` is set *before* this module is
imported; the Makefile points it to ``.numba_cache/`` and the Blender add-on to the extension's
user directory.

- ``njit``: kernels that Python calls.
- ``njit_inner``: functions called only from compiled code. They get no CPython wrapper, the
  code that boxes and unboxes the arguments for a call from Python (for a tuple of a dozen
  arrays that wrapper is a large part of the function), which cuts the first, compiling run
  by about a tenth. **Calling one from Python crashes the interpreter**;
  ``tests/test_jit_internal.py`` checks that no Python code refers to one.
- ``njit_inline``: the tiny functions called per integration stage (field evaluation,
  eigenvectors): inlined at numba's IR level, so that the field-data tuple of arrays is not
  re-passed (and reference-counted) on every call.

None has a C-callable (cfunc) wrapper: the engine never passes a kernel as a function value.
"""

import numba

_OPTIONS = dict(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)

njit = numba.njit(**_OPTIONS)
njit_inner = numba.njit(no_cpython_wrapper=True, **_OPTIONS)
njit_inline = numba.njit(inline="always", **_OPTIONS)
