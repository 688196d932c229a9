"""Topology against brute-force set computations on small meshes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import grid_mesh

from meshsmooth import Mesh, models


def small_meshes():
    """A planar grid (boundary), an icosphere (closed) and a mesh with defects."""
    V = [
        [0, 0, 0],
        [1, 0, 0],
        [0.5, 1, 0],
        [0.5, -1, 0],
        [0.5, 0, 1],
        [3, 3, 3],
        [4, 3, 3],
        [3, 4, 3],
        [8, 8, 8],
    ]
    defects = Mesh(
        V, [[0, 1, 2], [1, 0, 3], [0, 1, 4], [5, 6, 7]]
    )  # non-manifold edge, 2 parts, 1 unused
    return {
        "grid": grid_mesh(4, 3, jitter=0.2),
        "icosphere": models.icosphere(1),
        "defects": defects,
    }


MESHES = small_meshes()


def csr_rows(indptr, indices):
    return [set(indices[indptr[i] : indptr[i + 1]].tolist()) for i in range(len(indptr) - 1)]


@pytest.mark.parametrize("name", MESHES)
def test_face_rings_are_the_faces_sharing_a_vertex(name):
    F = MESHES[name].F
    expected = [{u for u in range(len(F)) if set(F[t]) & set(F[u])} for t in range(len(F))]
    assert csr_rows(*MESHES[name].topology.face_rings) == expected
    assert all(t in ring for t, ring in enumerate(expected))  # T itself is in N(T)


@pytest.mark.parametrize("name", MESHES)
def test_edges_and_incidence_counts(name):
    mesh = MESHES[name]
    t = mesh.topology
    count = {}
    for f in mesh.F.tolist():
        for a, b in itertools.combinations(sorted(f), 2):
            count[(a, b)] = count.get((a, b), 0) + 1
    assert [tuple(e) for e in t.edges.tolist()] == sorted(count)
    assert t.edge_face_counts.tolist() == [count[e] for e in sorted(count)]
    assert {tuple(e) for e in t.boundary_edges.tolist()} == {e for e, c in count.items() if c == 1}
    assert {tuple(e) for e in t.non_manifold_edges.tolist()} == {
        e for e, c in count.items() if c > 2
    }
    he = np.sort(t.halfedges, axis=1)
    assert np.array_equal(t.edges[t.halfedge_to_edge], he)


@pytest.mark.parametrize("name", MESHES)
def test_vertex_adjacency_is_symmetric_and_matches_edges(name):
    mesh = MESHES[name]
    A = mesh.topology.vertex_adjacency
    assert (A != A.T).nnz == 0
    assert A.diagonal().sum() == 0
    neighbours = [set() for _ in range(mesh.n_vertices)]
    for f in mesh.F.tolist():
        for a, b in itertools.permutations(f, 2):
            neighbours[a].add(b)
    assert csr_rows(A.indptr, A.indices) == neighbours
    edge_of_entry = mesh.topology.edges[mesh.topology.adjacency_edge_index]
    rows = mesh.topology.adjacency_rows
    assert np.array_equal(np.sort(np.stack([rows, A.indices], 1), axis=1), edge_of_entry)


@pytest.mark.parametrize("name", MESHES)
def test_vertex_faces_and_masks(name):
    mesh = MESHES[name]
    t = mesh.topology
    expected = [{f for f in range(mesh.n_faces) if v in mesh.F[f]} for v in range(mesh.n_vertices)]
    assert csr_rows(*t.vertex_faces) == expected
    assert t.referenced_vertices.tolist() == [bool(s) for s in expected]
    on_boundary = {v for e in t.boundary_edges.tolist() for v in e}
    assert np.flatnonzero(t.boundary_vertices).tolist() == sorted(on_boundary)


def test_component_counts():
    assert MESHES["defects"].topology.n_components == 2  # the unreferenced vertex is not one
    assert MESHES["grid"].topology.n_components == 1


def test_grid_boundary_is_its_border():
    m = MESHES["grid"]
    border = np.isin(m.V[:, 0], [0.0, 1.0]) | np.isin(m.V[:, 1], [0.0, 1.0])
    assert np.array_equal(m.topology.boundary_vertices, border)
    assert len(m.topology.boundary_edges) == 2 * (4 + 3)


@pytest.mark.parametrize("name", models.names())
def test_euler_characteristic_of_closed_models_is_two(name):
    m = models.get(name)
    assert m.n_vertices - len(m.topology.edges) + m.n_faces == 2
