"""The compiled kernels against their numpy/scipy references (relative difference <= 1e-12),
on shared meshes and on meshes with boundaries, degenerate faces, non-manifold edges and
unreferenced vertices; plus the properties the references cannot show (renumbering and the
thread count change no bit, fixed vertices stay exactly put)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import grid_mesh
from meshsmooth import Mesh
from meshsmooth.operators import WEIGHTS, averaging_laplacian, corner_cotangents

numba = pytest.importorskip("numba")
from meshsmooth.kernels import averaging as av  # noqa: E402
from meshsmooth.kernels.connectivity import CompactTopology  # noqa: E402

RTOL = 1e-12
SHARED = ["fandisk.obj", "stanford-bunny.obj", "spot.obj", "cow.obj"]


def rel_diff(a, b) -> float:
    scale = np.abs(b).max()
    return float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a).max())


def defective_mesh() -> Mesh:
    """A jittered grid with a zero-length edge, a collinear (zero-area) triangle, a fin on an
    interior edge (non-manifold), and two unreferenced vertices."""
    g = grid_mesh(7, 6, jitter=0.3, seed=4)
    V, F = np.array(g.V), np.array(g.F)
    V[:, 2] = 0.05 * np.sin(3 * V[:, 0]) * np.cos(2 * V[:, 1])
    idx = np.arange(8 * 7).reshape(8, 7)
    a, b = idx[3, 3], idx[4, 3]
    V[b] = V[a]  # zero-length edge: two faces lose their area
    c, d, e = idx[2, 1], idx[2, 2], idx[2, 3]
    V[d] = 0.5 * (V[c] + V[e])  # d on the segment c-e
    fin_tip = len(V)
    V = np.vstack([V, V[idx[5, 5]] + [0.0, 0.0, 0.3], [[9.0, 9.0, 9.0], [-3.0, 1.0, 2.0]]])
    F = np.vstack([F, [[idx[5, 5], idx[5, 4], fin_tip], [c, e, d]]])
    return Mesh(V, F)


@pytest.fixture(params=["grid", "defective"])
def small_mesh(request):
    if request.param == "grid":
        return grid_mesh(9, 7, jitter=0.35, seed=1)
    return defective_mesh()


def bumpy(mesh: Mesh, seed: int = 0) -> np.ndarray:
    """Positions with noise (so that the Laplacian is far from zero)."""
    rng = np.random.default_rng(seed)
    return mesh.V + 0.02 * mesh.bbox_diagonal * rng.standard_normal(mesh.V.shape)


def fixed_mask(mesh: Mesh) -> np.ndarray:
    fixed = mesh.topology.boundary_vertices.copy()
    fixed[::11] = True
    return fixed


def kernel_results(mesh, V, weights, *, fixed, reorder, lam=0.6, mu=-0.65):
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=reorder)
    X = topo.to_internal(V)
    step = topo.to_external(av.averaging_step(X, topo, weights, lam))
    apply = topo.to_external(av.laplacian_pass(X, topo, weights, 1.0))
    taubin = topo.to_external(av.taubin_iteration(X, topo, weights, lam, mu))
    bilap = topo.to_external(av.bilaplacian_step(X, topo, weights, 0.25))
    return step, apply, taubin, bilap


def reference_results(mesh, V, weights, *, fixed, lam=0.6, mu=-0.65):
    topo = mesh.topology
    step = av.reference_step(V, topo, weights, lam, fixed=fixed)
    apply = av.reference_apply(V, topo, weights, fixed=fixed)
    Y = av.reference_step(V, topo, weights, lam, fixed=fixed)
    taubin = av.reference_step(Y, topo, weights, mu, fixed=fixed)
    L = averaging_laplacian(V, topo, weights, fixed=fixed)
    bilap = V - 0.25 * (L @ (L @ V))
    return step, apply, taubin, bilap


@pytest.mark.parametrize("weights", WEIGHTS)
@pytest.mark.parametrize("reorder", [None, "bfs", "rcm"])
def test_small_meshes_match_reference(small_mesh, weights, reorder):
    V = bumpy(small_mesh)
    fixed = fixed_mask(small_mesh)
    got = kernel_results(small_mesh, V, weights, fixed=fixed, reorder=reorder)
    want = reference_results(small_mesh, V, weights, fixed=fixed)
    for name, a, b in zip(("step", "apply", "taubin", "bilaplacian"), got, want):
        assert np.isfinite(a).all(), name
        assert rel_diff(a, b) <= RTOL, (name, rel_diff(a, b))


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED)
@pytest.mark.parametrize("weights", WEIGHTS)
def test_shared_meshes_match_reference(shared_mesh, name, weights):
    mesh = shared_mesh(name)
    V = bumpy(mesh, seed=2)
    fixed = mesh.topology.boundary_vertices
    got = kernel_results(mesh, V, weights, fixed=fixed, reorder="rcm")
    want = reference_results(mesh, V, weights, fixed=fixed)
    for label, a, b in zip(("step", "apply", "taubin", "bilaplacian"), got, want):
        assert rel_diff(a, b) <= RTOL, (label, rel_diff(a, b))


@pytest.mark.parametrize("weights", WEIGHTS)
def test_renumbering_changes_no_bit(weights):
    mesh = defective_mesh()
    V = bumpy(mesh, seed=3)
    fixed = fixed_mask(mesh)
    plain = kernel_results(mesh, V, weights, fixed=fixed, reorder=None)
    for reorder in ("bfs", "rcm", "rcm-degree"):
        other = kernel_results(mesh, V, weights, fixed=fixed, reorder=reorder)
        for a, b in zip(plain, other):
            assert np.array_equal(a, b)
    # the degree sort did renumber this irregular mesh
    orders = [CompactTopology(mesh.topology, reorder=r).order for r in ("rcm", "rcm-degree")]
    assert not np.array_equal(*orders)


@pytest.mark.parametrize("weights", WEIGHTS)
def test_thread_count_changes_no_bit(weights, monkeypatch):
    from meshsmooth.kernels import jit

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)  # every launch on all threads
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)  # however busy the machine is
    mesh = grid_mesh(100, 90, jitter=0.3, seed=5)
    assert mesh.n_vertices > 2 * jit.BLOCK  # the uniform passes split the rows by blocks
    V = bumpy(mesh, seed=6)
    fixed = fixed_mask(mesh)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = kernel_results(mesh, V, weights, fixed=fixed, reorder="rcm")
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = kernel_results(mesh, V, weights, fixed=fixed, reorder="rcm")
    finally:
        numba.set_num_threads(before)
    for a, b in zip(one, many):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("weights", WEIGHTS)
def test_fixed_and_unreferenced_vertices_stay_exactly(weights):
    mesh = defective_mesh()
    V = bumpy(mesh, seed=7)
    fixed = fixed_mask(mesh)
    step, apply, taubin, bilap = kernel_results(mesh, V, weights, fixed=fixed, reorder="rcm")
    still = fixed | ~mesh.topology.referenced_vertices
    assert still.sum() > 2
    for out in (step, taubin, bilap):
        assert np.array_equal(out[still], V[still])
    assert not apply[still].any()


def test_small_inputs_run_on_one_thread_and_restore_the_count(monkeypatch):
    from meshsmooth.kernels import jit

    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    before = numba.get_num_threads()
    with jit.launch(jit.SERIAL_BELOW - 1):
        assert numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    with jit.launch(jit.SERIAL_BELOW):
        assert numba.get_num_threads() == before


@pytest.mark.parametrize(("elsewhere", "affinity"), [(0, 2), (1, 2), (2, 2), (7, 2), (0, 1),
                                                     (3, 8)])
def test_launches_leave_the_cores_other_processes_run_on(monkeypatch, elsewhere, affinity):
    from meshsmooth.kernels import jit

    monkeypatch.setattr(jit, "ADAPT_THREADS", True)
    monkeypatch.setattr(jit, "_affinity", affinity)
    monkeypatch.setattr(jit, "_running_elsewhere", lambda: elsewhere)
    monkeypatch.setattr(jit, "_load", {"time": -1.0, "cpus": affinity})
    before = numba.get_num_threads()
    expected = min(before, affinity, max(1, affinity - elsewhere))
    with jit.launch(jit.SERIAL_BELOW):
        assert numba.get_num_threads() == expected
    assert numba.get_num_threads() == before
    with jit.launch(jit.SERIAL_BELOW - 1):
        assert numba.get_num_threads() == 1


def _fake_tasks(folder, states):
    """A ``/proc/<pid>/task``-like folder: one ``<tid>/stat`` per state letter."""
    for tid, state in enumerate(states, start=100):
        (folder / str(tid)).mkdir(parents=True)
        # a command name with spaces and parentheses, as the kernel writes it
        (folder / str(tid) / "stat").write_text(f"{tid} (py (worker) 1) {state} 1 2 3\n")
    return folder


def test_running_threads_of_this_process_are_counted_from_their_state(tmp_path):
    from meshsmooth.kernels import jit

    assert jit._running_threads(str(_fake_tasks(tmp_path / "a", "RSRSD"))) == 2
    assert jit._running_threads(str(_fake_tasks(tmp_path / "b", "SS"))) == 1  # at least us
    assert jit._running_threads(str(tmp_path / "missing")) == 1


def test_running_tasks_elsewhere_leave_out_this_process_threads(tmp_path):
    from meshsmooth.kernels import jit

    path = tmp_path / "loadavg"
    one = str(_fake_tasks(tmp_path / "one", "RS"))  # the reader alone runs
    three = str(_fake_tasks(tmp_path / "three", "RRRS"))  # the reader and two of its pool
    path.write_text("3.10 2.05 1.00 4/211 12345\n")  # 4 running machine-wide
    assert jit._running_elsewhere(str(path), one) == 3
    assert jit._running_elsewhere(str(path), three) == 1
    path.write_text("0.00 0.00 0.00 1/90 7\n")
    assert jit._running_elsewhere(str(path), one) == 0
    assert jit._running_elsewhere(str(path), three) == 0  # never below zero


def test_planar_grid_is_a_fixed_point_of_uniform_steps_on_a_regular_grid():
    # linear precision: on a regular planar grid with fixed boundary the uniform average of
    # the neighbours of an interior vertex is itself only for symmetric stencils; a
    # triangulated grid has six neighbours symmetric about the vertex
    mesh = grid_mesh(6, 6)
    topo = CompactTopology(mesh.topology, fixed=mesh.topology.boundary_vertices)
    X = topo.to_internal(mesh.V)
    out = topo.to_external(av.averaging_step(X, topo, "uniform", 0.5))
    np.testing.assert_allclose(out, mesh.V, atol=1e-15)


def numpy_mean_edge_length(mesh) -> float:
    """The reference: numpy's norm of every unique edge of the numbered edge list."""
    E = mesh.topology.edges
    return float(np.linalg.norm(mesh.V[E[:, 1]] - mesh.V[E[:, 0]], axis=1).mean())


def test_mean_edge_length_matches_mesh():
    mesh = defective_mesh()
    topo = CompactTopology(mesh.topology)
    h = av.mean_edge_length(topo.to_internal(mesh.V), topo)
    assert abs(h - mesh.mean_edge_length) <= RTOL * mesh.mean_edge_length


def test_mesh_mean_edge_length_from_rings_is_numpys_whatever_the_threads(monkeypatch):
    """Mesh.mean_edge_length (one pass over the vertex rings, the automatic stop's) equals the
    numpy mean over the edge list on a mesh with a fin (non-manifold edge), a zero-length
    edge and unreferenced vertices, and on one of several blocks on one thread and on all;
    NaN without edges."""
    from meshsmooth.kernels import jit
    from meshsmooth.kernels.discrepancy import mean_edge_length

    mesh = defective_mesh()
    assert abs(mesh.mean_edge_length - numpy_mean_edge_length(mesh)) <= \
        RTOL * numpy_mean_edge_length(mesh)
    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    big = grid_mesh(100, 90, jitter=0.3, seed=5)
    rings, V = big.topology.vertex_rings, bumpy(big, seed=3)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = mean_edge_length(rings, V)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = mean_edge_length(rings, V)
    finally:
        numba.set_num_threads(before)
    moved = big.with_vertices(V)
    assert one == many == moved.mean_edge_length
    assert abs(one - numpy_mean_edge_length(moved)) <= RTOL * one
    assert np.isnan(mean_edge_length((np.zeros(4, dtype=np.int32), np.zeros(0, dtype=np.int32)),
                                     np.zeros((3, 3))))


def test_cotangent_fallback_row_is_uniform():
    # the weights of a non-degenerate triangle add up to a positive row sum; a collinear
    # triangle (vertex 2 at the midpoint of 0-1) has floored cotangents, -1e8 at vertex 2
    # and 0.5e8 at vertices 0 and 1, so rows 0 and 1 get a negative sum and fall back
    # to uniform weights
    V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, -0.5, 0.0]])
    F = np.array([[0, 1, 2], [1, 0, 3]])
    mesh = Mesh(V, F)
    L = averaging_laplacian(mesh.V, mesh.topology, "cotangent").toarray()
    np.testing.assert_allclose(L[0], [-1.0, 1 / 3, 1 / 3, 1 / 3], rtol=1e-15)
    np.testing.assert_allclose(L[1], [1 / 3, -1.0, 1 / 3, 1 / 3], rtol=1e-15)
    topo = CompactTopology(mesh.topology, reorder=None)
    got = av.laplacian_pass(topo.to_internal(V), topo, "cotangent", 1.0)
    assert rel_diff(got, L @ V) <= RTOL


def test_corner_abs_sum_bounds_edge_weights():
    mesh = defective_mesh()
    V = bumpy(mesh, seed=8)
    from meshsmooth.operators import _corner_abs_sums, edge_weights

    topo = mesh.topology
    w = edge_weights(V, topo, "cotangent")[topo.adjacency_edge_index]
    edge_abs = np.bincount(topo.adjacency_rows, weights=np.abs(w), minlength=mesh.n_vertices)
    corner_abs = _corner_abs_sums(V, mesh.F, mesh.n_vertices)
    assert np.all(corner_abs >= edge_abs * (1 - 1e-12))
    cot = corner_cotangents(V, mesh.F)
    assert np.isclose(corner_abs.sum(), np.abs(cot).sum())  # each corner counted twice / 2


def test_unknown_weights_raise():
    mesh = grid_mesh(3, 3)
    topo = CompactTopology(mesh.topology)
    with pytest.raises(ValueError, match="unknown weights 'cubic'"):
        av.averaging_step(topo.to_internal(mesh.V), topo, "cubic", 0.5)


def scipy_breadth_first(topology) -> np.ndarray:
    """The breadth-first order of every component from its smallest vertex not yet visited,
    by scipy's ``breadth_first_order`` (the rows list neighbours by increasing index)."""
    from scipy.sparse.csgraph import breadth_first_order

    A = topology.vertex_adjacency
    seen = np.zeros(topology.n_vertices, dtype=bool)
    parts = []
    for seed in range(topology.n_vertices):
        if not seen[seed]:
            part = breadth_first_order(A, seed, directed=False, return_predecessors=False)
            seen[part] = True
            parts.append(part)
    return np.concatenate(parts)


@pytest.mark.parametrize("make", [defective_mesh, lambda: grid_mesh(30, 20, jitter=0.3)])
def test_breadth_first_numbering_is_scipys_and_renumbers_the_adjacency(make):
    from meshsmooth.kernels.connectivity import breadth_first

    mesh = make()  # the defective mesh: two unreferenced vertices, each a component
    ptr, idx = mesh.topology.vertex_rings
    order, rank, out_ptr, out_idx = breadth_first(ptr, idx)
    assert np.array_equal(order, scipy_breadth_first(mesh.topology))
    assert np.array_equal(rank[order], np.arange(mesh.n_vertices))
    # row r is the row of order[r], its neighbours mapped through rank, in original order
    for r, v in enumerate(order):
        assert out_idx[out_ptr[r]:out_ptr[r + 1]].tolist() == rank[idx[ptr[v]:ptr[v + 1]]].tolist()
    topo = CompactTopology(mesh.topology, reorder="bfs")
    assert np.array_equal(topo.order, order) and np.array_equal(topo.indices, out_idx)


def test_unknown_reordering_and_bad_fixed_raise():
    mesh = grid_mesh(3, 3)
    with pytest.raises(ValueError, match="unknown reordering 'morton'"):
        CompactTopology(mesh.topology, reorder="morton")
    with pytest.raises(ValueError, match=r"fixed must have shape \(16,\)"):
        CompactTopology(mesh.topology, fixed=np.zeros(5, bool))


@pytest.mark.parametrize("degree", [0, 1, 5, 6, 7, 9])
def test_neighbour_sum_adds_left_to_right_whatever_the_degree(degree):
    # rows of six take an unrolled path; it must add in the loop's order, bit for bit
    rng = np.random.default_rng(degree)
    Y = rng.standard_normal((50, 3)) * 10.0 ** rng.integers(-8, 8, size=(50, 1))
    indices = rng.choice(50, size=degree + 4, replace=False).astype(np.uint32)
    a, b = np.uint32(2), np.uint32(2 + degree)
    want = [0.0, 0.0, 0.0]
    for j in indices[a:b]:
        for c in range(3):
            want[c] = want[c] + float(Y[j, c])  # Python floats: IEEE double, in order
    got = av._neighbour_sum(indices, a, b, Y)
    assert [float(x) for x in got] == want


@pytest.mark.parametrize("reorder", [None, "bfs", "rcm"])
def test_checked_gathers_renumber_and_give_numpys_box_and_the_first_bad_vertex(reorder):
    mesh = defective_mesh()
    topo = CompactTopology(mesh.topology, fixed=fixed_mask(mesh), reorder=reorder)
    V = bumpy(mesh, seed=8)
    X, bounds = topo.to_internal_checked(V)
    assert bounds.finite and np.array_equal(X, V[topo.order])
    assert np.array_equal(bounds.lo, V.min(axis=0)) and np.array_equal(bounds.hi, V.max(axis=0))
    Y, bad, back = topo.to_external_checked(X)
    assert bad == -1 and back.finite and np.array_equal(Y, V)
    assert np.array_equal(back.lo, bounds.lo) and np.array_equal(back.hi, bounds.hi)
    for bad_value in (np.nan, np.inf, -np.inf):
        W = V.copy()
        W[[mesh.n_vertices // 2, mesh.n_vertices - 1], 1] = bad_value
        assert not topo.to_internal_checked(W)[1].finite
        Y, bad, back = topo.to_external_checked(topo.to_internal(W))
        assert bad == mesh.n_vertices // 2 and not back.finite  # the first, input numbering


@pytest.mark.parametrize("weights", WEIGHTS)
def test_passes_asked_for_boxes_give_numpys_box_of_their_result_and_the_same_result(
        weights, monkeypatch):
    """The box a pass takes on the rows it writes (uniform and frozen weights) or in a pass
    of its own (weights recomputed) is numpy's min/max of the result, over several blocks
    on all threads; the result is bit for bit that of the pass without it; a non-finite row
    in any block is seen."""
    from meshsmooth.kernels import jit
    from meshsmooth.kernels.bounds import block_parts, merge
    from meshsmooth.kernels.frozen import FrozenWeights

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)  # every launch on all threads
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    mesh = grid_mesh(120, 90, jitter=0.3, seed=2)  # 10.9k vertices: three blocks
    topo = CompactTopology(mesh.topology, fixed=fixed_mask(mesh), reorder="bfs")
    X = topo.to_internal(bumpy(mesh, seed=5))
    frozen = None if weights == "uniform" else FrozenWeights(topo, weights, X)
    steps = {
        "step": lambda **kw: av.averaging_step(X, topo, weights, 0.6, **kw),
        "lam L": lambda **kw: av.laplacian_pass(X, topo, weights, 0.6, **kw),
        "taubin": lambda **kw: av.taubin_iteration(X, topo, weights, 0.6, -0.65, **kw),
        "bilaplacian": lambda **kw: av.bilaplacian_step(X, topo, weights, 0.3, **kw),
    }
    if frozen is not None:  # uniform weights have no frozen form ("step" above)
        steps["frozen step"] = lambda **kw: av.averaging_step(X, topo, weights, 0.6,
                                                              weights_at=frozen, **kw)
    for name, step in steps.items():
        parts = block_parts(len(X))
        Y = step(parts=parts)
        assert np.array_equal(Y, step()), name
        lo, hi, finite = merge(parts)
        assert len(parts) == 3 and finite, name
        assert np.array_equal(lo, Y.min(axis=0)) and np.array_equal(hi, Y.max(axis=0)), name
    for row in (5, jit.BLOCK + 7, len(X) - 2):  # one in each block
        for bad in (np.nan, np.inf):
            W = X.copy()
            W[row, 1] = bad  # spreads to the row's neighbours, in the same block or the next
            parts = block_parts(len(X))
            av.averaging_step(W, topo, weights, 0.6, parts=parts)
            assert not merge(parts).finite
            if frozen is not None:
                parts = block_parts(len(X))
                av.averaging_step(W, topo, weights, 0.6, weights_at=frozen, parts=parts)
                assert not merge(parts).finite
    assert len(block_parts(0)) == 0 and merge(block_parts(0)).finite


def test_mean_edge_length_counts_each_edge_once_whatever_the_numbering():
    mesh = defective_mesh()
    V = bumpy(mesh, seed=9)
    values = []
    for reorder in (None, "rcm"):
        topo = CompactTopology(mesh.topology, reorder=reorder)
        values.append(av.mean_edge_length(topo.to_internal(V), topo))
    assert values[0] == values[1]  # bit for bit
    e = mesh.topology.edges
    lengths = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    assert values[0] == pytest.approx(lengths.mean(), rel=1e-13)
    # the per-row sums cover every edge exactly once (not once from each end)
    topo = CompactTopology(mesh.topology, reorder="rcm")
    sums = np.empty(mesh.n_vertices)
    av._row_length_sums(topo.indptr, topo.indices, topo.upper_neighbours,
                        topo.to_internal(V), sums)
    assert sums.sum() == pytest.approx(lengths.sum(), rel=1e-13)


def test_irregular_blocks_are_sorted_by_degree_and_regular_ones_kept():
    from meshsmooth.kernels.connectivity import sort_blocks_by_degree

    rng = np.random.default_rng(4)
    n, block = 1000, 100
    degree = np.where(rng.random(n) < 0.5, 6, rng.integers(3, 10, n))  # irregular
    order = rng.permutation(n)
    degree[order[:block]] = 6
    degree[order[5]] = 7  # the first block is regular (99 % degree 6)
    got = sort_blocks_by_degree(order, degree, block=block)
    assert np.array_equal(np.sort(got), np.arange(n))  # a permutation
    d = degree[got]
    assert np.array_equal(got[:block], order[:block])  # regular block untouched
    for start in range(block, n, block):
        seg = slice(start, start + block)
        assert np.all(np.diff(d[seg]) >= 0)  # sorted by degree
        assert set(got[seg]) == set(order[seg])  # rows stay within their block
        same = [v for v in got[seg] if degree[v] == 6]
        assert same == [v for v in order[seg] if degree[v] == 6]  # stable


def test_gathers_compile_once_for_writable_and_read_only_positions():
    # a read-only input (a Mesh's V) and a writable one must share one specialization: each
    # extra one is compiled on a first run
    from meshsmooth.kernels import connectivity as conn

    mesh = defective_mesh()
    topo = CompactTopology(mesh.topology, reorder="rcm")
    writable = np.array(mesh.V)
    assert not mesh.V.flags.writeable and writable.flags.writeable
    for V in (mesh.V, writable):
        X, bounds = topo.to_internal_checked(V)
        assert bounds.finite and np.array_equal(topo.to_external(X), mesh.V)
        assert np.array_equal(conn.gather_rows(V, topo.order.astype(np.uint32)), X)
    assert len(conn._gather_rows.signatures) == 1
    assert len(conn._gather_checked.signatures) == 1
