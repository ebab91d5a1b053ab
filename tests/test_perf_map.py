"""scripts/perf_map.py: perf's map of numba's compiled functions, and its report summary."""

import sys
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import perf_map  # noqa: E402


@numba.njit
def _compiled_before_install(x):
    return x + 1


def test_a_compiled_function_is_mapped_at_its_address(tmp_path):
    # numba's code generator already running (as after other tests), as well as not yet
    assert _compiled_before_install(1) == 2
    perf_map.install()
    perf_map.install()  # idempotent: one copy of each object, not two
    try:
        _map_a_kernel(tmp_path)
    finally:
        perf_map.uninstall()
    from numba.core import codegen

    assert codegen.CPUCodeLibrary._set_compiled_object.__module__ == "numba.core.codegen"
    assert codegen.CPUCodeLibrary._object_compiled_hook.__func__.__module__ == "numba.core.codegen"
    assert not perf_map.OBJECTS


def _map_a_kernel(tmp_path):
    @numba.njit
    def perf_map_probe_kernel(a):
        s = 0.0
        for x in a:
            s += x * x
        return s

    n_before = len(perf_map.OBJECTS)
    assert perf_map_probe_kernel(np.arange(4.0)) == 14.0
    assert len(perf_map.OBJECTS) > n_before
    cres = next(iter(perf_map_probe_kernel.overloads.values()))
    address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    path = perf_map.write_map(str(tmp_path / "perf.map"))
    rows = [line.split(" ", 2) for line in Path(path).read_text().splitlines()]
    mapped = {int(start, 16): (int(size, 16), name) for start, size, name in rows}
    assert address in mapped
    size, name = mapped[address]
    assert size > 0 and name == cres.fndesc.llvm_func_name
    assert "perf_map_probe_kernel" in perf_map.short_name(name)


def test_elf_functions_rejects_what_is_not_an_elf_object():
    try:
        perf_map.elf_functions(b"MZ" + bytes(100))
    except ValueError as e:
        assert "ELF64" in str(e)
    else:
        raise AssertionError("no error")


def test_the_summary_folds_specialisations_into_module_and_function():
    report = [
        "    11.99%  [.] _ZN6engine6fields9locate_inB3v23B66c8tJTIeFIjxB2IKSgI4CrvQCk0Z4yE5ArrayIdLi2E1C7",
        "     2.00%  [.] _ZN6engine6fields9locate_inB3v24B66c8tJTIeFIjxB2IKSgI4CrvQCk0Z4yE5ArrayIdLi2E1C7",
        "     6.31%  python3  [.] _ZN6engine7spatial17_box_metric_dist2B3v77B70c8tJTIeFIjxB2IKSgI4Crv",
        "     1.68%  [.] __ieee754_atan2_fma",
        "            |--2.25%--0x2",
    ]
    assert perf_map.summarize(report) == [
        (13.99, "engine.fields.locate_in"),
        (6.31, "engine.spatial._box_metric_dist2"),
        (1.68, "__ieee754_atan2_fma"),
    ]
