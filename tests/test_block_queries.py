"""Closest points for blocks of queries far from M (meshsmooth.kernels.block_queries): the
answers of libigl's tree and of a brute-force search, to rounding, wherever the points are and
whatever their start faces; and the Tracker that uses them on a collapsing mesh."""

from __future__ import annotations

import numpy as np
import pytest

from meshsmooth import Mesh, Reference, add_noise, models, smoother
from meshsmooth.kernels import block_queries
from test_metrics import brute_force_closest
from test_proximity import _jittered_sphere


def _swept(ref, points, start):
    return block_queries.block_closest_points(np.asarray(points, float), np.asarray(start),
                                              ref._face_clusters())


def _assert_as_tree(ref, points, start):
    d2, face, closest = _swept(ref, points, start)
    d2t, facet, closestt = ref._query(np.asarray(points, float))  # the tree alone
    scale = float(np.ptp(ref._V, axis=0).max())
    np.testing.assert_allclose(np.sqrt(d2), np.sqrt(d2t), rtol=1e-12, atol=1e-15 * scale)
    # the closest point is the one on the face returned, at that distance
    np.testing.assert_allclose(np.linalg.norm(closest - points, axis=1), np.sqrt(d2),
                               rtol=1e-12, atol=1e-15 * scale)
    other = np.flatnonzero(face != facet)  # another face only where it is as close: a tie
    other = other[::max(1, len(other) // 32)]
    if len(other):
        _, tied, _ = brute_force_closest(np.asarray(points, float)[other], ref._V, ref._F)
        assert all(f in t for f, t in zip(face[other], tied))
    return d2, face


@pytest.mark.parametrize("scale", [0.3, 1e-3, 1e-12])
def test_a_collapsing_mesh_is_answered_as_the_tree_answers(scale):
    # a sphere shrunk about its centre: every face of M about as far as the closest one
    mesh = _jittered_sphere(1)
    ref = Reference(mesh)
    rng = np.random.default_rng(2)
    points = scale * mesh.V + scale * 0.01 * rng.normal(size=mesh.V.shape)
    for start in (rng.integers(0, mesh.n_faces, mesh.n_vertices),
                  ref._query(points)[1]):
        _assert_as_tree(ref, points, start)


def test_far_scattered_and_central_points_with_poor_starts():
    mesh = _jittered_sphere(2)
    ref = Reference(mesh)
    rng = np.random.default_rng(3)
    far = rng.normal(size=(70, 3)) * 10.0
    near = mesh.V[rng.integers(0, mesh.n_vertices, 90)] + 0.2 * rng.normal(size=(90, 3))
    centre = np.zeros((5, 3))  # every face nearly tied
    points = np.vstack([far, near, centre])
    _assert_as_tree(ref, points, rng.integers(0, mesh.n_faces, len(points)))


def test_agrees_with_brute_force_on_a_mesh_with_boundary_and_sharp_features():
    mesh = models.get("cad-part")
    ref = Reference(mesh)
    rng = np.random.default_rng(4)
    c = mesh.V.mean(axis=0)
    points = c + 0.05 * (mesh.V[rng.integers(0, mesh.n_vertices, 48)] - c)
    d2, _, _ = _swept(ref, points, rng.integers(0, mesh.n_faces, 48))
    dist, _, _ = brute_force_closest(points, mesh.V, mesh.F)
    np.testing.assert_allclose(np.sqrt(d2), dist, rtol=1e-12, atol=0)


@pytest.mark.parametrize("block", [1, 7, 32, 1000])
def test_the_answers_do_not_depend_on_the_block_size(block):
    mesh = _jittered_sphere(3)
    ref = Reference(mesh)
    rng = np.random.default_rng(5)
    points = 0.01 * rng.normal(size=(200, 3))
    start = rng.integers(0, mesh.n_faces, 200)
    d2, _, _ = block_queries.block_closest_points(points, start, ref._face_clusters(),
                                                  block=block)
    want, _, _ = brute_force_closest(points[:40], mesh.V, mesh.F)
    np.testing.assert_allclose(np.sqrt(d2[:40]), want, rtol=1e-12, atol=0)


def _morton_numpy(P):
    """Morton keys written out bit by bit (an independent statement of the order)."""
    lo = P.min(axis=0)
    span = float((P.max(axis=0) - lo).max())
    cells = np.clip(((P - lo) * ((1024 - 1e-3) / span)).astype(np.int64), 0, 1023)
    key = np.zeros(len(P), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            key |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return key


def test_morton_order_is_the_stable_order_of_interleaved_cell_bits():
    rng = np.random.default_rng(6)
    P = rng.uniform(-2.0, 3.0, size=(2000, 3))
    P[100:110] = P[5]  # equal points keep their order
    order = block_queries.morton_order(P)
    np.testing.assert_array_equal(order, np.argsort(_morton_numpy(P), kind="stable"))
    assert len(block_queries.morton_order(np.zeros((0, 3)))) == 0
    one = block_queries.morton_order(np.ones((3, 3)))  # no extent
    np.testing.assert_array_equal(one, [0, 1, 2])


def test_clusters_hold_their_faces_and_invert_their_order():
    mesh = _jittered_sphere(4)
    cl = Reference(mesh)._face_clusters()
    m = mesh.n_faces
    np.testing.assert_array_equal(np.sort(cl.order), np.arange(m))
    np.testing.assert_array_equal(cl.position[cl.order], np.arange(m))
    corners = cl.packed[:, :9].reshape(m, 3, 3)
    for k in range(len(cl.lo)):
        box = corners[k * cl.size:(k + 1) * cl.size].reshape(-1, 3)
        np.testing.assert_array_equal(cl.lo[k], box.min(axis=0))
        np.testing.assert_array_equal(cl.hi[k], box.max(axis=0))


def test_the_tracker_follows_a_collapsing_flow_without_the_tree(monkeypatch):
    # MCF with a large step shrinks the sphere towards a point: the rings and the grid
    # cannot certify those queries, the blocks answer them, and the values stay the tree's
    mesh = models.icosphere(3)
    ref = Reference(mesh)
    noisy = add_noise(mesh, sigma=0.2, seed=1)
    sm = smoother(noisy, "mcf", dt=3.0)
    swept = []
    real = block_queries.block_closest_points

    def counted(points, start, clusters, **kw):
        swept.append(len(points))
        return real(points, start, clusters, **kw)

    monkeypatch.setattr(block_queries, "block_closest_points", counted)
    track = ref.tracker()
    V = noisy.V
    for _ in range(7):  # to 1/1000 of its size
        test = noisy.with_vertices(V)
        got, want = track.metrics(test), ref.metrics(test)
        assert got["E_v"] == pytest.approx(want["E_v"], rel=1e-12, abs=0)
        assert got["E_n"] == pytest.approx(want["E_n"], rel=1e-12, abs=0)
        V = sm.step(V)
    assert np.ptp(V, axis=0).max() < 0.01 * np.ptp(mesh.V, axis=0).max()  # it did shrink
    assert sum(swept) > mesh.n_vertices  # and the blocks answered many of the queries


def test_non_finite_points_and_missing_guesses_are_left_to_the_tree(monkeypatch):
    mesh = _jittered_sphere(5)
    ref = Reference(mesh)
    rng = np.random.default_rng(7)
    points = 1e-3 * rng.normal(size=(80, 3))
    points[3] = np.nan
    guess = rng.integers(0, mesh.n_faces, 80)
    guess[4] = -1
    given = []
    real = block_queries.block_closest_points
    monkeypatch.setattr(block_queries, "block_closest_points",
                        lambda P, start, cl: given.append(len(P)) or real(P, start, cl))
    d2, face, _ = ref._query(points, guess)
    assert given == [78]  # the blocks took the others
    d2t, _, _ = ref._query(points)
    keep = np.isfinite(points).all(axis=1)
    np.testing.assert_allclose(np.sqrt(d2[keep]), np.sqrt(d2t[keep]), rtol=1e-12)
    assert face[4] >= 0  # answered by the tree


def test_a_mesh_of_one_face():
    mesh = Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    ref = Reference(mesh)
    points = np.array([[0.2, 0.2, 5.0], [3.0, 3.0, 0.0], [-1.0, -1.0, -1.0]])
    d2, face, closest = _swept(ref, points, [0, 0, 0])
    np.testing.assert_allclose(d2, [25.0, 12.5, 3.0], rtol=1e-15)
    np.testing.assert_allclose(closest, [[0.2, 0.2, 0.0], [0.5, 0.5, 0.0], [0, 0, 0]],
                               atol=1e-15)
    assert face.tolist() == [0, 0, 0]


def test_start_faces_out_of_range_are_refused():
    ref = Reference(_jittered_sphere(6))
    with pytest.raises(ValueError, match="start faces"):
        _swept(ref, np.zeros((2, 3)), [0, -1])


def test_infinite_coordinates_take_the_cells_at_the_ends():
    # an infinite coordinate falls in the last (or first) cell of its axis: the order is that
    # of the same points with the infinities moved to the finite points' bounds
    rng = np.random.default_rng(9)
    P = rng.uniform(0.0, 1.0, size=(60, 3))
    P[:2] = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]  # the bounds of the finite points
    Q = P.copy()
    P[[5, 17, 30], [0, 1, 2]] = np.inf
    P[[8, 40], [2, 0]] = -np.inf
    Q[[5, 17, 30], [0, 1, 2]] = 1.0
    Q[[8, 40], [2, 0]] = 0.0
    np.testing.assert_array_equal(block_queries.morton_order(P), block_queries.morton_order(Q))
