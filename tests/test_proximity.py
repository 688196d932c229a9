"""Warm-started, certified closest-point queries (meshsmooth.kernels.proximity) and the
Tracker of E_v/E_n built on them: they must reproduce libigl's tree (and a brute-force
search) to rounding, whatever the guesses."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import grid_mesh
from meshsmooth import Mesh, Reference, add_noise, models, smoother
from meshsmooth.kernels import proximity
from test_metrics import brute_force_closest, closest_point_on_triangle


def _pair(T1, T2):
    V = np.array(list(T1) + list(T2), dtype=float)
    return V, np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64)


def _tri_distance(V, F, f=0, g=1) -> float:
    return float(np.sqrt(proximity._triangle_triangle_d2(V, F, f, g)))


def _sampled_distance(V, F, f, g, samples=25) -> float:
    """An upper bound on the distance between faces f and g by dense sampling of both."""
    u, v = np.meshgrid(np.linspace(0, 1, samples), np.linspace(0, 1, samples))
    keep = u + v <= 1 + 1e-12
    bary = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], axis=1)
    best = np.inf
    for s, o in ((f, g), (g, f)):
        a, b, c = V[F[o]]
        for p in bary @ V[F[s]]:
            q, _ = closest_point_on_triangle(p, a, b, c)
            best = min(best, float(np.linalg.norm(p - q)))
    return best


# -- triangle-triangle distances -------------------------------------------------------------
def test_triangle_distance_analytic_cases():
    T = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    # parallel copy lifted by 0.3: distance 0.3
    V, F = _pair(T, [(x, y, 0.3) for x, y, _ in T])
    assert _tri_distance(V, F) == pytest.approx(0.3, abs=1e-15)
    # a triangle piercing the first one: distance 0
    V, F = _pair(T, [(0.2, 0.2, -1), (0.3, 0.2, 1), (0.2, 0.3, 1)])
    assert _tri_distance(V, F) < 1e-15
    # skew edges: the x axis segment and a segment along y at height 0.5 above x = 0.5
    V, F = _pair([(0, 0, 0), (1, 0, 0), (0.5, -1, -3)],
                 [(0.5, -1, 0.5), (0.5, 1, 0.5), (0.5, 0, 4)])
    assert _tri_distance(V, F) == pytest.approx(0.5, abs=1e-15)
    # a vertex straight above the interior
    V, F = _pair(T, [(0.25, 0.25, 0.7), (5, 5, 9), (-5, 5, 9)])
    assert _tri_distance(V, F) == pytest.approx(0.7, abs=1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_triangle_distance_against_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    V = rng.normal(size=(6, 3))
    F = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64)
    exact, sampled = _tri_distance(V, F), _sampled_distance(V, F, 0, 1)
    assert exact <= sampled + 1e-12  # a distance between points of the faces is an upper bound
    spacing = np.linalg.norm(V[F] - V[F][:, [1, 2, 0]], axis=2).max() / 24
    assert sampled - exact <= spacing


# -- clearances ------------------------------------------------------------------------------
def _jittered_sphere(seed=0):
    m = models.icosphere(2)
    rng = np.random.default_rng(seed)
    return Mesh(m.V * (1 + 0.05 * rng.standard_normal((len(m.V), 1))), m.F)


@pytest.mark.parametrize("cap", [0.05, 0.3, 10.0])
def test_clearances_match_all_pairs(cap):
    mesh = _jittered_sphere()
    rings = mesh.topology.face_rings
    V, F = mesh.V.astype(float), mesh.F.astype(np.int64)
    fast = proximity.clearances(V, F, rings, cap=cap)
    slow = proximity.clearances_numpy(V, F, rings, cap=cap)
    np.testing.assert_allclose(fast, slow, rtol=1e-15, atol=0)
    assert fast.max() <= cap
    # a grid of other cells (a caller's) gives the same clearances
    for cell in (0.3 * cap, 2.0):
        grid = proximity.face_grid(V, F, cell)
        assert np.array_equal(proximity.clearances(V, F, rings, cap=cap, grid=grid), fast)


def test_clearance_is_zero_where_the_surface_meets_itself():
    sheet = grid_mesh(6, 6)
    V = np.vstack([sheet.V, [[0.42, 0.42, -1.0], [0.5, 0.42, 1.0], [0.42, 0.5, 1.0]]])
    F = np.vstack([sheet.F, [[len(sheet.V), len(sheet.V) + 1, len(sheet.V) + 2]]])
    mesh = Mesh(V, F)
    c = proximity.clearances(mesh.V.astype(float), mesh.F.astype(np.int64),
                             mesh.topology.face_rings, cap=1.0)
    assert c[-1] < 1e-15
    pierced = brute_force_closest(np.array([[0.44, 0.44, 0.0]]), mesh.V, mesh.F[:-1])[1][0]
    assert (c[pierced] < 1e-15).all()


# -- queries ---------------------------------------------------------------------------------
def _tree_answer(ref, points):
    return ref._query(np.asarray(points, float))


def _assert_same_as_tree(ref, points, guess):
    d2, face, closest = ref._query(np.asarray(points, float), np.asarray(guess))
    d2t, facet, closestt = _tree_answer(ref, points)
    scale = float(np.ptp(ref._V, axis=0).max())
    np.testing.assert_allclose(np.sqrt(d2), np.sqrt(d2t), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(closest, closestt, rtol=0, atol=1e-9 * scale)
    # the face may differ only where several are equally close
    other = np.flatnonzero(face != facet)
    other = other[::max(1, len(other) // 64)]  # brute force on a sample of them (it is O(m))
    if len(other):
        _, tied, _ = brute_force_closest(np.asarray(points, float)[other], ref._V, ref._F)
        assert all(f in t for f, t in zip(face[other], tied))


def test_queries_with_any_guess_equal_the_tree():
    mesh = _jittered_sphere(1)
    ref = Reference(mesh)
    rng = np.random.default_rng(3)
    points = rng.normal(size=(400, 3)) * rng.uniform(0.2, 2.0, size=(400, 1))
    for guess in (rng.integers(0, mesh.n_faces, 400), np.full(400, -1),
                  _tree_answer(ref, points)[1]):
        _assert_same_as_tree(ref, points, guess)


def test_guessed_queries_agree_with_brute_force():
    mesh = _jittered_sphere(2)
    ref = Reference(mesh)
    rng = np.random.default_rng(4)
    points = mesh.V[rng.integers(0, mesh.n_vertices, 60)] + 0.05 * rng.normal(size=(60, 3))
    d2, _, _ = ref._query(points, rng.integers(0, mesh.n_faces, 60))
    dist, _, _ = brute_force_closest(points, mesh.V, mesh.F)
    np.testing.assert_allclose(np.sqrt(d2), dist, rtol=0, atol=1e-14)


def test_thin_shell_is_answered_exactly():
    # two sheets 0.02 apart: points between them have closest faces on either sheet, whose
    # rings do not contain each other
    a, b = grid_mesh(8, 8), grid_mesh(8, 8)
    V = np.vstack([a.V, b.V + [0.0, 0.0, 0.02]])
    F = np.vstack([a.F, b.F[:, ::-1] + len(a.V)])
    ref = Reference(Mesh(V, F))
    rng = np.random.default_rng(5)
    points = np.column_stack([rng.uniform(0.05, 0.95, (300, 2)), rng.uniform(-0.01, 0.03, 300)])
    start = _tree_answer(ref, points + [0.0, 0.0, 0.015])[1]  # often the wrong sheet
    _assert_same_as_tree(ref, points, start)


def _grid_search(mesh, points, start, **kw):
    ref = Reference(mesh)
    packed = ref._local_index()[0]
    return proximity.bounded_closest_points(np.asarray(points, float), np.asarray(start),
                                            packed, ref._face_grid(), **kw)


def test_grid_search_from_any_start_face_finds_the_closest_face():
    # the search is bounded by the start face's distance, however poor the start
    mesh = _jittered_sphere(2)
    rng = np.random.default_rng(6)
    points = mesh.V[rng.integers(0, mesh.n_vertices, 40)] + 0.1 * rng.normal(size=(40, 3))
    start = rng.integers(0, mesh.n_faces, 40)
    d2, face, closest, found = _grid_search(mesh, points, start, max_cells=10**9)
    assert found.all()
    dist, tied, _ = brute_force_closest(points, mesh.V, mesh.F)
    np.testing.assert_allclose(np.sqrt(d2), dist, rtol=0, atol=1e-14)
    assert all(f in t for f, t in zip(face, tied))
    np.testing.assert_allclose(np.linalg.norm(closest - points, axis=1), dist, atol=1e-14)


def test_one_pass_with_the_grid_equals_the_rings_then_the_grid():
    # warm_closest_points(grid=...) searches the grid from where the rings stopped, in the
    # same pass: the answers of the two passes, to rounding (here bit for bit; a clean CI
    # compile once differed in the last bit of some distances: the kernels may fuse
    # products and sums into multiply-adds differently, kernels.jit)
    mesh = _jittered_sphere(2)
    ref = Reference(mesh)
    packed, rings, clearance = ref._local_index()
    grid = ref._face_grid()
    rng = np.random.default_rng(7)
    points = mesh.V[rng.integers(0, mesh.n_vertices, 400)] + 0.05 * rng.normal(size=(400, 3))
    points[:2] = [[np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]]  # no answer; the centre
    guess = rng.integers(-1, mesh.n_faces, 400)  # poor guesses: many fail the rings
    guess[:2] = 0
    d2, face, closest, ok = proximity.warm_closest_points(points, guess, packed, rings,
                                                          clearance)
    rest = np.flatnonzero(~ok & (guess >= 0))
    assert 50 < len(rest) < 390
    ended = face.copy()  # where the rings stopped: the start of the grid search
    r = proximity.bounded_closest_points(points[rest], face[rest], packed, grid)
    assert 20 < r[3].sum() < len(rest)  # answered by the grid, and left to the tree
    assert np.array_equal(r[1][~r[3]], face[rest][~r[3]])  # the start, where not found
    d2[rest], face[rest], closest[rest] = r[0], r[1], r[2]
    ok[rest] = r[3]
    got = proximity.warm_closest_points(points, guess, packed, rings, clearance, grid=grid)
    assert np.array_equal(got[3], ok)
    assert not ok[:2].any()  # the NaN point; the centre, its cube over every cell
    np.testing.assert_allclose(got[0][ok], d2[ok], rtol=1e-14, atol=0)
    np.testing.assert_allclose(got[2][ok], closest[ok], rtol=0, atol=1e-14)
    other = ok & (got[1] != face)  # another face only where both are as close (a tie)
    np.testing.assert_allclose(got[0][other], d2[other], rtol=1e-14, atol=0)
    assert np.array_equal(got[1][~ok], ended[~ok])  # where a wider search would start


def test_grid_search_leaves_far_points_and_missing_starts_to_the_tree():
    mesh = _jittered_sphere(2)
    near = mesh.V[:3] * 1.01
    far = np.array([[40.0, 0.0, 0.0], [1e300, -1e300, 1e300]])  # cubes over the whole grid
    points = np.vstack([near, far, near[:1]])
    at = [int(np.flatnonzero((mesh.F == i).any(axis=1))[0]) for i in range(3)]  # a face at each
    start = np.array(at + [0, 0, -1])
    _, _, _, found = _grid_search(mesh, points, start)
    assert found.tolist() == [True, True, True, False, False, False]
    # allowed every cell, the far point is answered exactly too
    d2, _, _, found = _grid_search(mesh, far[:1], [0], max_cells=10**9)
    assert found.all()
    assert np.sqrt(d2[0]) == pytest.approx(brute_force_closest(far[:1], mesh.V, mesh.F)[0][0],
                                           rel=1e-14)


def _sequence(mesh, method, steps, seed=0):
    noisy = add_noise(mesh, sigma=0.3, seed=seed)
    sm = smoother(noisy, method)
    out, V = [noisy.V], noisy.V
    for _ in range(steps):
        V = sm.step(V)
        out.append(V)
    return noisy, out


def _assert_tracker_matches(mesh, method, steps):
    ref = Reference(mesh)
    noisy, states = _sequence(mesh, method, steps)
    track = ref.tracker()
    for V in states:
        test = noisy.with_vertices(V)
        got, want = track.metrics(test), ref.metrics(test)
        assert got["E_v"] == pytest.approx(want["E_v"], rel=1e-12, abs=0)
        assert got["E_n"] == pytest.approx(want["E_n"], rel=1e-12, abs=0)
        _assert_same_as_tree(ref, V, track._guesses["vertices"])
    return ref, noisy, states


@pytest.mark.parametrize("method", ["taubin", "bilateral-normal"])
def test_tracker_follows_a_smoothing_run_exactly_on_the_cad_part(method):
    _assert_tracker_matches(models.get("cad-part"), method, 12)


@pytest.mark.parametrize("name", ["fandisk.obj"])  # the bunny: same check, 160 s
def test_tracker_follows_a_smoothing_run_exactly_on_real_meshes(shared_mesh, name):
    ref, noisy, states = _assert_tracker_matches(shared_mesh(name), "taubin", 4)
    # and the local search answers most queries of a moving mesh (the point of it)
    prev = ref._query(states[-2])[1]
    *_, ok = proximity.warm_closest_points(states[-1], prev, *ref._local_index())
    assert ok.mean() > 0.8


def test_tracker_starts_over_on_another_mesh():
    ref = Reference(models.icosphere(2))
    track = ref.tracker()
    track.metrics(models.icosphere(2))
    other = models.icosphere(3)  # another vertex count: the guesses do not apply
    assert track.metrics(other) == pytest.approx(ref.metrics(other), rel=1e-12)
    assert len(track._guesses["vertices"]) == other.n_vertices


def test_queries_are_taken_in_the_stable_order_of_their_guesses():
    from meshsmooth.kernels.proximity import _by_guess

    rng = np.random.default_rng(4)
    guess = rng.integers(-1, 50, size=1000)
    np.testing.assert_array_equal(_by_guess(guess, 50), np.argsort(guess, kind="stable"))
    assert len(_by_guess(np.empty(0, dtype=np.int64), 50)) == 0


# -- the edge lines of the packed faces ------------------------------------------------------
def _lower_bound2(packed, p, S):
    """The kernels' lower bound on the squared distance from point p to face S."""
    h = float(proximity._plane_distance(p[0], p[1], p[2], packed, S))
    pad = proximity._rounding_pad(p[0], p[1], p[2])
    return float(proximity._face_bound2(p[0], p[1], p[2], pad, h, packed, S))


def test_edge_lines_bound_the_distance_from_below_and_are_exact_off_an_edge():
    # the unit right triangle: a point beside the middle of its edge (a, b), lifted by 0.2,
    # is 0.3 from the edge's line in the plane: 0.3^2 + 0.2^2, the distance itself
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    packed = proximity.pack_faces(V, F, np.array([[0.0, 0, 1]]))
    r = 1 / np.sqrt(2)
    np.testing.assert_allclose(packed[0, 12:], [0, -1, 0, 0, r, r, 0, r, -1, 0, 0, 0],
                               rtol=0, atol=1e-15)  # (a, b), (b, c), (c, a): outward
    # the other orientation of the normal gives the same lines
    np.testing.assert_array_equal(
        proximity.pack_faces(V, F, np.array([[0.0, 0, -1]]))[0, 12:], packed[0, 12:])
    assert _lower_bound2(packed, np.array([0.5, -0.3, 0.2]), 0) == pytest.approx(0.13,
                                                                                 abs=1e-11)
    assert _lower_bound2(packed, np.array([0.2, 0.3, -0.4]), 0) == pytest.approx(0.16,
                                                                                 abs=1e-11)
    # beyond a vertex the bound is below the distance: (1.2, -0.1, 0) is sqrt(0.05) from b,
    # 0.1 beyond the line of (a, b) and 0.1 / sqrt(2) beyond that of (b, c)
    assert _lower_bound2(packed, np.array([1.2, -0.1, 0.0]), 0) == pytest.approx(0.01,
                                                                                 abs=1e-11)
    # on a jittered sphere: never above the distance, equal to it where the closest point
    # lies inside the face or on an edge, zero for points of the face
    mesh = _jittered_sphere(3)
    ref = Reference(mesh)
    packed = ref._local_index()[0]
    rng = np.random.default_rng(11)
    tight = 0
    for S in rng.integers(0, len(packed), 40):
        a, b, c = packed[S, :9].reshape(3, 3)
        for p in rng.dirichlet([1, 1, 1], size=5) @ np.array([a, b, c]):
            assert _lower_bound2(packed, p, S) == 0.0
        for p in (a + b + c) / 3 + 0.3 * rng.normal(size=(25, 3)):
            q, feature = closest_point_on_triangle(p, a, b, c)
            d2 = float(np.sum((p - q) ** 2))
            lb = _lower_bound2(packed, p, S)
            assert lb <= d2
            if feature != "vertex":  # short of it by the margin: about 2 sqrt(d2) 1e-11
                assert lb == pytest.approx(d2, rel=1e-9, abs=1e-10 * np.sqrt(d2))
                tight += 1
    assert tight > 200


def _without(packed, first):
    """The packed faces with columns ``first:`` zeroed: from 12 on, no edge lines (the
    plane bound alone); from 9 on, no plane either (no bound at all)."""
    out = packed.copy()
    out[:, first:] = 0.0
    return out


def _assert_same_answers(got, want):
    """Equal (d2, face, closest, answered) of two queries, bit for bit where answered (the
    other entries of d2 and closest are undefined)."""
    ok = want[3]
    np.testing.assert_array_equal(got[3], ok)
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_array_equal(got[0][ok], want[0][ok])
    np.testing.assert_array_equal(got[2][ok], want[2][ok])
    assert ok.any()


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.5), (30.0, -20.0, 50.0)])
def test_the_edge_bound_keeps_ties_at_a_shared_edge(offset):
    # two faces folded along a shared edge, 0.01 long, turned at random and moved off the
    # origin; points within 1e-12 to 1e-3 of the wedge where both faces are equally close
    # (the shared edge is closest for both, their computed distances tied to rounding): the
    # answers must be those without the bound, bit for bit, however the tie falls
    rng = np.random.default_rng(12)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    L, k = 0.01, 0.003
    V = np.array([[0, 0, 0], [L, 0, 0], [L / 2, L, -k], [L / 2, -L, -k]]) @ R.T + offset
    F = np.array([[0, 1, 2], [1, 0, 3]])
    ref = Reference(Mesh(V, F))
    packed = ref._local_index()[0]
    rings = (np.array([0, 2, 4]), np.array([0, 1, 1, 0]))
    clearance = np.array([1e3, 1e3])
    n = 4000
    beta = np.arctan2(k, L)
    r = L * 10.0 ** rng.uniform(-3, 0, n)
    psi = beta * (1 - 10.0 ** rng.uniform(-12, -3, n)) * rng.choice([-1, 1], n)
    points = offset + np.stack([rng.uniform(0.1, 0.9, n) * L, r * np.sin(psi),
                                r * np.cos(psi)], axis=1) @ R.T
    grid = ref._face_grid()
    for start in (0, 1):
        guess = np.full(n, start)
        _assert_same_answers(
            proximity.warm_closest_points(points, guess, packed, rings, clearance),
            proximity.warm_closest_points(points, guess, _without(packed, 12), rings,
                                          clearance))
        _assert_same_answers(
            proximity.bounded_closest_points(points, guess, packed, grid),
            proximity.bounded_closest_points(points, guess, _without(packed, 9), grid))


def test_the_edge_bound_changes_no_answer():
    # the queries of a smoothing run, with and without the edge lines (the grid: without any
    # bound, as it searched before them): the same answers, bit for bit, from the rings, the
    # grid and the blocks
    from meshsmooth.kernels.block_queries import block_closest_points, face_clusters

    mesh = models.get("irregular-bunny")
    ref = Reference(mesh)
    packed, rings, clearance = ref._local_index()
    grid = ref._face_grid()
    noisy, states = _sequence(mesh, "taubin", 6)
    prev, by_grid = None, 0
    for V in states:
        points = np.ascontiguousarray(V)
        if prev is not None:
            got = proximity.warm_closest_points(points, prev, packed, rings, clearance)
            _assert_same_answers(got, proximity.warm_closest_points(
                points, prev, _without(packed, 12), rings, clearance))
            rest = np.flatnonzero(~got[3])
            by_grid += len(rest)
            _assert_same_answers(
                proximity.bounded_closest_points(points[rest], got[1][rest], packed, grid),
                proximity.bounded_closest_points(points[rest], got[1][rest],
                                                 _without(packed, 9), grid))
        prev = ref._query(points)[1]
    assert by_grid > 100  # the grid searched a share of them
    # far points (the mesh shrunk about its centre) in the grid and in the blocks
    centre = mesh.V.mean(axis=0)
    far = np.ascontiguousarray(centre + 0.3 * (states[-1] - centre))
    start = ref._query(states[-1])[1]
    got = proximity.bounded_closest_points(far, start, packed, grid, max_cells=10**9)
    _assert_same_answers(got, proximity.bounded_closest_points(
        far, start, _without(packed, 9), grid, max_cells=10**9))
    assert got[3].all()
    _assert_same_answers(
        (*block_closest_points(far, start, face_clusters(packed)), got[3]),
        (*block_closest_points(far, start, face_clusters(_without(packed, 12))), got[3]))


def test_a_sliver_is_never_skipped_by_its_inexact_plane(monkeypatch):
    # a face 1e-11 as high as it is long has a normal off by about 1e-5 (the cross product
    # of two nearly parallel edges): its own apex can lie farther from that computed plane
    # than another face lies from the apex, and a plane test would skip the face the apex
    # lies on. pack_faces gives such a face no plane and no edge lines.
    from meshsmooth.metrics import _face_geometry

    delta = 1e-9
    for seed in range(40):
        rng = np.random.default_rng(seed)
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        sliver = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-11, 0]])
        apex = sliver[2]
        other = apex + [[-0.1, -0.1, delta], [0.1, -0.1, delta], [0.0, 0.1, delta]]
        V = np.vstack([sliver, other]) @ R.T + rng.normal(size=3)
        F = np.array([[0, 1, 2], [3, 4, 5]])
        normals = _face_geometry(V, F)[0]
        if abs(normals[0] @ (V[2] - V[0])) > 10 * delta:  # the plane misses the apex
            break
    else:
        pytest.fail("no rotation put the sliver's apex off its computed plane")
    ref = Reference(Mesh(V, F))
    packed, _, _ = ref._local_index()
    assert not packed[0, 9:].any() and packed[1, 9:].any()
    p = V[2:3]  # the apex: on the sliver, delta from the other face
    rings = (np.array([0, 2, 4]), np.array([0, 1, 0, 1]))
    d2, face, _, ok = proximity.warm_closest_points(p, np.array([1]), packed, rings,
                                                    np.array([1e3, 1e3]))
    assert ok[0] and face[0] == 0 and d2[0] < 1e-30
    d2, face, _, ok = proximity.bounded_closest_points(p, np.array([1]), packed,
                                                       ref._face_grid())
    assert ok[0] and face[0] == 0 and d2[0] < 1e-30
    # with its plane kept, the ring search would answer the other face, delta away
    monkeypatch.setattr(proximity, "PLANE_TOLERANCE", np.inf)
    planed = proximity.pack_faces(ref._V, ref._F, ref._normals)
    assert planed[0, 9:].any()
    d2, face, _, ok = proximity.warm_closest_points(p, np.array([1]), planed, rings,
                                                    np.array([1e3, 1e3]))
    assert ok[0] and face[0] == 1 and d2[0] == pytest.approx(delta**2, rel=1e-3)
