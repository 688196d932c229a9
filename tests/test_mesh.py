"""The Mesh type: validation errors, copies, and what summary() reports on cases counted by hand."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from meshsmooth import Mesh, MeshValidationError

TRI_V = [[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]


@pytest.mark.parametrize(
    "V, F, match",
    [
        ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], r"vertices must have shape \(n, 3\), got \(3, 2\)"),
        ([0, 1, 2], [[0, 1, 2]], r"vertices must have shape \(n, 3\), got \(3,\)"),
        ([["a", "b", "c"]] * 3, [[0, 1, 2]], r"vertices are not numeric"),
        (TRI_V, [[0, 1, 2, 0]], r"faces must have shape \(m, 3\), got \(1, 4\)"),
        (TRI_V, [0, 1, 2], r"faces must have shape \(m, 3\), got \(3,\)"),
        (TRI_V, [[0, 1, 1.5]], r"faces must hold integer indices, got dtype float64"),
        (np.zeros((0, 3)), [[0, 1, 2]], r"mesh has no vertices"),
        (TRI_V, np.zeros((0, 3), dtype=int), r"mesh has no faces"),
        (
            [[0, 0, 0], [1, np.nan, 0], [0, 1, 0]],
            [[0, 1, 2]],
            r"vertex 1 has a non-finite coordinate \[1\.0, nan, 0\.0\]",
        ),
        (
            [[0, 0, 0], [1, 0, 0], [0, 1, -np.inf]],
            [[0, 1, 2]],
            r"vertex 2 has a non-finite coordinate",
        ),
        (TRI_V, [[0, 1, 2], [0, -1, 2]], r"face 1 \[0, -1, 2\] has a negative index"),
        (TRI_V, [[0, 1, 3]], r"face 0 \[0, 1, 3\] has an index out of range \(n_vertices=3\)"),
        (TRI_V, [[0, 1, 2], [2, 1, 2]], r"face 1 \[2, 1, 2\] repeats a vertex"),
    ],
)
def test_invalid_arrays_are_refused_naming_the_element(V, F, match):
    with pytest.raises(MeshValidationError, match=match):
        Mesh(V, F)


@pytest.mark.parametrize("defect, match", [
    ("negative", r"face 150001 \[150001, -1, 150003\] has a negative index"),
    ("range", r"face 150001 \[150001, 150002, 200010\] has an index out of range "
              r"\(n_vertices=200004\)"),
    ("repeat", r"face 150001 \[150001, 150002, 150001\] repeats a vertex"),
])
def test_large_meshes_are_refused_as_small_ones(defect, match):
    # from KERNELS_FROM faces the checks run in one compiled pass: same first face,
    # same message; a repeat before a bad index does not hide the bad index
    from meshsmooth.kernels import KERNELS_FROM

    m = 200_002
    assert m > KERNELS_FROM
    F = np.stack([np.arange(m), np.arange(1, m + 1), np.arange(2, m + 2)], axis=1)
    V = np.zeros((m + 2, 3))
    F[150001] = {"negative": [150001, -1, 150003], "range": [150001, 150002, 200010],
                 "repeat": [150001, 150002, 150001]}[defect]
    if defect == "repeat":
        F[190000] = [7, 8, 7]  # a later repeat
    else:
        F[100] = [5, 5, 6]  # an earlier repeat
    with pytest.raises(MeshValidationError, match=match):
        Mesh(V, F)


def test_integral_float_faces_are_accepted():
    assert Mesh(TRI_V, np.array([[0.0, 1.0, 2.0]])).F.dtype == np.int64


def test_inputs_are_copied_and_results_read_only():
    V = np.array(TRI_V)
    F = np.array([[0, 1, 2]])
    m = Mesh(V, F)
    V[0, 0] = 9.0
    F[0, 0] = 2
    assert m.V[0, 0] == 0.0 and m.F[0, 0] == 0
    with pytest.raises(ValueError, match="read-only"):
        m.V[0, 0] = 1.0


def test_with_vertices_checks_shape_and_finiteness():
    m = Mesh(TRI_V, [[0, 1, 2]])
    with pytest.raises(
        MeshValidationError, match=r"vertices must have shape \(3, 3\), got \(2, 3\)"
    ):
        m.with_vertices(np.zeros((2, 3)))
    with pytest.raises(MeshValidationError, match=r"vertex 2 has a non-finite coordinate"):
        m.with_vertices([[0, 0, 0], [1, 0, 0], [np.inf, 0, 0]])
    moved = m.with_vertices(np.array(TRI_V) * 2)
    assert moved.topology is m.topology and moved.face_areas[0] == 2.0


# -- defects are allowed and reported ------------------------------------------------------------
def test_single_triangle_summary():
    s = Mesh(TRI_V, [[0, 1, 2]]).summary()
    assert s == {
        "vertices": 3,
        "faces": 1,
        "boundary_edges": 3,
        "non_manifold_edges": 0,
        "degenerate_faces": 0,
        "unreferenced_vertices": 0,
        "components": 1,
        "mean_edge_length": pytest.approx((2 + np.sqrt(2)) / 3, rel=1e-15),
        "bbox_diagonal": pytest.approx(np.sqrt(2), rel=1e-15),
    }


def test_three_triangles_on_one_edge_are_one_non_manifold_edge():
    V = [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]]
    s = Mesh(V, [[0, 1, 2], [1, 0, 3], [0, 1, 4]]).summary()
    assert s["non_manifold_edges"] == 1
    assert s["boundary_edges"] == 6  # the two other edges of each triangle
    assert s["components"] == 1


def test_two_disjoint_triangles_are_two_components():
    V = np.vstack([TRI_V, np.array(TRI_V) + 5])
    s = Mesh(V, [[0, 1, 2], [3, 4, 5]]).summary()
    assert (s["components"], s["boundary_edges"]) == (2, 6)


def test_unreferenced_vertices_are_kept_and_counted():
    V = [[0, 0, 0], [9, 9, 9], [1, 0, 0], [0, 1, 0], [-4, 0, 0]]
    m = Mesh(V, [[0, 2, 3]])
    s = m.summary()
    assert (s["vertices"], s["unreferenced_vertices"], s["components"]) == (5, 2, 1)
    assert s["bbox_diagonal"] == pytest.approx(np.linalg.norm([13, 9, 9]))  # all vertices count


def test_zero_area_faces_are_allowed_and_counted():
    V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 1, 0]]
    # a collinear triangle, a triangle with two coincident corners, and a proper one
    m = Mesh(V, [[0, 1, 2], [0, 3, 4], [0, 1, 3]])
    assert m.degenerate_faces().tolist() == [0, 1]
    assert m.summary()["degenerate_faces"] == 2
    assert np.isfinite(m.face_normals).all() and m.face_normals[0].tolist() == [0, 0, 0]


def test_closed_tetrahedron_has_no_boundary():
    V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    s = Mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).summary()
    assert (s["boundary_edges"], s["non_manifold_edges"], s["components"]) == (0, 0, 1)
    assert s["mean_edge_length"] == pytest.approx((3 + 3 * np.sqrt(2)) / 6)


def test_huge_finite_coordinates_whose_sum_overflows_are_valid():
    # the finiteness check starts from the sum of all coordinates, which overflows here
    V = np.array([[1e308, 1e308, 0.0], [1e308, 0.0, 1e308], [0.0, 0.0, 0.0]])
    with np.errstate(over="ignore"):
        assert not np.isfinite(V.sum())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning reaches the user
        mesh = Mesh(V, [[0, 1, 2]])
    assert np.array_equal(mesh.V, V)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_first_non_finite_vertex_is_named_among_huge_ones(bad):
    V = np.full((6, 3), 1e308)
    V[4, 1] = bad
    V[5, 2] = bad
    with pytest.raises(MeshValidationError, match="vertex 4 has a non-finite"):
        Mesh(V, [[0, 1, 2]])
