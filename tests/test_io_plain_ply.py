"""Plain binary PLY files read straight into their arrays (meshsmooth.io.ply_plain) against
the general reader (meshsmooth.io.ply.read of the whole bytes, then to_mesh's checks), and
the face-record kernel against the structured-dtype read and the numpy checks."""

import io
import warnings

import numpy as np
import pytest

from meshsmooth.errors import MeshFormatError, MeshFormatWarning
from meshsmooth.io import _common, load, loads, ply, ply_plain, save
from meshsmooth.kernels import records
from meshsmooth.kernels.records import triangle_faces
from meshsmooth.validation import first_bad_index, first_repeating_face

RECORD = [("n", "u1"), ("i", "<i4", (3,))]


def _records(F, counts=3, code="<i4"):
    rec = np.zeros(len(F), dtype=[("n", "u1"), ("i", code, (3,))])
    rec["n"], rec["i"] = counts, F
    return rec


@pytest.fixture(scope="module")
def large_mesh():
    """The built-in blob subdivided twice: 110,240 faces, beyond ``KERNELS_FROM``."""
    from meshsmooth import models
    from meshsmooth.models import _midpoint_subdivide

    V, F = np.asarray(models.get("blob").V), np.asarray(models.get("blob").F)
    for _ in range(2):
        V, F = _midpoint_subdivide(V, F)
    assert len(F) >= _common.KERNELS_FROM and len(F) > records.FACE_BLOCK
    return V, F


def _ply_bytes(V, F, *, vertex="double", index="int", counts=None, comment=""):
    header = ["ply", "format binary_little_endian 1.0", *([comment] if comment else []),
              f"element vertex {len(V)}", *(f"property {vertex} {a}" for a in "xyz"),
              f"element face {len(F)}", f"property list uchar {index} vertex_indices",
              "end_header"]
    code = {"double": "<f8", "float": "<f4"}[vertex]
    faces = _records(F, 3 if counts is None else counts, "<i4" if index == "int" else "<u4")
    return ("\n".join(header) + "\n").encode() + V.astype(code).tobytes() + faces.tobytes()


def _general(data, name="m.ply"):
    """The general reader on the whole bytes, then the checks of to_mesh."""
    return _common.to_mesh(name, ply.read(name, data))


def _plain(data):
    return ply_plain.read("m.ply", io.BytesIO(data), len(data))


# -- the kernel ----------------------------------------------------------------------------------
@pytest.mark.parametrize("signed", [True, False])
def test_triangle_faces_decode_the_structured_records(signed):
    rng = np.random.default_rng(1)
    n = 2**31 - 1 if signed else 2**32 - 1
    F = rng.integers(0, 2**31 - 1, size=(400, 3))
    assert first_repeating_face(F) == -1  # distinct corners (a repeat is all but impossible)
    if not signed:
        F += 2**31  # beyond int32: only a uint reading keeps them
    raw = _records(F, code="<i4" if signed else "<u4").view(np.uint8).reshape(-1, 13)
    out = np.empty_like(F)
    assert triangle_faces(raw, n, out, signed=signed) == -1
    ref = np.frombuffer(raw.tobytes(), dtype=[("n", "u1"), ("i", "<i4" if signed else "<u4",
                                                              (3,))])["i"]
    assert np.array_equal(out, ref.astype(np.int64)) and np.array_equal(out, F)


def test_triangle_faces_stop_at_the_first_record_the_numpy_checks_refuse():
    rng = np.random.default_rng(2)
    n = 12
    for trial in range(300):
        m = int(rng.integers(1, 40))
        F = rng.integers(-2 if trial % 4 == 0 else 0, n + 1, size=(m, 3))
        counts = np.where(rng.random(m) < 0.03, rng.integers(0, 8, size=m), 3)
        raw = _records(F, counts).view(np.uint8).reshape(m, 13)
        out = np.zeros((m, 3), np.int64)
        got = triangle_faces(raw, n, out, signed=True)
        first = [j for j in range(m)
                 if counts[j] != 3 or first_bad_index(F[j : j + 1], n) == 0
                 or first_repeating_face(F[j : j + 1]) == 0]
        assert got == (first[0] if first else -1)
        stop = got if got >= 0 else m
        assert np.array_equal(out[:stop], F[:stop])


def test_triangle_faces_of_many_blocks_stop_at_the_first_bad_record_of_all():
    """The records are decoded in parallel blocks: the first bad record of the whole array is
    reported, whichever block finds one first, and every record before it is decoded."""
    n, m = 1000, 3 * records.FACE_BLOCK + 5
    rng = np.random.default_rng(3)
    F = np.stack([rng.permutation(n)[:3] for _ in range(64)])[rng.integers(0, 64, size=m)]
    raw = _records(F).view(np.uint8).reshape(m, 13)
    out = np.empty((m, 3), np.int64)
    assert triangle_faces(raw, n, out, signed=True) == -1 and np.array_equal(out, F)
    late, early = 2 * records.FACE_BLOCK + 7, records.FACE_BLOCK + 3
    for bad in (late, early):  # a repeated corner, then an index out of range
        G = F.copy()
        G[bad] = [5, 5, 6] if bad == late else [1, 2, n]
        raw = _records(G).view(np.uint8).reshape(m, 13)
        out = np.zeros((m, 3), np.int64)
        assert triangle_faces(raw, n, out, signed=True) == bad
        assert np.array_equal(out[:bad], F[:bad])
        F = G


def test_triangle_faces_refuse_records_of_another_size():
    with pytest.raises(ValueError, match="do not match"):
        triangle_faces(np.zeros((4, 12), np.uint8), 3, np.zeros((4, 3), np.int64))


# -- plain files against the general reader ------------------------------------------------------
@pytest.mark.parametrize("vertex,index", [("double", "int"), ("float", "int"),
                                          ("double", "uint")])
def test_plain_files_give_the_general_readers_mesh(large_mesh, vertex, index):
    V, F = large_mesh
    data = _ply_bytes(V, F, vertex=vertex, index=index)
    raw = _plain(data)
    assert raw is not None and raw.checked  # read on the plain road
    ref = _general(data)
    mesh = loads(data, format="ply")
    for m in (_common.to_mesh("m.ply", raw), mesh):
        assert m.V.dtype == np.float64 and m.F.dtype == np.int64
        assert np.array_equal(m.V, ref.V) and np.array_equal(m.F, ref.F)
        assert m.attributes == ref.attributes and not m.attributes
    expected = V.astype(np.float32).astype(np.float64) if vertex == "float" else V
    assert np.array_equal(mesh.V, expected) and np.array_equal(mesh.F, F)


def test_a_saved_file_takes_the_plain_road_and_reads_back_bit_for_bit(large_mesh, tmp_path,
                                                                      monkeypatch):
    V, F = large_mesh
    save((V, F), tmp_path / "m.ply")
    calls = []
    monkeypatch.setattr(ply, "read", lambda *a: calls.append(a))  # the general reader
    m = load(tmp_path / "m.ply")
    assert calls == [] and np.array_equal(m.V, V) and np.array_equal(m.F, F)
    assert not m.V.flags.writeable and not m.F.flags.writeable


def test_files_that_are_not_plain_take_the_general_road(large_mesh):
    V, F = large_mesh
    small = _ply_bytes(V[:3], np.array([[0, 1, 2]]))
    long_header = _ply_bytes(V, F, comment="comment " + "x" * ply_plain.HEAD_BYTES)
    quality = _ply_bytes(V, F).replace(b"property double z\n",
                                       b"property double z\nproperty double quality\n")
    for data in (small, long_header):
        assert _plain(data) is None
        m = loads(data, format="ply")
        ref = _general(data)
        assert np.array_equal(m.V, ref.V) and np.array_equal(m.F, ref.F)
    assert _plain(quality) is None  # a vertex property besides x y z: not plain


def _message(data):
    with pytest.raises(MeshFormatError) as exc:
        loads(data, format="ply", name="m.ply")
    return str(exc.value)


def test_problems_in_large_files_are_named_as_the_general_reader_names_them(large_mesh):
    V, F = large_mesh
    last = len(F) - 1
    cases = {}
    G = F.copy()
    G[last, 2] = len(V)  # out of range, in the last block
    cases["range"] = (_ply_bytes(V, G), f"face {last} refers to vertex {len(V)}")
    G = F.copy()
    G[70_000] = [5, 9, 5]
    cases["repeat"] = (_ply_bytes(V, G), "face 70000 uses a vertex twice")
    G = F.copy()
    G[3, 0] = -4
    cases["negative"] = (_ply_bytes(V, G), "face 3 has a negative vertex index -4")
    W = V.copy()
    W[1234, 1] = np.nan
    cases["nan"] = (_ply_bytes(W, F), "vertex 1234 has a non-finite coordinate")
    cases["truncated"] = (_ply_bytes(V, F)[:-7], "truncated")
    for name, (data, text) in cases.items():
        assert _plain(data) is None, name
        message = _message(data)
        assert text in message and "\n" not in message, name
        with pytest.raises(MeshFormatError) as exc:
            _general(data)
        assert str(exc.value) == message, name  # one source of errors


@pytest.mark.parametrize("case", ["double", "float", "range", "nan", "truncated", "shrunk"])
def test_a_file_is_read_through_its_mapping_as_bytes_in_memory_are(large_mesh, tmp_path,
                                                                   case):
    # a file with a descriptor is mapped, bytes in memory are read with readinto: one mesh
    V, F = large_mesh
    G, W = F.copy(), V.copy()
    G[-1, 2] = len(V) if case == "range" else G[-1, 2]
    W[1234, 1] = np.nan if case == "nan" else W[1234, 1]
    data = _ply_bytes(W, G, vertex="float" if case == "float" else "double")
    size = len(data)
    if case in ("truncated", "shrunk"):
        data = data[:-7]
        size = len(data) if case == "truncated" else size  # "shrunk": since its size was read
    path = tmp_path / "m.ply"
    path.write_bytes(data)
    with open(path, "rb") as fh, ply_plain._mapped(fh) as mapped:
        if mapped is None:
            pytest.skip("files are not mapped on this platform (read with readinto)")
    with open(path, "rb") as fh:
        raw = ply_plain.read(str(path), fh, size)
    ref = _plain(data) if size == len(data) else None
    assert (raw is None) == (ref is None) == (case not in ("double", "float"))
    if raw is not None:
        assert raw.checked and np.array_equal(raw.V, ref.V) and np.array_equal(raw.F, ref.F)
        # arrays of their own: nothing points into the mapping, closed by now
        assert raw.V.flags.owndata and raw.F.flags.owndata and raw.V.dtype == np.float64


def test_an_error_while_the_file_is_mapped_is_the_error_raised(large_mesh, tmp_path,
                                                               monkeypatch):
    # the decoder's frames (holding views of the mapping) live on in the traceback: the
    # mapping cannot close then, and that must not replace the error itself
    from meshsmooth.kernels import records

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    V, F = large_mesh
    path = tmp_path / "m.ply"
    path.write_bytes(_ply_bytes(V, F))
    monkeypatch.setattr(records, "triangle_faces", interrupted)
    with open(path, "rb") as fh, pytest.raises(KeyboardInterrupt) as exc:
        ply_plain.read(str(path), fh, path.stat().st_size)
    assert exc.value.__context__ is None


def test_a_polygon_in_a_large_file_is_triangulated_as_the_general_reader_does(large_mesh):
    V, F = large_mesh
    head = _ply_bytes(V, F[:1]).split(b"end_header\n")[0]
    quad = np.zeros(1, dtype=[("n", "u1"), ("i", "<i4", (4,))])
    quad["n"], quad["i"] = 4, [0, 1, 2, 3]
    data = (head.replace(b"element face 1", f"element face {len(F) + 1}".encode())
            + b"end_header\n" + V.tobytes() + _records(F[:500]).tobytes() + quad.tobytes()
            + _records(F[500:]).tobytes())
    assert _plain(data) is None
    with pytest.warns(MeshFormatWarning, match="triangulated 1 faces"):
        m = loads(data, format="ply")
    assert len(m.F) == len(F) + 2
    assert np.array_equal(m.F[500:502], [[0, 1, 2], [0, 2, 3]])
    assert np.array_equal(np.delete(m.F, [500, 501], axis=0), F)


def test_loading_never_changes_the_file(large_mesh, tmp_path):
    V, F = large_mesh
    path = tmp_path / "m.ply"
    path.write_bytes(_ply_bytes(V, F))
    before = path.read_bytes()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = load(path)
    assert path.read_bytes() == before
    # and the mesh read is the one written (the arrays do not alias the file's pages)
    np.testing.assert_array_equal(mesh.V, V)
    np.testing.assert_array_equal(mesh.F, F)
    assert not np.shares_memory(mesh.V, np.frombuffer(before, dtype=np.uint8))
