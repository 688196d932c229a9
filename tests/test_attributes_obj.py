"""OBJ attributes survive load -> smooth -> save: texture coordinates, materials, groups;
normals are recomputed from the new positions."""

import re
import warnings

import numpy as np
import pytest

import meshsmooth as ms
from meshsmooth.errors import MeshFormatWarning
from meshsmooth.io import load, save


def _parse_obj(path):
    """Positions, vt table, corner (v, vt) indices and the non-geometry records of an OBJ,
    read with plain string handling (independent of meshsmooth's reader)."""
    V, VT, corners, records = [], [], [], []
    for line in open(path, encoding="utf-8"):
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        if w[0] == "v":
            V.append([float(x) for x in w[1:4]])
        elif w[0] == "vt":
            VT.append([float(x) for x in w[1:3]])
        elif w[0] == "f":
            corners.append([[int(p) if p else 0 for p in c.split("/")[:2]] for c in w[1:]])
        elif w[0] in ("mtllib", "usemtl", "g", "o", "s"):
            records.append((len(corners), line.strip()))
    return np.array(V), np.array(VT), np.array(corners), records


def test_spot_uvs_survive_smoothing(shared_meshes, tmp_path):
    src = shared_meshes / "spot.obj"
    V0, VT0, C0, _ = _parse_obj(src)
    assert (len(V0), len(VT0)) == (2930, 3225)
    mesh = load(src)
    out = ms.smooth(mesh, method="laplacian", iterations=3)
    save(out, tmp_path / "s.obj")
    V1, VT1, C1, _ = _parse_obj(tmp_path / "s.obj")
    assert len(V1) == 2930 and np.array_equal(V1, out.V)  # order and count as in the file
    assert not np.array_equal(V1, V0)  # the geometry did move
    assert np.array_equal(VT1, VT0)  # every vt value, exactly
    assert np.array_equal(C1, C0)  # every corner's (v, vt) pair
    # the triangles of the file keep their texture: corner k of face f keeps its (u, v)
    uv0 = VT0[C0[:, :, 1] - 1]
    uv1 = VT1[C1[:, :, 1] - 1]
    assert np.array_equal(uv0, uv1)


def test_spot_to_stl_warns_naming_texture_coordinates(shared_mesh, tmp_path):
    mesh = shared_mesh("spot.obj")
    with pytest.warns(MeshFormatWarning, match=r"\.stl cannot hold the corner texcoord"):
        save(mesh, tmp_path / "s.stl", binary=False)
    with pytest.warns(MeshFormatWarning, match=r"\.off cannot hold the corner texcoord"):
        save(mesh, tmp_path / "s.off")


def test_plain_obj_has_no_attributes_and_no_warnings(shared_mesh, tmp_path):
    mesh = shared_mesh("cow.obj")
    assert not mesh.attributes
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        save(mesh, tmp_path / "c.off")


MATERIALS = """mtllib scene.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 -1
o thing
g left
usemtl red
f 1/1/1 2/2/1 3/3/1 4/4/1
g right
usemtl blue
s 1
f 2/2/1 5/1/1 3/3/1
"""


def test_records_stay_before_their_faces(tmp_path):
    src = tmp_path / "m.obj"
    src.write_text(MATERIALS)
    with pytest.warns(MeshFormatWarning, match="triangulated 1 faces"):
        mesh = load(src)
    save(mesh.with_vertices(mesh.V + 0.5), tmp_path / "out.obj")
    _, VT, _, records = _parse_obj(tmp_path / "out.obj")
    assert np.array_equal(VT, [[0, 0], [1, 0], [1, 1], [0, 1]])
    # the quad became 2 triangles, so the records before the last face now precede face 2
    assert records == [
        (0, "mtllib scene.mtl"), (0, "o thing"), (0, "g left"), (0, "usemtl red"),
        (2, "g right"), (2, "usemtl blue"), (2, "s 1"),
    ]
    text = (tmp_path / "out.obj").read_text()
    assert re.findall(r"^f .*$", text, re.M) == [
        "f 1/1/1 2/2/2 3/3/3", "f 1/1/1 3/3/3 4/4/4", "f 2/2/2 5/1/5 3/3/3"
    ]


def test_normals_recomputed_from_moved_positions(tmp_path):
    """The file's normals say -z; the mesh is turned to face +x, so the written ones do."""
    src = tmp_path / "m.obj"
    src.write_text(MATERIALS)
    with pytest.warns(MeshFormatWarning):
        mesh = load(src)
    assert mesh.attributes.normals
    V = mesh.V
    turned = np.stack([np.zeros(len(V)), V[:, 0], V[:, 1]], axis=1)  # the plane x = 0
    save(mesh.with_vertices(turned), tmp_path / "out.obj")
    N = np.array([[float(x) for x in line.split()[1:]]
                  for line in (tmp_path / "out.obj").read_text().splitlines()
                  if line.startswith("vn ")])
    assert N.shape == (5, 3)
    # counter-clockwise (y, z) faces: normal +x, unit length, for every vertex
    np.testing.assert_allclose(N, np.tile([1.0, 0, 0], (5, 1)), atol=1e-15)


def test_bad_texture_index_is_a_note_not_garbage(tmp_path):
    src = tmp_path / "m.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/7 3/1\n")
    with pytest.warns(MeshFormatWarning, match=r"line 5: face 1 .* texture coordinates ignored"):
        mesh = load(src)
    assert "texcoord" not in mesh.attributes.corner


# -- vertex colours: v x y z r g b (MeshLab's convention) ----------------------------------------
def _coloured_obj(path, *, extra_line=""):
    """A tetrahedron whose vertices carry colours in [0, 1] as MeshLab writes them."""
    rgb = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.501961, 0.25, 0.75]])
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    lines = ["v " + " ".join(map(repr, p + c)) for p, c in zip(V.tolist(), rgb.tolist())]
    lines += [extra_line, "f 1 3 2", "f 1 2 4", "f 1 4 3", "f 2 3 4"]
    path.write_text("\n".join(lines) + "\n")
    return V, rgb


def _obj_colours(path):
    """The colour columns after x y z of every v line, read with plain string handling."""
    return np.array([[float(x) for x in line.split()[4:]]
                     for line in open(path, encoding="utf-8") if line.startswith("v ")])


@pytest.mark.parametrize("extra_line", ["", "vt 0.5 0.5"], ids=["block-parse", "line-parse"])
def test_obj_vertex_colours_survive_smoothing(tmp_path, extra_line):
    V0, rgb = _coloured_obj(tmp_path / "c.obj", extra_line=extra_line)
    mesh = load(tmp_path / "c.obj")
    got = np.stack([mesh.attributes.vertex[c] for c in ("red", "green", "blue")], axis=1)
    assert np.array_equal(got, rgb)
    out = ms.smooth(mesh, method="laplacian", iterations=2, fixed=[])
    assert not np.array_equal(out.V, V0)  # the geometry moved
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # OBJ holds the colours: nothing is dropped
        save(out, tmp_path / "out.obj")
    assert np.array_equal(_obj_colours(tmp_path / "out.obj"), rgb)  # every value, exactly
    again = load(tmp_path / "out.obj")
    assert np.array_equal(again.V, out.V)


def test_obj_colours_become_ply_uchar_colours(tmp_path):
    trimesh = pytest.importorskip("trimesh", reason="trimesh is the independent PLY reader")
    _, rgb = _coloured_obj(tmp_path / "c.obj")
    save(load(tmp_path / "c.obj"), tmp_path / "c.ply")
    read = trimesh.load(tmp_path / "c.ply", process=False)
    expected = np.rint(rgb * 255).astype(np.uint8)  # 0.501961 * 255 = 128.000...
    assert np.array_equal(read.visual.vertex_colors[:, :3], expected)
    # and back to OBJ: the uchar values divided by 255
    save(load(tmp_path / "c.ply"), tmp_path / "back.obj")
    np.testing.assert_array_equal(_obj_colours(tmp_path / "back.obj"), expected / 255.0)


def test_pymeshlab_reads_the_written_obj_colours(tmp_path):
    pymeshlab = pytest.importorskip("pymeshlab", reason="PyMeshLab is the independent reader")
    _, rgb = _coloured_obj(tmp_path / "c.obj")
    mesh = load(tmp_path / "c.obj")
    save(ms.smooth(mesh, method="taubin", iterations=1), tmp_path / "out.obj")
    mesh_set = pymeshlab.MeshSet()
    mesh_set.load_new_mesh(str(tmp_path / "out.obj"))
    colours = mesh_set.current_mesh().vertex_color_matrix()  # (n, 4) floats in [0, 1]
    np.testing.assert_allclose(colours[:, :3], rgb, atol=1 / 255)


def test_obj_colours_on_only_some_vertices_are_ignored_with_a_note(tmp_path):
    src = tmp_path / "m.obj"
    src.write_text("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    with pytest.warns(MeshFormatWarning, match=r"only 2 of the 3 vertices have colours "
                                               r"\(vertex 2 has none"):
        mesh = load(src)
    assert not mesh.attributes.vertex


def test_cli_smooth_carries_obj_colours_to_obj_and_ply(tmp_path):
    from meshsmooth.cli import main

    _, rgb = _coloured_obj(tmp_path / "c.obj")
    for out in ("out.obj", "out.ply"):
        assert main(["smooth", str(tmp_path / "c.obj"), str(tmp_path / out),
                     "--method", "taubin", "--iterations", "3"]) == 0
    assert np.array_equal(_obj_colours(tmp_path / "out.obj"), rgb)
    a = load(tmp_path / "out.ply").attributes.vertex
    got = np.stack([a["red"], a["green"], a["blue"]], axis=1)
    assert got.dtype == np.uint8 and np.array_equal(got, np.rint(rgb * 255))
