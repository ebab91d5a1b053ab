"""The numpy readers (issue 13, item 3): SU2 native against meshio, Gmsh .pos records and
truncation (issue 17, row 17)."""

import numpy as np
import pytest

from engine.errors import SourceError
from engine.io import gmsh, read_source, su2
from scripts.shared_data import shared_data_dir

SU2_BASE = (
    "NDIME= 2\nNELEM= 4\n5 0 1 4 0\n5 0 4 3 1\n9 1 2 5 4 2\n5 3 4 6 3\n"
    "NPOIN= 7\n0 0 0\n1 0 1\n2 0 2\n0 1 3\n1 1 4\n2 1 5\n0.5 2 6\n"
    "NMARK= 1\nMARKER_TAG= wall\nMARKER_ELEMS= 2\n3 0 1\n3 1 2\n"
)


def _su2_variant(variant):
    text = SU2_BASE
    if variant == "no-index":
        lines = text.splitlines()
        out = []
        section = None
        for ln in lines:
            if "=" in ln:
                section = ln.split("=")[0]
                out.append(ln)
            elif section in ("NELEM", "NPOIN"):
                out.append(" ".join(ln.split()[:-1]))
            else:
                out.append(ln)
        text = "\n".join(out) + "\n"
    elif variant == "comments":
        text = "% made by hand\n" + text.replace("NPOIN= 7\n", "NPOIN= 7 % seven\n")
    elif variant == "tabs-crlf":
        text = text.replace(" ", "\t").replace("=\t", "= ").replace("\n", "\r\n")
    elif variant == "points-first":
        a, b = text.index("NPOIN"), text.index("NMARK")
        text = text[: text.index("NELEM")] + text[a:b] + text[text.index("NELEM") : a] + text[b:]
    elif variant == "triangles-only":
        text = text.replace("9 1 2 5 4 2\n", "5 1 2 5 2\n")
    elif variant == "halo-count":
        text = text.replace("NPOIN= 7", "NPOIN= 7 7")
    return text


@pytest.mark.parametrize(
    "variant", ["plain", "no-index", "comments", "tabs-crlf", "points-first", "triangles-only", "halo-count"]
)
def test_su2_numpy_reader_equals_meshio(tmp_path, variant):
    p = tmp_path / "m.su2"
    p.write_text(_su2_variant(variant))
    fast = su2.read_su2_mesh(p)
    slow = su2._read_su2_meshio(str(p))
    for a, b in zip(fast, slow):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def test_su2_numpy_reader_equals_meshio_on_the_shared_files():
    d = shared_data_dir()
    paths = [
        d / "su2_naca0012_laminar" / "mesh_NACA0012_lam_hybrid_v1.su2",
        d / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2",
    ]
    paths = [p for p in paths if p.is_file()]
    if not paths:
        pytest.skip("shared data not found")
    for p in paths:
        for a, b in zip(su2.read_su2_mesh(p), su2._read_su2_meshio(str(p))):
            np.testing.assert_array_equal(a, b)


def test_su2_errors_keep_file_and_line(tmp_path):
    p = tmp_path / "bad.su2"
    p.write_text(SU2_BASE.replace("5 3 4 6 3", "5 3 4 9 3"))
    with pytest.raises(
        SourceError,
        match=r"bad\.su2:6: element 3 \(a triangle\) uses point 9, but the file has 7 "
        r"points \(0\.\.6, SU2 counts from 0\)",
    ):
        su2.read_su2_mesh(p)
    p.write_text(SU2_BASE.replace("NPOIN= 7\n0 0 0\n1 0 1\n2 0 2\n0 1 3\n1 1 4\n2 1 5\n0.5 2 6\n", "NPOIN= 7\n0 0 0\n"))
    with pytest.raises(SourceError, match=r"bad\.su2: not a readable SU2 mesh"):
        su2.read_su2_mesh(p)


# ----------------------------------------------------------------------------------------------
# Gmsh .pos
# ----------------------------------------------------------------------------------------------
def _pos_text(n=5):
    xs = np.linspace(0.0, 1.0, n)
    recs = []
    for j in range(n - 1):
        for i in range(n - 1):
            p = [(xs[i], xs[j]), (xs[i + 1], xs[j]), (xs[i + 1], xs[j + 1]), (xs[i], xs[j + 1])]
            for tri in ((p[0], p[1], p[2]), (p[0], p[2], p[3])):
                xyz = ", ".join(f"{x!r}, {y!r}, 0" for x, y in tri)
                vals = ", ".join([f"{100 + i}, 0, 0, 0, {400 + j}, 0, 0, 0, 1"] * 3)
                recs.append(f"TT({xyz}){{{vals}}};")
    return 'View "metric" {\n' + "\n".join(recs) + "\n};\n"


def test_pos_every_truncation_is_refused(tmp_path):
    text = _pos_text(4)
    p = tmp_path / "cut.pos"
    full = gmsh.read_pos(p.write_text(text) and p)
    assert len(full[1]) == 18
    cut_points = sorted(set(np.linspace(len('View "metric" {') + 1, len(text) - 3, 60).astype(int)))
    for n in cut_points:
        p.write_text(text[:n])
        with pytest.raises(SourceError, match=r"cut\.pos:\d+: .*(not closed by '\};'|has no elements).*truncated"):
            gmsh.read_pos(p)


def test_pos_text_between_records_is_refused(tmp_path):
    p = tmp_path / "junk.pos"
    p.write_text(_pos_text(3).replace("};\nTT", "};\nhello\nTT", 1))
    with pytest.raises(SourceError, match=r"junk\.pos:3: view 'metric': unexpected 'hello'"):
        gmsh.read_pos(p)


def test_pos_comments_annotations_and_several_views(tmp_path):
    text = _pos_text(3)
    p = tmp_path / "ok.pos"
    p.write_text(
        "// written by hand\n"
        + text.replace("};\nTT", "}; /* a comment */\nTT", 1).replace("\n};", '\nT2(10, 20, 0){"a label"};\n};')
        + text.replace('"metric"', '"second"')
    )
    d = read_source(p)
    assert set(d.fields) == {"metric", "second"} and len(d.triangles) == 8
    np.testing.assert_array_equal(d.fields["metric"], d.fields["second"])


# ----------------------------------------------------------------------------------------------
# the number parsers of the fast paths
# ----------------------------------------------------------------------------------------------
def test_parse_numbers_in_threads_equals_one_pass(monkeypatch):
    from engine.io import _text

    rng = np.random.default_rng(5)
    x = np.concatenate([rng.standard_normal(40000) * 10.0 ** rng.integers(-300, 300, 40000), [0.0, -0.0, 1e-320]])
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in np.array_split(x, 9000)).encode()
    monkeypatch.setattr(_text, "_CHUNK", 1 << 14)  # many pieces
    got = _text.parse_numbers(text)
    np.testing.assert_array_equal(got, x)
    assert np.array_equal(np.signbit(got), np.signbit(x))
    bad = text[: len(text) // 2] + b" zero " + text[len(text) // 2 :]
    with pytest.raises(_text.Fallback):
        _text.parse_numbers(bad)
    ints = " ".join(str(v) for v in rng.integers(-(10**12), 10**12, 50000)).encode()
    np.testing.assert_array_equal(_text.parse_numbers(ints, np.int64), np.array(ints.split(), np.int64))


def test_parse_floats_is_exactly_python_float():
    """The numba float reader gives float(word) bit for bit: random doubles in every common
    format, random digit strings (up to 25 digits, exponents past the double range), exact
    halfway points between doubles (round to even), and words only Python reads (nan, inf,
    subnormals, 1_000)."""
    import random

    from engine.io._numbers import floats

    rng = random.Random(7)
    words = []
    for _ in range(20000):
        x = np.frombuffer(rng.getrandbits(64).to_bytes(8, "little"), np.float64)[0]
        words += [repr(float(x)), "%.17g" % x, "%.15g" % x, "%.6e" % x]
        y = rng.uniform(-10, 10) * 10.0 ** rng.randint(-30, 30)
        words += [repr(y), "%.16g" % y, "%.3f" % y, "%.2E" % y]
    for _ in range(20000):
        digits = "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 25)))
        cut = rng.randint(0, len(digits))
        w = digits[:cut] + "." + digits[cut:] if rng.random() < 0.8 else digits
        if rng.random() < 0.7:
            w += rng.choice("eE") + str(rng.randint(-345, 345))
        words.append(rng.choice(["", "+", "-"]) + w)
    for _ in range(20000):  # (2m + 1)·2^(e−1): exactly between two doubles
        m = rng.getrandbits(52) | (1 << 52)
        e = rng.randint(-4, 11)
        w = str((2 * m + 1) << (e - 1)) if e >= 1 else f"{(2 * m + 1) * 5 ** (1 - e)}e-{1 - e}"
        if len(w.split("e")[0]) <= 19:
            words.append(w)
    words += ["0", "-0", "-0.0", ".5", "5.", "+1", "1E+2", "5e-324", "2.2250738585072011e-308"]
    words += ["1.7976931348623157e308", "1.7976931348623159e308", "1e400", "-1e400", "1e-400"]
    words += ["9007199254740993", "123456789012345678901234567890", "nan", "-inf", "1_000"]
    got = floats(" \n\t".join(words).encode())
    want = np.array([float(w) for w in words])
    wrong = np.flatnonzero(got.view(np.uint64) != want.view(np.uint64))
    assert not len(wrong), [(words[i], got[i], want[i]) for i in wrong[:5]]
    for bad in (b"1 2 x", b"1 . 2", b"1e", b"1.0D+00", b"--1", b"1e5x", b"1,5"):
        assert floats(bad) is None, bad


def test_parse_ints():
    from engine.io._text import Fallback, parse_ints

    np.testing.assert_array_equal(parse_ints(b" +5\t-3\r\n007 12345678901234567\n", 4), [5, -3, 7, 12345678901234567])
    for text, n in (
        (b"1 2.0 3", 3),
        (b"1 2 3", 2),
        (b"1 2 3", 4),
        (b"1 1234567890123456789", 2),
        (b"1 - 2", 3),
        (b"1 2e3", 2),
        (b"1,2", 2),
        (b"nan", 1),
    ):
        with pytest.raises(Fallback):
            parse_ints(text, n)
