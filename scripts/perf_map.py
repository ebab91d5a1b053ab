"""Profile the engine's compiled code with Linux ``perf``: a map of numba's functions for perf.

perf samples numba's machine code as anonymous JIT memory unless the process leaves a map
``/tmp/perf-<pid>.map`` (one "start size name" line per function, hexadecimal). numba writes
none, so this script builds it: it keeps every object file numba compiles or loads from its
cache (ELF; :func:`install`), reads their function symbols (:func:`elf_functions`), places them
with the addresses the JIT engine gives their global symbols and writes the map at the end of
the run (:func:`write_map`). Then, for a benchmark case::

    perf record -F 1999 -g -o /tmp/peer.data .venv/bin/python scripts/perf_map.py peer --d-sep 0.008
    perf report -i /tmp/peer.data --no-children --sort symbol --stdio -g none | \\
        .venv/bin/python scripts/perf_map.py --summary

The summary folds numba's mangled names into ``module.function`` (engine.fields.locate_in)
and prints each one's share of the samples. Cases: ``peer`` (bench_peer_vtk's P1 problem,
``--d-sep``), ``riemann`` (bench_engine's line-count case), ``su2``, ``laminar``, ``mmg``
(bench_mmg_compare's raw metrics), ``eq12``, ``eq13``. One untimed trace fills the cache, then
``--reps`` traces are profiled.
"""

import argparse
import collections
import os
import re
import struct
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

OBJECTS = []  # ELF object files of numba's libraries, as compiled or loaded from the cache
_PATCHED = ("_set_compiled_object", "_object_compiled_hook")  # numba.core.codegen.CPUCodeLibrary's


def install():
    """Keep a copy of every object file numba hands to its JIT engine (call before compiling)."""
    from numba.core import codegen

    lib = codegen.CPUCodeLibrary
    if getattr(lib, "_perf_map_installed", False):
        return
    set_compiled = lib._set_compiled_object
    compiled_hook = lib._object_compiled_hook.__func__

    def _set_compiled_object(self, value):  # an object loaded from numba's cache
        OBJECTS.append(bytes(value))
        return set_compiled(self, value)

    def _object_compiled_hook(cls, ll_module, buf):  # an object the JIT engine just compiled
        OBJECTS.append(bytes(buf))
        return compiled_hook(cls, ll_module, buf)

    lib._perf_map_originals = {name: lib.__dict__.get(name) for name in _PATCHED}  # None: inherited
    lib._set_compiled_object = _set_compiled_object
    lib._object_compiled_hook = classmethod(_object_compiled_hook)
    lib._perf_map_installed = True
    _register_hooks(lib)


def _register_hooks(lib):
    """Give the JIT engine the library class's current object hooks: numba binds them once, when
    its CPU code generator starts (which this starts, if nothing has compiled yet)."""
    from numba.core.registry import cpu_target

    cpu_target.target_context.codegen()._engine.set_object_cache(lib._object_compiled_hook, lib._object_getbuffer_hook)


def uninstall():
    """Undo :func:`install` and forget the kept objects."""
    from numba.core import codegen

    lib = codegen.CPUCodeLibrary
    if getattr(lib, "_perf_map_installed", False):
        for name, original in lib._perf_map_originals.items():
            if original is None:
                delattr(lib, name)
            else:
                setattr(lib, name, original)
        lib._perf_map_installed = False
        _register_hooks(lib)
    OBJECTS.clear()


def elf_functions(buf):
    """The function symbols of an ELF64 little-endian object: (name, section index, offset in
    the section, size in bytes, global?) for each STT_FUNC symbol of non-zero size."""
    if buf[:4] != b"\x7fELF" or buf[4] != 2 or buf[5] != 1:
        raise ValueError("not an ELF64 little-endian object")
    (shoff,) = struct.unpack_from("<Q", buf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", buf, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", buf, shoff + i * shentsize) for i in range(shnum)]
    out = []
    for sec in sections:
        if sec[1] != 2:  # SHT_SYMTAB
            continue
        strtab_offset = sections[sec[6]][4]  # sh_link: its string table
        for k in range(sec[5] // 24):
            st_name, st_info, _other, st_shndx, st_value, st_size = struct.unpack_from("<IBBHQQ", buf, sec[4] + 24 * k)
            if st_info & 0xF != 2 or st_size == 0:  # STT_FUNC only
                continue
            start = strtab_offset + st_name
            name = buf[start : buf.index(b"\0", start)].decode()
            out.append((name, st_shndx, st_value, st_size, (st_info >> 4) != 0))
    return out


def function_addresses(address_of):
    """(start, size, name) of the kept objects' functions. ``address_of(name)`` is the JIT
    engine's address of a global symbol (0 if unknown); a section's local functions are placed
    by the offset between a global symbol of that section and its address."""
    rows = set()
    for buf in OBJECTS:
        symbols = elf_functions(buf)
        base = {}
        for name, section, offset, _size, is_global in symbols:
            if is_global and section not in base:
                address = address_of(name)
                if address:
                    base[section] = address - offset
        for name, section, offset, size, _ in symbols:
            if section in base:
                rows.add((base[section] + offset, size, name))
    return sorted(rows)


def write_map(path=None):
    """Write perf's map for this process (default /tmp/perf-<pid>.map); returns its path."""
    from numba.core.registry import cpu_target

    engine = cpu_target.target_context.codegen()._engine._ee

    def address_of(name):
        try:
            return engine.get_function_address(name)
        except Exception:  # a symbol the engine does not export
            return 0

    rows = function_addresses(address_of)
    path = path or f"/tmp/perf-{os.getpid()}.map"
    with open(path, "w") as f:
        for start, size, name in rows:
            f.write(f"{start:x} {size:x} {name}\n")
    print(f"perf map: {len(rows)} functions from {len(OBJECTS)} objects -> {path}", file=sys.stderr)
    return path


def short_name(symbol):
    """``module.function`` of a numba symbol (_ZN6engine6fields9locate_inB3v23...: engine.fields.
    locate_in); other symbols unchanged."""
    if not symbol.startswith("_ZN"):
        return symbol
    parts, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while symbol[j].isdigit():
            j += 1
        n = int(symbol[i:j])
        parts.append(symbol[j : j + n])
        i = j + n
    return ".".join(parts) if parts else symbol


def summarize(lines, top=40):
    """(share %, name) of the top entries of ``perf report --stdio -g none`` output, numba's
    specialisations of one function folded together."""
    total = collections.Counter()
    for line in lines:
        m = re.match(r"\s+([\d.]+)%\s+(?:\S+\s+)?\[.\]\s+(\S+)", line)
        if m:
            total[short_name(m.group(2))] += float(m.group(1))
    return [(share, name) for name, share in total.most_common(top)]


def _field(case, d_sep):
    sys.path.insert(0, str(ROOT / "scripts"))
    if case == "peer":
        import bench_peer_vtk

        return bench_peer_vtk.p1_field(d_sep)
    if case == "riemann":
        import bench_engine

        return bench_engine.lines_field(bench_engine.LINES_CASE)
    if case in ("eq12", "eq13"):
        from engine.fields import AnalyticField

        return AnalyticField(case)
    import bench_mmg_compare

    from engine.io import read_source
    from engine.sources import load_source

    path, options = bench_mmg_compare.CASES[case]
    return load_source(read_source(path), **options).to_field()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", nargs="?", choices=("peer", "riemann", "su2", "laminar", "mmg", "eq12", "eq13"))
    ap.add_argument("--d-sep", type=float, default=0.008, help="the peer problem's separating distance")
    ap.add_argument("--reps", type=int, default=3, help="profiled traces (after one untimed)")
    ap.add_argument("--summary", action="store_true", help="summarise `perf report` output read from stdin")
    ap.add_argument("--top", type=int, default=40)
    a = ap.parse_args(argv)
    if a.summary:
        for share, name in summarize(sys.stdin, a.top):
            print(f"{share:6.2f}%  {name}")
        return 0
    if a.case is None:
        ap.error("a case, or --summary")
    sys.path.insert(0, str(ROOT))
    os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    install()
    from engine.placement import trace

    field = _field(a.case, a.d_sep)
    trace(field, max_cells=float("inf"))
    t0 = time.perf_counter()
    for _ in range(a.reps):
        pm = trace(field, max_cells=float("inf"))
    phases = {k: round(v, 3) for k, v in pm.timings.items() if isinstance(v, float)}
    print(f"{a.case}: {(time.perf_counter() - t0) / max(a.reps, 1):.3f} s a trace; {phases}", file=sys.stderr)
    write_map()
    return 0


if __name__ == "__main__":
    sys.exit(main())
