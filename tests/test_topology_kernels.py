"""The counting-sort connectivity kernels against a sort-based numpy build, bit for bit.

The reference is the build through ``np.unique`` of packed edge keys and scipy.sparse that
:class:`~meshsmooth.topology.Topology` used before the kernels: every array must be equal,
dtypes included, on random meshes with every defect a validated mesh may have (non-manifold
edges, boundaries, unreferenced and isolated vertices, duplicated faces, several components)
and on the shared real meshes.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import grid_mesh

from meshsmooth import Mesh, models
from meshsmooth.kernels import jit
from meshsmooth.kernels.connectivity import faces_by_smallest_vertex
from meshsmooth.kernels.incidence import (edge_structure, face_ring_csr, faces_at,
                                         vertex_face_csr, vertex_rings)


def reference(F: np.ndarray, n: int) -> dict:
    """The sort-based build (``np.unique`` of packed keys, scipy.sparse products)."""
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    he = np.sort(he, axis=1)
    key = he[:, 0] * np.int64(n) + he[:, 1]
    ukey, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([ukey // n, ukey % n], axis=1)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    A = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    A.sort_indices()
    arow = np.repeat(np.arange(n, dtype=np.int64), np.diff(A.indptr))
    acol = A.indices.astype(np.int64)
    entry = np.searchsorted(ukey, np.minimum(arow, acol) * n + np.maximum(arow, acol))
    flat = F.ravel()
    order = np.argsort(flat, kind="stable")
    vf_indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n), out=vf_indptr[1:])
    m = len(F)
    inc = sp.csr_matrix((np.ones(3 * m), (np.repeat(np.arange(m), 3), flat)), shape=(m, n))
    R = (inc @ inc.T).tocsr()
    R.sort_indices()
    boundary = np.zeros(n, dtype=bool)
    boundary[edges[counts == 1].ravel()] = True
    return {
        "edges": edges, "halfedge_edge": inverse.reshape(-1), "counts": counts,
        "indptr": A.indptr, "indices": A.indices, "entry_edge": entry,
        "vf": (vf_indptr, (order // 3).astype(np.int64)),
        "rings": (R.indptr.astype(np.int64), R.indices.astype(np.int64)),
        "vertex_rings": (A.indptr, A.indices, boundary),
    }


def random_faces(rng, n: int, m: int) -> np.ndarray:
    """``m`` faces with three distinct corners among ``n`` vertices (duplicates allowed)."""
    F = np.stack([rng.choice(n, 3, replace=False) for _ in range(m)])
    return F.astype(np.int64)


def flipped(F, every: int) -> np.ndarray:
    """``F`` with every ``every``-th face's orientation reversed."""
    F = np.array(F, dtype=np.int64)
    F[::every] = F[::every, ::-1]
    return F


def meshes():
    rng = np.random.default_rng(7)
    out = {
        "one face": (np.array([[0, 1, 2]]), 3),
        "grid": (grid_mesh(5, 4).F, 30),
        "icosphere": (models.icosphere(2).F, len(models.icosphere(2).V)),
        "isolated vertices": (np.array([[1, 3, 5], [5, 3, 6]]), 9),
        "duplicated face": (np.array([[0, 1, 2], [2, 1, 0], [0, 1, 2], [1, 2, 3]]), 4),
        "fan, non-manifold": (np.array([[0, 1, k] for k in range(2, 9)]), 9),
        "high degree": (np.array([[0, k, k + 1] for k in range(1, 60)]), 61),
        # orientation flipped on some faces: the vertices after a corner no longer list
        # each neighbour once (the rows of degree six take a sorting network)
        "icosphere, faces flipped": (flipped(models.icosphere(2).F, 3),
                                     len(models.icosphere(2).V)),
        "grid, faces flipped": (flipped(grid_mesh(7, 6).F, 4), 56),
    }
    for i, (n, m) in enumerate([(5, 10), (12, 40), (50, 60), (200, 900), (1000, 300)]):
        out[f"random {i}"] = (random_faces(rng, n, m), n)
    for name in ("sphere", "blob", "cad-part"):
        mesh = models.get(name)
        perm = rng.permutation(mesh.n_vertices)  # a scrambled vertex order
        out[f"{name}, shuffled"] = (perm[mesh.F], mesh.n_vertices)
    return out


MESHES = meshes()


def assert_same(got: dict, ref: dict):
    for name, value in ref.items():
        g = got[name]
        for a, b in zip(g, value) if isinstance(value, tuple) else [(g, value)]:
            assert a.dtype == b.dtype, name
            np.testing.assert_array_equal(a, b, err_msg=name)


def build(F, n) -> dict:
    edges, he_edge, counts, indptr, indices, entry = edge_structure(F, n)
    vf = vertex_face_csr(F, n)
    return {"edges": edges, "halfedge_edge": he_edge, "counts": counts, "indptr": indptr,
            "indices": indices, "entry_edge": entry, "vf": vf, "rings": face_ring_csr(F, vf),
            "vertex_rings": vertex_rings(F, n)}


@pytest.mark.parametrize("name", MESHES)
def test_kernels_equal_the_sort_based_build(name):
    F, n = MESHES[name]
    F = np.asarray(F, dtype=np.int64)
    assert_same(build(F, n), reference(F, n))


def face_order_reference(F, rank):
    """The faces by smallest renumbered vertex, ties in input order: a stable argsort."""
    order = np.argsort(rank[F].min(axis=1), kind="stable")
    inverse = np.empty(len(F), dtype=np.int64)
    inverse[order] = np.arange(len(F))
    return order, inverse, rank[F[order]].astype(np.uint32)


@pytest.mark.parametrize("threads", [1, "all"])
@pytest.mark.parametrize("name", ["icosphere", "grid, faces flipped", "duplicated face",
                                  "random 3", "blob, shuffled"])
def test_counting_sorts_in_chunks_equal_the_stable_sorts(name, threads, monkeypatch):
    # each thread sorts its own chunk of faces into its own slots: the result must be the
    # one stable sort, whatever the number of chunks (every launch on all threads here)
    import numba

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    F, n = MESHES[name]
    F = np.asarray(F, dtype=np.int64)
    rank = np.random.default_rng(3).permutation(n).astype(np.int64)
    before = numba.get_num_threads()
    numba.set_num_threads(1 if threads == 1 else numba.config.NUMBA_NUM_THREADS)
    try:
        got = {"vf": vertex_face_csr(F, n), "order": faces_by_smallest_vertex(F, rank),
               "identity": faces_by_smallest_vertex(F, np.arange(n, dtype=np.int64))}
    finally:
        numba.set_num_threads(before)
    assert_same(got, {"vf": reference(F, n)["vf"], "order": face_order_reference(F, rank),
                      "identity": face_order_reference(F, np.arange(n))})


def test_topology_exposes_the_kernel_build_as_scipy_matrices():
    mesh = models.get("blob")
    t = Mesh(mesh.V, mesh.F).topology
    ref = reference(mesh.F, mesh.n_vertices)
    A = t.vertex_adjacency
    assert A.has_sorted_indices and A.nnz == 2 * len(t.edges)
    assert A.indices.dtype == ref["indices"].dtype and A.indptr.dtype == ref["indptr"].dtype
    np.testing.assert_array_equal(A.indices, ref["indices"])
    np.testing.assert_array_equal(A.indptr, ref["indptr"])
    assert (A != A.T).nnz == 0 and set(A.data.tolist()) == {1.0}
    np.testing.assert_array_equal(t.adjacency_edge_index, ref["entry_edge"])
    np.testing.assert_array_equal(t.adjacency_rows,
                                  np.repeat(np.arange(mesh.n_vertices), np.diff(A.indptr)))


@pytest.mark.parametrize("name", ["fan, non-manifold", "duplicated face", "isolated vertices",
                                  "grid", "random 3"])
@pytest.mark.parametrize("first", ["rings", "edges"])
def test_topology_answers_the_same_whichever_structure_is_built_first(name, first):
    # the vertex filters build only the rings (no edges); the answers must not depend on it
    F, n = MESHES[name]
    t = Mesh(np.zeros((n, 3)), F).topology
    if first == "edges":
        t.edges  # noqa: B018
    ref = reference(np.asarray(F, dtype=np.int64), n)
    np.testing.assert_array_equal(t.boundary_vertices, ref["vertex_rings"][2])
    np.testing.assert_array_equal(t.referenced_vertices,
                                  np.isin(np.arange(n), np.asarray(F).ravel()))
    A = t.vertex_adjacency
    np.testing.assert_array_equal(A.indptr, ref["indptr"])
    np.testing.assert_array_equal(A.indices, ref["indices"])
    assert ("_edge_data" in t.__dict__) == (first == "edges")


def test_real_meshes_equal_the_sort_based_build(shared_mesh):
    for path in ("stanford-bunny.obj", "fandisk.obj", "cow.obj"):
        mesh = shared_mesh(path)
        assert_same(build(mesh.F, mesh.n_vertices), reference(mesh.F, mesh.n_vertices))


def faces_at_reference(F, n, rows, runs):
    """The cells of faces_at: for each of ``rows``, then each run, the corners of its faces
    (np.flatnonzero, in face order)."""
    m = len(F)
    cells, corners = [0], []
    for i in rows:
        at = np.flatnonzero((F == i).any(axis=1))
        for h in range(runs):
            run = at[(at >= m * h // runs) & (at < m * (h + 1) // runs)]
            corners.append(F[run])
            cells.append(cells[-1] + len(run))
    return np.array(cells), np.concatenate(corners) if corners else np.empty((0, 3), np.int64)


@pytest.mark.parametrize("threads", [1, "all"])
@pytest.mark.parametrize("name", ["icosphere", "duplicated face", "isolated vertices",
                                  "random 3", "random 4", "blob, shuffled"])
def test_the_faces_at_some_vertices_are_those_np_flatnonzero_finds(name, threads, monkeypatch):
    # one thread per run of faces: each run's cells are its own, in face order
    import numba

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    F, n = MESHES[name]
    F = np.asarray(F, dtype=np.int64)
    rng = np.random.default_rng(5)
    before = numba.get_num_threads()
    numba.set_num_threads(1 if threads == 1 else numba.config.NUMBA_NUM_THREADS)
    try:
        for rows in (rng.choice(n, size=max(1, n // 7), replace=False), np.arange(n),
                     np.array([n - 1, 0]), np.empty(0, dtype=np.int64)):
            for runs in (1, 2, 3):
                got = faces_at(F, n, rows, runs)
                for a, b in zip(got, faces_at_reference(F, n, rows, runs)):
                    assert a.dtype == np.int64
                    np.testing.assert_array_equal(a, b)
    finally:
        numba.set_num_threads(before)


def test_topology_keep_compares_keys_by_value_and_keeps_the_last_few_keys():
    from meshsmooth.topology import KEPT_KEYS

    t = Mesh(models.get("blob").V, models.get("blob").F).topology
    built = []

    def build(tag):
        return lambda: built.append(tag) or object()

    zeros = np.zeros(t.n_vertices, dtype=bool)
    mask = zeros.copy()
    first = t.keep("a", (mask, (16, 4)), build(1))
    assert t.keep("a", (zeros.copy(), (16, 4)), build(2)) is first  # equal key: kept
    assert t.keep("b", (zeros, (16, 4)), build(3)) is not first  # another name
    assert t.keep("a", (zeros, (16, 4)), build(4)) is first  # names do not evict each other
    mask[3] = True  # the caller's array changed after the call: a new key
    second = t.keep("a", (mask, (16, 4)), build(5))
    assert second is not first
    assert t.keep("a", (zeros, (16, 4)), build(6)) is first  # both kept
    others = [(zeros.astype(np.uint8), (16, 4)),  # same values, another dtype
              (None, (16, 4)), (zeros, (16, 5)), (zeros, (16.0, 4))]
    assert KEPT_KEYS == len(others)
    values = [t.keep("a", key, build(7)) for key in others]
    assert len({id(v) for v in values + [first, second]}) == 6
    # the last four keys asked are kept, the two asked before them are not
    assert [t.keep("a", key, build(8)) for key in others] == values
    assert t.keep("a", (zeros, (16, 4)), build(9)) is not first
    assert built == [1, 3, 5, 7, 7, 7, 7, 9]
