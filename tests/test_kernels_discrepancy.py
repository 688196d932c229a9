"""The automatic stop's kernels (meshsmooth.kernels.discrepancy) against their numpy references."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth as ms
from meshsmooth.autostop import (DiscrepancyMonitor, _normal_residual, _vertex_frame,
                                 estimate_noise, sample_rows)
from meshsmooth.geometry import vertex_areas, vertex_normals
from meshsmooth.kernels.discrepancy import (FRAME_RUNS, mean_edge_length, normal_residual,
                                            normal_rms, sampled_normal_rms, sampled_stop_frame,
                                            stop_frame, umbrella_pass, vertex_frame,
                                            weighted_normals)

from meshsmooth.kernels.incidence import faces_at

from conftest import grid_mesh

RTOL = 1e-12


def close(a, b):
    """Agreement to ``RTOL`` relative to the largest magnitude of the reference."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    scale = max(float(np.max(np.abs(b), initial=0.0)), 1e-300)
    assert float(np.max(np.abs(a - b), initial=0.0)) <= RTOL * scale


def open_mesh_with_unused_vertices():
    """A noisy curved grid (boundary) with three vertices no face uses, one between others."""
    grid = ms.add_noise(grid_mesh(23, 17), sigma=0.2, seed=1)
    V = grid.V.copy()
    V[:, 2] += 0.1 * np.sin(V[:, 0]) * np.cos(V[:, 1])
    n = len(V)
    extra = np.array([[5.0, -3.0, 2.0], [0.1, 0.2, 0.3], [-1.0, 4.0, 0.5]])
    V = np.vstack([V[:40], extra[:1], V[40:], extra[1:]])
    F = grid.F.copy()
    F[F >= 40] += 1                 # vertex 40 is now unused, and the last two
    mesh = ms.Mesh(V, F)
    assert mesh.topology.boundary_vertices.any()
    assert np.count_nonzero(~mesh.topology.referenced_vertices) == 3 == len(V) - n
    return mesh


@pytest.fixture(params=["bunny", "open"])
def mesh(request, shared_mesh):
    if request.param == "bunny":
        m = shared_mesh("stanford-bunny.obj")
        return ms.Mesh(np.asarray(m.V), np.asarray(m.F))
    return open_mesh_with_unused_vertices()


def test_vertex_frame_equals_the_numpy_reference(mesh):
    normals, areas = vertex_frame(mesh.V, mesh.F)
    ref_normals, ref_areas = _vertex_frame(mesh.V, mesh.F)
    close(normals, ref_normals)
    close(areas, ref_areas)
    # and the library's independent definitions (unused vertices: zero normal, zero area)
    close(areas, vertex_areas(mesh.V, mesh.F))
    used = mesh.topology.referenced_vertices
    assert np.allclose(normals[used], vertex_normals(mesh.V, mesh.F)[used], atol=1e-12)
    assert not normals[~used].any() and not areas[~used].any()
    assert np.allclose(np.linalg.norm(normals[used], axis=1), 1.0, atol=1e-14)


def test_normal_residual_equals_the_sparse_product(mesh):
    normals = _vertex_frame(mesh.V, mesh.F)[0]
    close(normal_residual(mesh.topology.vertex_rings, mesh.V, normals),
          _normal_residual(mesh, normals))


def test_mean_edge_length_takes_each_edge_once(mesh):
    # the reference numbers the unique edges (edge_structure) and averages their lengths
    fresh = ms.Mesh(mesh.V, mesh.F)
    value = mean_edge_length(fresh.topology.vertex_rings, fresh.V)
    assert "_edge_data" not in fresh.topology.__dict__  # no edge list was built for it
    assert value == pytest.approx(mesh.mean_edge_length, rel=RTOL)


def test_mean_edge_length_of_a_unit_square():
    # 5 edges: 4 sides of length 1 and a diagonal of sqrt(2)
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    mesh = ms.Mesh(V, np.array([[0, 1, 2], [0, 2, 3]]))
    assert mean_edge_length(mesh.topology.vertex_rings, V) == pytest.approx(
        (4 + np.sqrt(2)) / 5, rel=1e-15)


def test_normal_rms_equals_the_einsum_and_is_exact_for_a_normal_offset(mesh):
    rng = np.random.default_rng(5)
    X = mesh.V + rng.normal(scale=0.01, size=mesh.V.shape)
    M = rng.normal(size=mesh.V.shape)
    s = np.einsum("ij,ij->i", X - mesh.V, M)
    assert normal_rms(X, mesh.V, M) == pytest.approx(np.sqrt(s @ s), rel=RTOL)
    # D of every referenced vertex moved by c along its normal is c (weights sum to 1)
    monitor = DiscrepancyMonitor(mesh, 1.0, sample=None)
    normals = _vertex_frame(mesh.V, mesh.F)[0]
    c = 0.37 * mesh.mean_edge_length
    assert monitor.displacement(mesh.V + c * normals) == pytest.approx(0.37, rel=1e-12)
    # and so on a sample of the vertices, in the units of its own mean edge length
    sampled = DiscrepancyMonitor(mesh, 1.0, sample=100)
    assert len(sampled.rows) == 100
    assert sampled.displacement(mesh.V + c * normals) * sampled.scale == pytest.approx(
        c, rel=1e-12)


def test_normal_rms_takes_the_box_of_its_positions_in_the_same_pass(mesh):
    """The box the divergence check of an automatic run reads from the D pass: numpy's
    min/max, the same D bit for bit, and a non-finite coordinate seen."""
    rng = np.random.default_rng(6)
    X = mesh.V + rng.normal(scale=0.01, size=mesh.V.shape)
    M = rng.normal(size=mesh.V.shape)
    rms, bounds = normal_rms(X, mesh.V, M, bounds=True)
    assert rms == normal_rms(X, mesh.V, M)
    assert bounds.finite and np.array_equal(bounds.lo, X.min(axis=0))
    assert np.array_equal(bounds.hi, X.max(axis=0))
    X[-1, 0] = np.inf
    assert not normal_rms(X, mesh.V, M, bounds=True)[1].finite


def test_one_umbrella_pass_gives_both_the_residual_and_the_mean_edge_length(mesh):
    normals = _vertex_frame(mesh.V, mesh.F)[0]
    r, length = umbrella_pass(mesh.topology.vertex_rings, mesh.V, normals)
    close(r, _normal_residual(mesh, normals))
    assert length == pytest.approx(ms.Mesh(mesh.V, mesh.F).mean_edge_length, rel=RTOL)
    alone, same = umbrella_pass(mesh.topology.vertex_rings, mesh.V)
    assert alone is None and same == length


def test_the_noise_estimate_is_the_robust_formula_of_numpy_medians(mesh):
    # sigma_hat = 1.4826 MAD(r) / sqrt(median(1 + 1/k)) over the interior vertices, with
    # np.median on the numpy residual: equal to rounding
    normals = _vertex_frame(mesh.V, mesh.F)[0]
    degree = np.diff(mesh.topology.vertex_rings[0])
    inner = (degree > 0) & ~mesh.topology.boundary_vertices
    r = _normal_residual(mesh, normals)[inner]
    expected = 1.4826 * np.median(np.abs(r - np.median(r))) / np.sqrt(
        np.median(1.0 + 1.0 / degree[inner]))
    assert estimate_noise(mesh) == pytest.approx(expected, rel=1e-9)


def test_the_stop_frame_is_the_vertex_frame_and_the_umbrella_pass_bit_for_bit(mesh):
    rings = mesh.topology.vertex_rings
    normals, areas, r, length = stop_frame(rings, mesh.V, mesh.F)
    ref_normals, ref_areas = vertex_frame(mesh.V, mesh.F)
    ref_r, ref_length = umbrella_pass(rings, mesh.V, ref_normals)
    for a, b in ((normals, ref_normals), (areas, ref_areas), (r, ref_r)):
        np.testing.assert_array_equal(a, b)
    assert length == ref_length


def test_weighted_normals_fold_the_normalized_weights():
    rng = np.random.default_rng(3)
    normals, w = rng.normal(size=(50, 3)), rng.uniform(size=50)
    w[4] = 0.0
    np.testing.assert_array_equal(weighted_normals(normals, w, w.sum()),
                                  normals * np.sqrt(w / w.sum())[:, None])
    np.testing.assert_array_equal(weighted_normals(normals, 0 * w, 0.0), 0 * normals)


def test_the_stop_frame_has_the_same_bits_on_one_thread_and_all(mesh, monkeypatch):
    # the face pass sums fixed runs of faces, each in face order, then the runs in order:
    # the number of threads must not show in any bit
    import numba

    from meshsmooth.kernels import jit

    monkeypatch.setattr(jit, "SERIAL_BELOW", 0)  # every launch on all threads
    monkeypatch.setattr(jit, "ADAPT_THREADS", False)
    rings = mesh.topology.vertex_rings
    before = numba.get_num_threads()
    results = []
    try:
        for threads in (1, numba.config.NUMBA_NUM_THREADS):
            numba.set_num_threads(threads)
            results.append((*stop_frame(rings, mesh.V, mesh.F), *vertex_frame(mesh.V, mesh.F)))
    finally:
        numba.set_num_threads(before)
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)


def test_the_sampled_frame_is_the_stop_frame_at_its_rows_bit_for_bit(mesh):
    rings = mesh.topology.vertex_rings
    full = stop_frame(rings, mesh.V, mesh.F)
    rows = sample_rows(mesh.n_vertices, 301, above=0)
    assert len(np.unique(rows)) == 301 and rows.min() == 0 and rows.max() < mesh.n_vertices
    normals, areas, r, length, at = sampled_stop_frame(rings, mesh.V, mesh.F, rows)
    for a, b in ((normals, full[0][rows]), (areas, full[1][rows]), (r, full[2][rows]),
                 (at, mesh.V[rows])):
        np.testing.assert_array_equal(a, b)
    # the faces at the rows and their edge count given, as the stop keeps them: the same bits
    indptr = rings[0]
    faces = faces_at(mesh.F, len(mesh.V), rows, FRAME_RUNS)
    kept = sampled_stop_frame(rings, mesh.V, mesh.F, rows, faces,
                              int((indptr[rows + 1] - indptr[rows]).sum()))
    for a, b in zip(kept, (normals, areas, r, length, at)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="runs of the face pass"):  # one run: other sums
        sampled_stop_frame(rings, mesh.V, mesh.F, rows, faces_at(mesh.F, len(mesh.V), rows))
    # the sample's mean edge length: every edge at a sampled vertex, once per sampled end
    indptr, indices = rings
    ends = np.concatenate([np.full(indptr[i + 1] - indptr[i], i) for i in rows])
    others = np.concatenate([indices[indptr[i]:indptr[i + 1]] for i in rows])
    assert length == pytest.approx(
        np.linalg.norm(mesh.V[ends] - mesh.V[others], axis=1).mean(), rel=RTOL)
    # every vertex sampled: each edge counted from both ends, the mean of the unique edges
    every = sampled_stop_frame(rings, mesh.V, mesh.F, np.arange(mesh.n_vertices))
    assert every[3] == pytest.approx(full[3], rel=RTOL)


def test_the_sampled_discrepancy_is_the_einsum_over_its_rows():
    rng = np.random.default_rng(8)
    X, X0, M = rng.normal(size=(500, 3)), rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
    rows = rng.choice(500, size=40, replace=False)
    s = np.einsum("ij,ij->i", X[rows] - X0, M)
    assert sampled_normal_rms(X, rows, X0, M) == pytest.approx(np.sqrt(s @ s), rel=RTOL)


def test_the_sampled_noise_is_the_robust_formula_over_the_sample(shared_mesh):
    m = shared_mesh("stanford-bunny.obj")
    noisy = ms.add_noise(ms.Mesh(np.asarray(m.V), np.asarray(m.F)), sigma=0.3, seed=2)
    monitor = DiscrepancyMonitor(noisy, 1.0, sample=4000)
    rows = monitor.rows
    normals = _vertex_frame(noisy.V, noisy.F)[0]
    degree = np.diff(noisy.topology.vertex_rings[0])[rows]
    inner = (degree > 0) & ~noisy.topology.boundary_vertices[rows]
    r = _normal_residual(noisy, normals)[rows][inner]
    expected = 1.4826 * np.median(np.abs(r - np.median(r))) / np.sqrt(
        np.median(1.0 + 1.0 / degree[inner]))
    assert monitor.noise * monitor.scale == pytest.approx(expected, rel=1e-9)
    # an estimate of the same noise as every vertex gives: within a few standard errors
    full = DiscrepancyMonitor(noisy, 1.0, sample=None)
    assert monitor.noise == pytest.approx(full.noise, rel=0.05)
    assert monitor.scale == pytest.approx(full.scale, rel=0.01)
