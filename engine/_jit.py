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
- ``njit_borrowing``: ``njit_inner`` functions that only use the arrays they are given
  (read and write their elements) and neither create nor return one; they may call functions
  that do. Compiled without numba's reference counting (NRT): each array argument costs no
  incref/decref pair at entry and exit, even a borrowed one's (a call with a tuple of eight
  borrowed arrays: 80 ns with NRT, 8 ns without, on this project's VM). A function that
  allocates fails to compile under it ("NRT required but not enabled"); one that returned an
  argument would hand its caller a reference it never took, so none may.
- ``njit_inline``: the tiny functions called per integration stage (field evaluation,
  eigenvectors): inlined at numba's IR level, so that the field-data tuple of arrays is not
  re-passed (and reference-counted) on every call.

None has a C-callable (cfunc) wrapper: the engine never passes a kernel as a function value.

**Borrowed arrays.** Every array that crosses a compiled call is reference-counted by an atomic
add at the callee's entry and another at its exit (numba's NRT), and the tracer's inner calls
pass namedtuples of a dozen arrays (the field, the item stores): on a P1 field those atomics took
a third of the trace time. :func:`borrowed` gives a view of an array without its NRT meminfo,
which numba does not count; the tracer's entry kernels (``placement.trace_lines``,
``metric_probes``, ``fields._metric_many``) borrow what they were given
and pass the views down (``borrowed(fd)`` borrows every array of a namedtuple, nested ones
included).

**One cache folder per engine source.** numba checks a cached kernel against its own source
file only, but the engine inlines functions across modules (``fields.metric_at`` into the
integrator's kernels): after an edit of ``fields.py`` (or an upgrade of the extension) the
cached integrator would still run the old field code. So the cache goes to a subfolder named
after a hash of every ``engine/*.py`` file (:func:`source_stamp`): a changed engine compiles
afresh, an unchanged one loads its cache. The base folder is ``NUMBA_CACHE_DIR`` (or the
``numba.config.CACHE_DIR`` the Blender add-on sets); without one, numba's default (next to the
sources) is kept.
"""

import hashlib
import os

import numba
import numba.core.cgutils
import numba.extending
import numpy as np


def source_stamp(root=None):
    """12 hex digits of a hash of every ``.py`` file under ``root`` (default: the engine), by
    relative name and content."""
    root = root or os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.sha1()
    for folder, dirs, files in sorted(os.walk(root)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            path = os.path.join(folder, name)
            digest.update(os.path.relpath(path, root).encode())
            with open(path, "rb") as f:
                digest.update(f.read())
    return digest.hexdigest()[:12]


def _cache_folder():
    base = numba.config.CACHE_DIR
    if base and os.path.basename(os.path.normpath(base)) != f"engine-{STAMP}":
        numba.config.CACHE_DIR = os.path.join(base, f"engine-{STAMP}")


STAMP = source_stamp()
_cache_folder()

NUMBA_LAZY_LOAD_VERSION = "0.68.1"  # the numba whose Cache.load_overload lazy_cache_loads replaces


def lazy_cache_loads():
    """Load cached kernels without first loading numba's whole compiler (once per process).

    numba's ``Cache.load_overload`` starts with ``target_context.refresh()``: it imports and
    installs every typing and lowering registry (numpy's array functions, linalg, random, typed
    containers, ...), about 0.3–0.7 s, before the first cached kernel of a process can load,
    though loading machine code from the cache types and lowers nothing. Replaced by the only
    part a loaded kernel needs, the NRT runtime (``rtsys.initialize``, which refresh does
    first); a real compilation still refreshes the context itself (``compile_extra``), so a
    kernel compiled later sees every registry. Applied only to the numba version it was read
    from (:data:`NUMBA_LAZY_LOAD_VERSION`, the one the project pins); returns whether it is on.
    ``tests/test_jit_lazy_load.py`` checks that a warm-cache trace loads no registry and that a
    kernel compiled after it still works."""
    from numba.core import caching
    from numba.core.runtime import rtsys

    if getattr(caching.Cache.load_overload, "engine_lazy", False):
        return True
    if numba.__version__ != NUMBA_LAZY_LOAD_VERSION or not hasattr(caching.Cache, "_load_overload"):
        return False

    def load_overload(self, sig, target_context):
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    load_overload.engine_lazy = True
    caching.Cache.load_overload = load_overload
    _cached_symbol_names()
    _cached_nrt_library()
    _inner_code_on_demand()
    return True


def _cached_symbol_names():
    """Cached kernels load without walking their symbols one by one.

    numba caches a kernel as its machine code plus its LLVM bitcode "for linking" (a later
    compilation that calls the kernel inlines it from there). Loading parses that bitcode, then
    walks its every function and global through llvmlite, one FFI call per symbol, to record
    the names the JIT engine defines (a lookup of a missing name must return 0, not abort in
    LLVM): 0.17 s of a fresh process's 16 cached loads. Here the defined names are stored with
    the cached kernel when it is saved (computed from the same module, when compiling dwarfs
    the cost) and loading adds them to the engine's set. The bitcode is still parsed at load
    (deferring it to the first link would save 0.12 s more; README, "Fresh process", says why
    it is not done). A cache entry saved without the names (two-part data) loads as numba
    loads it."""
    from llvmlite import binding as llvm
    from numba.core.codegen import CPUCodeLibrary

    original_unserialize = CPUCodeLibrary._unserialize.__func__

    def serialize_using_object_code(self):
        self._ensure_finalized()
        linking = self._get_module_for_linking()
        if getattr(self, "_engine_inner", False):  # no machine code (_inner_code_on_demand)
            return (self.name, INNER_KIND, linking.as_bitcode())
        data = (self._get_compiled_object(), linking.as_bitcode(), _defined_names(linking))
        return (self.name, "object", data)

    def unserialize(cls, codegen, state):
        name, kind, data = state
        if kind == INNER_KIND:
            self = codegen.create_library(name)
            self._engine_inner = True
            self._shared_module = llvm.parse_bitcode(data)
            self._finalized = True
            return self
        if kind != "object" or len(data) != 3:
            return original_unserialize(cls, codegen, state)
        object_code, shared_bitcode, names = data
        self = codegen.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._shared_module = llvm.parse_bitcode(shared_bitcode)
        self._finalize_final_module()
        self._codegen._engine._defined_symbols.update(names)
        return self

    CPUCodeLibrary.serialize_using_object_code = serialize_using_object_code
    CPUCodeLibrary._unserialize = classmethod(unserialize)


#: The cache's library kind of an ``njit_inner``/``njit_borrowing`` function: its LLVM bitcode
#: for linking only (:func:`_inner_code_on_demand`).
INNER_KIND = "engine-inner-bitcode"


def _inner_code_on_demand():
    """No machine code for functions only compiled code calls (``njit_inner``, ``njit_borrowing``,
    numba's own overload implementations: every function compiled without a CPython wrapper).

    numba turns each function it compiles into machine code at once: it links the function's
    callees into its module, runs LLVM's full module optimisation over the whole and generates
    the code, then does it all again for every caller, which links the same callees (and the
    function) once more. A caller never uses a callee's machine code, only its IR, and Python
    cannot call a function without a wrapper, so for those the first pass was wasted: of a first,
    compiling trace of eq13 (2026-12-24), 109 module optimisations took 5.0 s and 88 of them
    were such functions'. Here such a library, when numba asks for its entry point, is linked
    but neither optimised nor generated (its entry point is 0: still never to be called from
    Python); a caller links its function-level optimised IR and optimises the whole once, as it
    did before (the inner optimisation was redone there anyway). Cached, it is stored as that IR
    (:data:`INNER_KIND`), so a new caller in a later process still links it from the cache.
    Same machine code for the entry kernels (the golden outputs do not move). Applied with
    :func:`lazy_cache_loads` (the numba version it was read from); ``tests/test_jit_inner.py``
    checks it."""
    from numba._dynfunc import make_function
    from numba.core import codegen, cpu
    from numba.core.compiler_lock import require_global_compiler_lock
    from numba.core.environment import lookup_environment

    original_executable = cpu.CPUContext.get_executable
    if getattr(original_executable, "engine_inner", False):
        return
    original_finalize = codegen.CPUCodeLibrary.finalize
    original_set_env = codegen.JITCPUCodegen.set_env

    def get_executable(self, library, fndesc, env):
        if _is_inner(library, fndesc):
            library._engine_inner = True
            name = fndesc.qualname.split(".")[-1]
            return make_function(fndesc.lookup_module(), name, "called from compiled code only", 0, env, (library,))
        cfunc = original_executable(self, library, fndesc, env)
        # the environments of the callees linked in (numba set them in their own libraries,
        # which now have none; a cached kernel's are set the same way when it loads)
        own = self.get_env_name(fndesc)
        for gv in library._final_module.global_variables:
            if gv.name.startswith("_ZN08NumbaEnv") and gv.name != own:
                callee_env = lookup_environment(gv.name)
                if callee_env is not None:
                    library.codegen.set_env(gv.name, callee_env)
        return cfunc

    def finalize(self):
        if not getattr(self, "_engine_inner", False):
            return original_finalize(self)
        require_global_compiler_lock()
        self._raise_if_finalized()
        seen = set()
        for library in self._linking_libraries:
            if library not in seen:
                seen.add(library)
                self._reload_init.update(library._reload_init)
                self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        self._final_module.verify()
        self._finalize_dynamic_globals()
        self._finalized = True

    def set_env(self, env_name, env):
        if self._engine.get_global_value_address(env_name):  # 0: in no generated code
            original_set_env(self, env_name, env)

    get_executable.engine_inner = True
    cpu.CPUContext.get_executable = get_executable
    codegen.CPUCodeLibrary.finalize = finalize
    codegen.JITCPUCodegen.set_env = set_env


def save_entry_kernels_only():
    """From now on this process saves to the cache only kernels Python calls, never the inner
    functions of :func:`_inner_code_on_demand` (engine.warmup's compile helper)."""
    from numba.core import caching

    original = caching.Cache.save_overload
    if getattr(original, "engine_entries_only", False):
        return

    def save_overload(self, sig, data):
        if not getattr(getattr(data, "library", None), "_engine_inner", False):
            original(self, sig, data)

    save_overload.engine_entries_only = True
    caching.Cache.save_overload = save_overload


def _is_inner(library, fndesc):
    """Whether ``library`` holds a function compiled without a CPython wrapper: flagged when it
    was compiled or loaded, or (being compiled, not finalized) has no wrapper function."""
    if getattr(library, "_engine_inner", False):
        return True
    if library._finalized:
        return False
    try:
        library._final_module.get_function(fndesc.llvm_cpython_wrapper_name)
    except NameError:
        return True
    return False


#: Whether this process took numba's NRT module from the cache (:func:`_cached_nrt_library`).
NRT_STATE = {"from_cache": False}


def _cached_nrt_library():
    """numba's NRT module (the atomic reference counts, ``NRT_MemInfo_data_fast``, ...) from
    the cache instead of compiled by LLVM in every process.

    numba builds that module's IR and compiles it when the first kernel of a process loads:
    50 ms of a fresh process's first trace (cProfile, 2026-12-17), every time. Here the
    compiled library is kept like a kernel (its object code, its bitcode for linking and its
    defined names: ``serialize_using_object_code`` above) in ``nrt-<key>.bin`` of the cache
    folder, the key a hash of numba's and llvmlite's versions, the codegen's target (triple,
    CPU, features) and the module's IR text; a missing, stale or unreadable file is compiled
    and written again (atomically). Without a cache folder numba compiles it as before."""
    import pickle

    import llvmlite
    from numba.core.runtime import nrtdynmod

    original = nrtdynmod.compile_nrt_functions
    if getattr(original, "engine_cached", False):
        return

    def compile_nrt_functions(ctx):
        base = numba.config.CACHE_DIR
        if not base:
            return original(ctx)
        ir_mod, library = nrtdynmod.create_nrt_module(ctx)
        codegen = ctx.codegen()
        key = repr((numba.__version__, llvmlite.__version__, codegen.magic_tuple(), str(ir_mod)))
        path = os.path.join(base, f"nrt-{hashlib.sha1(key.encode()).hexdigest()[:16]}.bin")
        try:
            with open(path, "rb") as f:
                state = pickle.load(f)
            loaded = codegen.unserialize_library(state)
            NRT_STATE["from_cache"] = True
            return loaded
        except Exception:  # missing, truncated, written by another numba: compile it anew
            pass
        library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        try:
            os.makedirs(base, exist_ok=True)
            tmp = f"{path}.{os.getpid()}.tmp"
            with open(tmp, "wb") as f:
                pickle.dump(library.serialize_using_object_code(), f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError:  # a read-only cache folder: compiled each time, as numba does
            pass
        return library

    compile_nrt_functions.engine_cached = True
    nrtdynmod.compile_nrt_functions = compile_nrt_functions


def _defined_names(mod):
    """The functions and globals the llvmlite module ``mod`` defines (declarations left out), as
    numba's ``JitEngine._load_defined_symbols`` collects them."""
    return tuple(gv.name for gsets in (mod.functions, mod.global_variables) for gv in gsets if not gv.is_declaration)


lazy_cache_loads()

# NRT is on explicitly (numba's default): a kernel first compiled as the callee of an
# njit_borrowing function would otherwise inherit that caller's "no NRT" and fail to allocate.
_OPTIONS = dict(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True, _nrt=True)

njit = numba.njit(**_OPTIONS)
njit_inner = numba.njit(no_cpython_wrapper=True, **_OPTIONS)
njit_borrowing = numba.njit(no_cpython_wrapper=True, **dict(_OPTIONS, _nrt=False))
njit_inline = numba.njit(inline="always", **_OPTIONS)


def _borrow_value(context, builder, ty, value):
    """``value`` of numba type ``ty`` with every array in it (itself, or the fields of a
    (named) tuple, nested) stripped of its NRT meminfo and parent; other members unchanged."""
    if isinstance(ty, numba.types.Array):
        src = context.make_array(ty)(context, builder, value=value)
        dst = context.make_array(ty)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = numba.core.cgutils.get_null_value(dst.meminfo.type)
        dst.parent = numba.core.cgutils.get_null_value(dst.parent.type)
        return dst._getvalue()
    if isinstance(ty, numba.types.BaseTuple):
        for i, member in enumerate(ty.types):
            if _holds_arrays(member):
                part = _borrow_value(context, builder, member, builder.extract_value(value, i))
                value = builder.insert_value(value, part, i)
    return value


def _holds_arrays(ty):
    if isinstance(ty, numba.types.Array):
        return True
    return isinstance(ty, numba.types.BaseTuple) and any(_holds_arrays(t) for t in ty.types)


@numba.extending.intrinsic
def borrowed(typingctx, value):
    """The same array (same type, data, shape and strides) without its NRT meminfo: numba
    does not reference-count it (see the module docstring). Given a (named) tuple, the same
    tuple with every array in it borrowed, nested tuples included (the field data, an item
    store and its quadtree, the seed heap). A kernel may borrow the arrays it was *given* (the
    caller holds them for the whole call) and pass the views down; it must never return or
    store one (boxing it for Python crashes the interpreter), nor borrow an array it may
    replace (a buffer it grows)."""
    if not _holds_arrays(value):
        return None

    def codegen(context, builder, signature, args):
        return _borrow_value(context, builder, value, args[0])

    return value(value), codegen


@njit_inline
def searchsorted_left(a, x):
    """``np.searchsorted(a, x)`` (side 'left') for a sorted 1-D array: the first i with
    a[i] ≥ x, len(a) if none. Kernels use this, not numba's ``np.searchsorted``: a cached kernel
    that calls numba's rebuilds its environment in ``numba.np.arraymath``, whose import checks
    for a BLAS by importing ``scipy.linalg`` where SciPy is installed (0.18 s of a fresh
    process's first trace here; SciPy came with mmgpy)."""
    lo = 0
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit_inline
def grown(a, n, cap):
    """A new C-contiguous array of ``cap`` rows (``a``'s dtype and row shape) holding the first
    ``n`` rows of ``a`` (C-contiguous): the kernels' buffer growth. A loop, not
    ``b[:n] = a[:n]``: numba compiles a slice assignment's shape-mismatch error, whose message
    formats the shapes (str, join: about 3 s per array rank of a first, compiling run)."""
    b = np.empty((cap,) + a.shape[1:], a.dtype)
    row = a.size // a.shape[0] if a.shape[0] > 0 else 1
    src = a.reshape(a.size)
    dst = b.reshape(b.size)
    for k in range(n * row):
        dst[k] = src[k]
    return b
