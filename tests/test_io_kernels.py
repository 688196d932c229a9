"""The compiled passes of the file formats against their numpy references: welding STL
corners, unit facet normals, binary STL and PLY records, integer fields of PLY records and the
face checks of a loaded file."""

import numpy as np
import pytest

from meshsmooth.io import stl
from meshsmooth.kernels import welding
from meshsmooth.kernels.face_checks import first_invalid_face
from meshsmooth.kernels.facets import unit_face_normals
from meshsmooth.kernels import jit
from meshsmooth.kernels.incidence import referenced_vertices
from meshsmooth.kernels.records import (float32_rounding, integer_columns, stl_records,
                                        triangle_records)
from meshsmooth.validation import first_bad_index, first_repeating_face


def _soup(rng, n_points=500, k=4000, dtype=np.float64):
    """Rows drawn with many repeats from a few points, with -0.0 beside 0.0."""
    points = rng.integers(-3, 4, size=(n_points, 3)).astype(dtype) * dtype(0.25)
    P = points[rng.integers(0, n_points, size=k)]
    P[rng.random(P.shape) < 0.2] *= -1  # turns some 0.0 into -0.0
    return P


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("k", [4000, 150_000], ids=["numpy", "kernel"])
def test_weld_agrees_with_the_sorting_reference(dtype, k):
    P = _soup(np.random.default_rng(1), k=k, dtype=dtype)
    V, inverse, first = stl.merge_equal_points(P)
    ref_inverse, ref_first = stl.group_sorted(P)
    direct = welding.weld_rows((P + dtype(0)).view(np.uint32))
    assert np.array_equal(direct[0], ref_inverse) and np.array_equal(direct[1], ref_first)
    assert np.array_equal(inverse, ref_inverse) and np.array_equal(first, ref_first)
    assert np.array_equal(V[inverse], P.astype(np.float64))  # -0.0 == 0.0
    assert np.all(np.diff(first) > 0)  # numbered in order of first appearance
    assert len(V) == len(np.unique(P.astype(np.float64) + 0.0, axis=0))


def test_weld_never_merges_rows_that_differ_in_one_bit():
    P = np.ones((64, 3))
    bits = P.view(np.uint64)
    bits[np.arange(64), np.arange(64) % 3] += np.arange(64, dtype=np.uint64) // 3  # 22 points
    inverse, first = welding.weld_rows((P + 0.0).view(np.uint32))
    assert len(first) == len(np.unique(P, axis=0))
    assert np.array_equal(P[first][inverse], P)


def test_weld_grows_its_table_when_every_row_is_distinct():
    P = np.random.default_rng(2).random((20_000, 3))  # k distinct rows: more than k / 2 slots
    inverse, first = welding.weld_rows(P.view(np.uint32))
    assert np.array_equal(inverse, np.arange(len(P))) and np.array_equal(first, inverse)


def test_sorting_fallback_groups_like_the_hash_table():
    words = _soup(np.random.default_rng(3)).view(np.uint32) + np.uint32(0)
    a = welding.weld_rows(words)
    b = welding._group_by_sorting(words)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize("scale", [1e-150, 1.0, 1e150])
def test_unit_normals_kernel_matches_numpy_reference(scale):
    rng = np.random.default_rng(4)
    V = rng.normal(size=(300, 3)) * scale
    V[:5] = 0.0  # degenerate faces among them
    F = rng.integers(0, 300, size=(2000, 3))
    F[:3] = [[0, 1, 2], [0, 1, 7], [7, 7, 8]]
    got, ref = unit_face_normals(V, F), stl._unit_normals(V, F)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)
    length = np.linalg.norm(got, axis=1)
    assert np.all((np.abs(length - 1) < 1e-15) | (length == 0))
    assert np.array_equal(got[:3], np.zeros((3, 3)))


def test_stl_records_hold_the_reference_fields():
    rng = np.random.default_rng(5)
    V = rng.normal(size=(100, 3))
    F = rng.integers(0, 100, size=(400, 3))
    got = np.frombuffer(stl_records(V, F).tobytes(), dtype=stl._RECORD)
    ref = stl.binary_records(V, V.astype(np.float32), F)
    assert np.array_equal(got["corners"], ref["corners"])  # bit for bit
    assert np.array_equal(ref["corners"], V.astype(np.float32)[F])
    assert not got["attribute"].any()
    # the normals, stored as float32, agree with the numpy reference to float32 rounding
    np.testing.assert_allclose(got["normal"], ref["normal"], rtol=0, atol=1e-7)


def test_the_float32_rounding_and_the_referenced_vertices_are_numpys(monkeypatch):
    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)  # several blocks and threads at this size
    rng = np.random.default_rng(7)
    n = 3 * jit.BLOCK + 17
    V = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 9, size=(n, 1))
    F = rng.integers(0, n, size=(2 * n, 3))
    F[F % 5 == 0] += 1  # a fifth of the vertices (a multiple of 5) unused, most of them
    F %= n
    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    assert 0 < np.count_nonzero(~used) < n
    np.testing.assert_array_equal(referenced_vertices(F, n), used)
    V[~used] += 1e9 + 0.3  # far from float32: must not count
    V32 = V.astype(np.float32)
    assert float32_rounding(V, used) == np.abs(V32[used].astype(np.float64) - V[used]).max() > 0
    assert float32_rounding(V, np.zeros(n, dtype=bool)) == 0.0


def test_large_and_small_stl_writers_note_the_rounding_of_the_written_corners(large_mesh):
    import io

    V, F = large_mesh
    V = np.vstack([V, [[1e9 + 0.3, 0.0, 0.0]]])  # an unused vertex, far from float32
    small = F[: stl.KERNELS_FROM - 1]
    for faces in (F, small):  # the kernel writer and the numpy one
        notes = stl.write(io.BytesIO(), V, faces)
        mask = np.zeros(len(V), dtype=bool)
        mask[faces.ravel()] = True
        assert stl.write(io.BytesIO(), V, faces, used=mask) == notes  # a mesh's known mask
        used = np.unique(faces)
        moved = np.abs(V[used].astype(np.float32) - V[used]).max()
        assert notes[-1] == (f"binary STL stores float32: coordinates rounded by up to "
                             f"{moved:.3g} (use binary=False for an exact ASCII STL)")
        assert notes[0].startswith(f"STL cannot store unreferenced vertices: {len(V) - len(used)}")


def test_ply_triangle_records_are_the_structured_array_bytes():
    F = np.random.default_rng(6).integers(0, 2**31 - 1, size=(500, 3))
    ref = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    ref["n"], ref["i"] = 3, F
    assert triangle_records(F).tobytes() == ref.tobytes()


@pytest.mark.parametrize("code", ["i1", "u1", "i2", "u2", "i4", "u4"])
@pytest.mark.parametrize("order", ["<", ">"])
def test_integer_columns_match_frombuffer(code, order):
    info = np.iinfo(np.dtype(code))
    values = np.random.default_rng(7).integers(info.min, info.max, size=(300, 3),
                                               endpoint=True)
    dtype = np.dtype([("n", "u1"), ("i", order + code, (3,)), ("q", order + "f4")])
    rec = np.zeros(len(values), dtype=dtype)
    rec["n"], rec["i"] = 3, values
    raw = rec.view(np.uint8).reshape(len(rec), dtype.itemsize)
    got = integer_columns(raw, offset=1, width=3, item=np.dtype(code).itemsize,
                          signed=code[0] == "i", big_endian=order == ">")
    assert got.dtype == np.int64 and np.array_equal(got, values)


def test_integer_columns_refuse_fields_beyond_the_record():
    with pytest.raises(ValueError, match="do not fit in records of shape"):
        integer_columns(np.zeros((4, 10), np.uint8), offset=1, width=3, item=4, signed=True,
                        big_endian=False)


def test_face_checks_agree_with_the_numpy_checks():
    rng = np.random.default_rng(8)
    for trial in range(200):
        F = rng.integers(-1 if trial % 3 == 0 else 0, 12, size=(rng.integers(1, 30), 3))
        bad, repeat = first_invalid_face(F, 10)
        assert bad == first_bad_index(F, 10)
        if bad < 0:
            assert repeat == first_repeating_face(F)
        else:  # a repeat is only reported before the first bad index
            assert repeat == first_repeating_face(F[:bad]) if bad else repeat == -1


@pytest.fixture(scope="module")
def large_mesh():
    """The built-in blob subdivided twice: 110,240 faces, beyond ``KERNELS_FROM``."""
    from meshsmooth import models
    from meshsmooth.io._common import KERNELS_FROM
    from meshsmooth.models import _midpoint_subdivide

    V, F = np.asarray(models.get("blob").V), np.asarray(models.get("blob").F)
    for _ in range(2):
        V, F = _midpoint_subdivide(V, F)
    assert len(F) >= KERNELS_FROM
    return V, F


def test_large_files_written_by_trimesh_load_as_written(large_mesh, tmp_path):
    trimesh = pytest.importorskip("trimesh", reason="trimesh is the independent writer")
    import warnings

    from meshsmooth.io import load

    V, F = large_mesh
    tm = trimesh.Trimesh(V, F, process=False)
    tm.export(tmp_path / "m.ply")
    tm.export(tmp_path / "m.stl")
    m = load(tmp_path / "m.ply")
    written = np.asarray(trimesh.load(tmp_path / "m.ply", process=False).vertices)
    assert np.array_equal(m.V, written) and np.array_equal(m.F, F)
    np.testing.assert_allclose(m.V, V, rtol=0, atol=1e-6)  # trimesh writes its own precision
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the merged corners
        s = load(tmp_path / "m.stl")
    # STL: vertices in order of first use, the triangles the same float32 corners
    assert np.array_equal(s.V[s.F], V.astype(np.float32)[F].astype(np.float64))
    assert s.n_vertices == len(np.unique(V.astype(np.float32), axis=0))


def test_large_files_written_by_meshsmooth_read_back_by_trimesh(large_mesh, tmp_path):
    trimesh = pytest.importorskip("trimesh", reason="trimesh is the independent reader")
    import warnings

    from meshsmooth.io import save

    V, F = large_mesh
    save((V, F), tmp_path / "m.ply")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # float32 rounding
        save((V, F), tmp_path / "m.stl")
    p = trimesh.load(tmp_path / "m.ply", process=False)
    assert np.array_equal(p.vertices, V) and np.array_equal(p.faces, F)
    s = trimesh.load(tmp_path / "m.stl", process=False)
    assert np.array_equal(s.vertices.reshape(-1, 3, 3), V.astype(np.float32)[F])


def test_large_binary_files_are_the_bytes_of_the_numpy_records(large_mesh, tmp_path):
    # the writers build the records block by block: the files are still the bytes of the
    # one-buffer numpy references (structured PLY face records; STL records field by field)
    import warnings

    from meshsmooth.io import save
    from meshsmooth.io._common import WRITE_BLOCK

    V, F = large_mesh
    assert len(F) > 3 * WRITE_BLOCK and len(F) % WRITE_BLOCK  # several blocks, a short last one
    save((V, F), tmp_path / "m.ply")
    data = (tmp_path / "m.ply").read_bytes()
    body = data.index(b"end_header\n") + len(b"end_header\n")
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, F
    assert data[body:] == V.astype("<f8").tobytes() + faces.tobytes()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # float32 rounding
        save((V, F), tmp_path / "m.stl")
    data = (tmp_path / "m.stl").read_bytes()
    assert data[84:] == stl.binary_records(V, V.astype(np.float32), F).tobytes()
    assert int(np.frombuffer(data, "<u4", count=1, offset=80)[0]) == len(F)


@pytest.mark.parametrize("row_format", ["f %d %d %d\n", "f %d//%d %d//%d %d//%d\n",
                                        "3 %d %d %d\n", "%d\n"])
def test_integer_rows_are_the_bytes_of_percent_formatting(row_format):
    import io

    from meshsmooth.io._text import write_rows
    from meshsmooth.kernels import KERNELS_FROM
    from meshsmooth.kernels.decimal_rows import format_rows

    rng = np.random.default_rng(11)
    k = row_format.count("%d")
    # every digit count, zero, negatives and the int64 extremes beside ordinary indices
    values = rng.integers(-10**6, 10**7, size=(KERNELS_FROM + 17, k))
    powers = np.array([10**i for i in range(19)], dtype=np.int64)
    values[:19], values[19:38] = powers[:, None], powers[:, None] - 1
    values[40:60] = 0
    values[60, 0], values[61, -1] = np.iinfo(np.int64).max, np.iinfo(np.int64).min + 1
    buf = io.BytesIO()
    write_rows(buf, row_format, values)
    assert buf.getvalue() == ((row_format * len(values)) % tuple(values.ravel().tolist())).encode()
    with pytest.raises(ValueError, match="may not hold"):
        format_rows(values[:2], [p.encode() for p in row_format.split("%d")],
                    np.empty(8, np.uint8))
    values[62, 0] = np.iinfo(np.int64).min  # its negation overflows: printed all the same
    buf = io.BytesIO()
    write_rows(buf, row_format, values)
    assert buf.getvalue() == ((row_format * len(values)) % tuple(values.ravel().tolist())).encode()


def _loadtxt_rows(text: bytes):
    """The reference: np.loadtxt's int64 rows, or None where it refuses the text."""
    import io
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "input contained no data"
        try:
            return np.loadtxt(io.BytesIO(text), dtype=np.int64, comments="#", ndmin=2)
        except (ValueError, OverflowError):
            return None


@pytest.mark.parametrize("text", [
    b"1 2 3\n4 5 6\n",
    b" 1\t2  3 \r\n-4 +5 6 # a comment\n\n   # only a comment\n7 8 9",
    b"1 2 3#x\n4 5 6\n",
    b"999999999999999999 0 -999999999999999999\n",
    b"1 2 3\n4 5\n",          # rows of two widths
    b"1 2 3\n4 5 6 7\n",
    b"1 2 3.0\n",             # not an integer word
    b"1 2 3a\n", b"1 - 3\n", b"1 2 +\n", b"1 2 0x3\n",
    b"1 2\r3\n", b"1 2 3\r4 5 6\n",  # a carriage return inside a line
    b"\n\n# nothing\n",
])
def test_parsed_integer_rows_are_loadtxts_or_nothing(text):
    """The compiled face-row parser gives np.loadtxt's values where loadtxt reads the text
    and gives up where it does not (the caller's careful parser then names the line)."""
    from meshsmooth.kernels.decimal_rows import parse_rows

    want, got = _loadtxt_rows(text), parse_rows(text, 10)
    if want is None or want.size == 0:
        assert got is None
    else:
        assert got is not None and got.dtype == np.int64 and np.array_equal(got, want)


def test_parsed_integer_rows_of_random_text_are_loadtxts():
    from meshsmooth.kernels.decimal_rows import parse_rows

    rng = np.random.default_rng(12)
    values = rng.integers(-10**12, 10**12, size=(5000, 4))
    values[::7] = rng.integers(0, 10, size=(len(values[::7]), 4))
    gaps = [b" ", b"\t", b"  ", b" \t "]
    lines = [b"".join(gaps[rng.integers(4)] + str(v).encode() for v in row)
             + (b" # c" if i % 11 == 0 else b"") + (b"\r\n" if i % 5 == 0 else b"\n")
             for i, row in enumerate(values)]
    text = b"".join(lines)
    assert np.array_equal(parse_rows(text, len(values)), _loadtxt_rows(text))
    assert parse_rows(text, len(values) - 1) is None  # more rows than the caller expects


def test_a_wide_first_row_reserves_no_more_than_the_text_holds():
    """A polygon of 4000 corners before a million triangles: the parser gives up (rows of two
    widths) without reserving a million rows of 4000 values."""
    from meshsmooth.kernels.decimal_rows import parse_rows

    text = b" ".join(b"%d" % i for i in range(1, 4001)) + b"\n" + b"1 2 3\n" * 1_000_000
    assert parse_rows(text, 1_000_001) is None


def test_a_large_obj_reads_as_the_line_by_line_reader_reads_it(large_mesh, tmp_path):
    """Beyond KERNELS_FROM faces the block reader parses face rows by the compiled pass: the
    same mesh as the independent line-by-line reader, with relative (negative) indices, tabs,
    comments and CRLF line ends among the face lines."""
    from meshsmooth.io import obj

    V, F = large_mesh
    lines = [f"v {x!r} {y!r} {z!r}\n".encode() for x, y, z in V.tolist()]
    n = len(V)
    for i, (a, b, c) in enumerate((F + 1).tolist()):
        if i % 3 == 0:
            a, b, c = a - n - 1, b - n - 1, c - n - 1  # relative to the last vertex
        gap = b"\t" if i % 7 == 0 else b" "
        end = b" # note\r\n" if i % 13 == 0 else b"\n"
        lines.append(b"f " + gap.join(str(k).encode() for k in (a, b, c)) + end)
    data = b"".join(lines)
    fast = obj._read_blocks(data)
    careful = obj._read_lines(tmp_path / "m.obj", data)
    assert fast is not None and len(fast.F) >= 100_000
    assert np.array_equal(fast.V, careful.V) and np.array_equal(fast.F, careful.F)
    assert np.array_equal(fast.F, F)
