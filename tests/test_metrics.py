"""Error metrics E_v and E_n (eqs. 4, 5): analytic cases, invariances, brute force, real pairs."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import grid_mesh
from meshsmooth import Mesh, MeshsmoothError, MeshValidationError, Reference, error_metrics, models
from meshsmooth.models import _midpoint_subdivide

SRC = str(Path(__file__).resolve().parents[1] / "src")


# -- an independent brute-force implementation -----------------------------------------------
def closest_point_on_triangle(p, a, b, c):
    """Ericson, Real-Time Collision Detection, 5.1.5; returns (point, feature).

    feature is "vertex", "edge" or "face": the part of the triangle the closest point lies in.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ab @ ap, ac @ ap
    if d1 <= 0 and d2 <= 0:
        return a, "vertex"
    bp = p - b
    d3, d4 = ab @ bp, ac @ bp
    if d3 >= 0 and d4 <= d3:
        return b, "vertex"
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return a + d1 / (d1 - d3) * ab, "edge"
    cp = p - c
    d5, d6 = ab @ cp, ac @ cp
    if d6 >= 0 and d5 <= d6:
        return c, "vertex"
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return a + d2 / (d2 - d6) * ac, "edge"
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return b + w * (c - b), "edge"
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    return a + ab * v + ac * w, "face"


def brute_force_closest(points, V, F):
    """For each point: distance to the mesh, the list of closest faces (all faces within
    1e-9 relative of the minimum: ties), and the feature of the first closest face."""
    dist = np.empty(len(points))
    faces, feature = [], []
    for i, p in enumerate(points):
        d_all, kinds = [], []
        for a, b, c in V[F]:
            q, kind = closest_point_on_triangle(p, a, b, c)
            d_all.append(np.linalg.norm(p - q))
            kinds.append(kind)
        d_all = np.array(d_all)
        dist[i] = d_all.min()
        tied = np.flatnonzero(d_all <= dist[i] * (1 + 1e-9) + 1e-15)
        faces.append(tied)
        feature.append(kinds[tied[0]])
    return dist, faces, feature


def unit_normals(V, F):
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True), 0.5 * np.linalg.norm(n, axis=1)


def brute_force_metrics(ref, test):
    """E_v and E_n written directly from eqs. (4) and (5), plus the two fields and the
    number of centroids with several equally close faces (whose smallest deviation counts)."""
    dist, _, _ = brute_force_closest(test.V, ref.V, ref.F)
    n_test, a_test = unit_normals(test.V, test.F)
    A_vertex = np.zeros(len(test.V))
    for f, tri in enumerate(test.F):
        A_vertex[tri] += a_test[f]
    E_v = np.sqrt((A_vertex * dist**2).sum() / (3 * a_test.sum()))
    _, faces, _ = brute_force_closest(test.V[test.F].mean(axis=1), ref.V, ref.F)
    n_ref, _ = unit_normals(ref.V, ref.F)
    dev = np.array([np.linalg.norm(n_ref[tied] - n, axis=1).min() for tied, n in zip(faces, n_test)])
    E_n = np.sqrt((a_test * dev**2).sum() / a_test.sum())
    return E_v, E_n, dist, dev, sum(len(t) > 1 for t in faces)


def noisy_copy(mesh, scale, seed=0):
    rng = np.random.default_rng(seed)
    return mesh.with_vertices(mesh.V + rng.normal(scale=scale, size=mesh.V.shape))


def random_rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


# -- analytic cases ----------------------------------------------------------------------------
def test_identical_meshes_give_zero():
    m = models.get("cad-part")
    values = Reference(m).metrics(m)
    assert values["E_v"] < 1e-12 * m.bbox_diagonal
    assert values["E_n"] == 0.0


def test_sphere_offset_radially_gives_exact_distance():
    sphere = models.icosphere(3)
    delta = 0.01
    ref = Reference(sphere)
    # every vertex lies on the unit sphere, which contains the polygon mesh: the closest point
    # of M to (1 + delta) P is P itself, at distance delta
    moved = sphere.with_vertices((1 + delta) * sphere.V)
    assert ref.E_v(moved) == pytest.approx(delta, rel=1e-9)
    np.testing.assert_allclose(ref.vertex_distances(moved), delta, rtol=1e-9)


def test_sphere_offset_along_vertex_normals_gives_delta():
    sphere = models.icosphere(4)
    n = np.zeros_like(sphere.V)
    cross = np.cross(sphere.V[sphere.F[:, 1]] - sphere.V[sphere.F[:, 0]],
                     sphere.V[sphere.F[:, 2]] - sphere.V[sphere.F[:, 0]])
    for k in range(3):
        np.add.at(n, sphere.F[:, k], cross)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    delta = 0.02
    E_v = Reference(sphere).E_v(sphere.with_vertices(sphere.V + delta * n))
    assert E_v == pytest.approx(delta, rel=0.01)


def test_rigid_motion_of_both_meshes_leaves_metrics_unchanged():
    ref_mesh = models.get("blob")
    test_mesh = noisy_copy(ref_mesh, 0.2 * ref_mesh.mean_edge_length)
    before = Reference(ref_mesh).metrics(test_mesh)
    R, t = random_rotation(3), np.array([5.0, -2.0, 11.0])
    after = Reference(ref_mesh.with_vertices(ref_mesh.V @ R.T + t)).metrics(
        test_mesh.with_vertices(test_mesh.V @ R.T + t)
    )
    assert before["E_v"] > 0.01 * ref_mesh.mean_edge_length and before["E_n"] > 0.01
    assert after["E_v"] == pytest.approx(before["E_v"], abs=1e-9)
    assert after["E_n"] == pytest.approx(before["E_n"], abs=1e-9)


def test_scaling_both_meshes():
    ref_mesh = models.get("cad-part")
    test_mesh = noisy_copy(ref_mesh, 0.3 * ref_mesh.mean_edge_length)
    before = Reference(ref_mesh).metrics(test_mesh)
    after = error_metrics(ref_mesh.with_vertices(1000 * ref_mesh.V),
                          test_mesh.with_vertices(1000 * test_mesh.V))
    assert after["E_n"] == pytest.approx(before["E_n"], rel=1e-9)
    assert after["E_v"] == pytest.approx(1000 * before["E_v"], rel=1e-9)


@pytest.mark.parametrize("direction", ["fine-test", "fine-reference"])
def test_retriangulated_copy_of_cad_part(direction):
    coarse = models.get("cad-part")
    fine = Mesh(*_midpoint_subdivide(coarse.V, coarse.F))
    ref, test = (coarse, fine) if direction == "fine-test" else (fine, coarse)
    values = error_metrics(ref, test)
    assert test.n_vertices != ref.n_vertices
    assert values["E_v"] < 1e-12 * coarse.bbox_diagonal
    assert values["E_n"] < 1e-12


def test_flat_grids_with_unrelated_triangulations():
    ref, test = grid_mesh(7, 5, jitter=0.3, seed=1), grid_mesh(19, 23, jitter=0.2, seed=2)
    values = error_metrics(ref, (test.V, test.F))
    assert values["E_v"] < 1e-14 and values["E_n"] < 1e-14
    # lifting the test grid by h gives E_v = h and keeps E_n at zero
    lifted = test.with_vertices(test.V + [0.0, 0.0, 0.125])
    values = error_metrics(ref, lifted)
    assert values["E_v"] == pytest.approx(0.125, rel=1e-12) and values["E_n"] < 1e-14


def test_flipped_orientation_gives_maximal_normal_error():
    m = models.icosphere(2)
    values = error_metrics(m, Mesh(m.V, m.F[:, ::-1]))
    assert values["E_n"] == pytest.approx(2.0, rel=1e-12)  # |n - (-n)| = 2 everywhere


# -- agreement with brute force -----------------------------------------------------------
def _small_random_meshes(seed):
    rng = np.random.default_rng(seed)
    ref = models.icosphere(1)
    ref = ref.with_vertices(ref.V * rng.uniform(0.7, 1.3, (len(ref.V), 1)))
    # test mesh: different connectivity; vertices placed so that the closest feature of M is
    # a vertex (pushed out along a spiky vertex), an edge (pushed out from an edge midpoint)
    # or a face interior (pushed out from a face point)
    base = models.icosphere(2)
    V = base.V * rng.uniform(0.6, 1.4, (len(base.V), 1))
    return ref, Mesh(V, base.F)


def _feature_points(ref, rng):
    n, _ = unit_normals(ref.V, ref.F)
    tri = ref.V[ref.F[:8]]
    P_vertex = ref.V[:8] * 1.4  # outward from a vertex of a star-shaped mesh, far out
    P_edge = 0.5 * (tri[:, 0] + tri[:, 1]) * 1.05
    bary = rng.dirichlet([5, 5, 5], size=8)
    P_face = np.einsum("ij,ijk->ik", bary, tri) + 0.01 * n[:8]
    return np.vstack([P_vertex, P_edge, P_face, rng.uniform(-1.5, 1.5, (20, 3))])


@pytest.mark.parametrize("seed", [0, 1])
def test_distances_agree_with_brute_force_on_every_feature(seed):
    rng = np.random.default_rng(seed + 100)
    ref, _ = _small_random_meshes(seed)
    P = _feature_points(ref, rng)
    dist, _, feature = brute_force_closest(P, ref.V, ref.F)
    assert {"vertex", "edge", "face"} <= set(feature), feature
    # the points as vertices of a test "mesh" (a fan over them, area irrelevant here)
    F = np.stack([np.zeros(len(P) - 2, int), np.arange(1, len(P) - 1), np.arange(2, len(P))], 1)
    got = Reference(ref).vertex_distances((P, F))
    np.testing.assert_allclose(got, dist, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_metrics_and_fields_agree_with_brute_force(seed):
    ref, test = _small_random_meshes(seed)
    E_v, E_n, dist, dev, n_tied = brute_force_metrics(ref, test)
    _, _, feature = brute_force_closest(test.V, ref.V, ref.F)
    assert len(set(feature)) >= 2  # the closest points are not all of one kind
    assert n_tied > 0  # some centroids are closest to an edge: the tie rule is exercised
    r = Reference(ref)
    values = r.metrics(test)
    assert values["E_v"] == pytest.approx(E_v, rel=1e-10)
    assert values["E_n"] == pytest.approx(E_n, rel=1e-10)
    assert r.E_v(test) == values["E_v"] and r.E_n(test) == values["E_n"]
    np.testing.assert_allclose(r.vertex_distances(test), dist, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(r.face_normal_deviations(test), dev, rtol=1e-10, atol=1e-13)


def test_reference_is_reused_and_picklable():
    ref_mesh = models.get("blob")
    r = Reference(ref_mesh)
    tests = [noisy_copy(ref_mesh, s * ref_mesh.mean_edge_length, seed=s) for s in (1, 2, 3)]
    first = [r.metrics(t) for t in tests]
    assert first[0]["E_v"] < first[1]["E_v"] < first[2]["E_v"]
    assert [r.metrics(t) for t in tests] == first  # evaluation does not change the reference
    clone = pickle.loads(pickle.dumps(r))
    assert [clone.metrics(t) for t in tests] == first


def test_degenerate_reference_faces_are_ignored():
    m = models.icosphere(2)
    # an extra zero-area face along an existing edge changes nothing
    F = np.vstack([m.F, [[m.F[0, 0], m.F[0, 1], len(m.V)]]])
    V = np.vstack([m.V, 0.5 * (m.V[m.F[0, 0]] + m.V[m.F[0, 1]])])
    test = noisy_copy(m, 0.01, seed=4)
    assert error_metrics((V, F), test) == pytest.approx(error_metrics(m, test), rel=1e-12)


def test_compiled_kernels_agree_with_their_numpy_versions():
    from meshsmooth import metrics as mm

    m = models.get("blob")
    V = np.vstack([m.V, m.V[:1]])  # a duplicate vertex gives a zero-area face
    F = np.vstack([m.F, [[0, len(m.V), 1]]])
    fast, slow = mm._face_geometry(V, F), mm._face_geometry_numpy(V, F)
    for a, b in zip(fast, slow):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)
    assert not fast[0][-1].any() and fast[1][-1] == 0.0
    # closest points of random points, many of them on edges and vertices of the blob
    ref = Reference(m)
    P = np.random.default_rng(0).normal(scale=0.8, size=(3000, 3))
    _, face, closest = ref._query(P)
    on = mm._on_feature_numpy(closest, ref._V, ref._F, face)
    assert on.any(axis=1).sum() > 100 and (on.sum(axis=1) == 2).sum() > 10
    # ties: the kernel picks the faces the numpy version picks, for normals that favour one
    # face of the feature, for equal scores (the first of equals in the vertex faces) and
    # for NaN scores (a NaN only where every score is one)
    vf = ref._topology.vertex_faces
    rng = np.random.default_rng(1)
    n_random = rng.normal(size=(len(P), 3))
    n_random /= np.linalg.norm(n_random, axis=1)[:, None]
    n_nan = n_random.copy()
    n_nan[::7] = np.nan
    flat = np.tile([0.0, 0.0, 1.0], (len(ref._F), 1))  # every face scores the same
    for normals, n_test in ((ref._normals, n_random), (flat, n_random), (ref._normals, n_nan)):
        args = (closest, ref._V, ref._F, face, vf, normals, n_test)
        got = mm._best_of_ties(*args)
        assert np.array_equal(got, mm._best_of_ties_numpy(*args))
        assert (got != face).sum() > 20  # ties that moved to another face
    # the normal deviations, summed as (d0^2 + d2^2) + d1^2 (numpy's einsum on x86)
    area = np.where(rng.random(len(P)) < 0.1, 0.0, 1.0)
    d = ref._normals[face] - n_random
    want = (d[:, 0] * d[:, 0] + d[:, 2] * d[:, 2]) + d[:, 1] * d[:, 1]
    want[area == 0.0] = 0.0
    assert np.array_equal(mm._normal_deviations(ref._normals, face, n_random, area), want)
    # E_v's corner sums: numpy's, bit for bit
    d2 = rng.random(len(V))
    assert np.array_equal(mm._corner_sums(d2, F), d2[F[:, 0]] + d2[F[:, 1]] + d2[F[:, 2]])


# -- the shared pairs ----------------------------------------------------------------------
# Published with four significant digits, computed with the closest face of the spatial index
# (ties="first"); the test checks those four digits.
PAIRS = {"Fandisk0.3": (0.03325, 0.5519), "Block0.4": (0.2868, 0.6368)}


@pytest.mark.shared
@pytest.mark.parametrize("pair", sorted(PAIRS))
def test_shared_pairs_match_published_values(shared_mesh, pair):
    original = shared_mesh(f"pairs/{pair}/original.obj")
    noisy = shared_mesh(f"pairs/{pair}/noisy.obj")
    values = Reference(original, ties="first").metrics(noisy)
    E_v, E_n = PAIRS[pair]
    assert f"{values['E_v']:.4g}" == f"{E_v:.4g}"
    assert f"{values['E_n']:.4g}" == f"{E_n:.4g}"
    assert values["E_v"] == pytest.approx(E_v, rel=2e-4)
    assert values["E_n"] == pytest.approx(E_n, rel=1e-4)
    # the default rule takes the smallest deviation among equally close faces: never larger,
    # and here within 0.15 % (0.1-0.2 % of the centroids are closest to an edge of M)
    best = Reference(original).metrics(noisy)
    assert best["E_v"] == values["E_v"]
    assert values["E_n"] * (1 - 1.5e-3) < best["E_n"] <= values["E_n"]


@pytest.mark.shared
def test_default_tie_rule_is_invariant_on_a_sharp_pair(shared_mesh):
    original = shared_mesh("pairs/Fandisk0.3/original.obj")
    noisy = shared_mesh("pairs/Fandisk0.3/noisy.obj")
    before = Reference(original).metrics(noisy)
    R, t = random_rotation(8), np.array([0.3, 7.0, -1.0])
    perm = np.random.default_rng(0).permutation(original.n_faces)
    moved = Mesh(original.V @ R.T + t, original.F[perm])  # moved and faces reordered
    after = Reference(moved).metrics(noisy.with_vertices(noisy.V @ R.T + t))
    assert after["E_v"] == pytest.approx(before["E_v"], abs=1e-9)
    assert after["E_n"] == pytest.approx(before["E_n"], abs=1e-9)


# -- bad input -----------------------------------------------------------------------------
def test_test_mesh_with_nan_is_rejected():
    m = models.icosphere(1)
    V = np.array(m.V)
    V[5, 1] = np.nan
    with pytest.raises(MeshValidationError, match=r"test mesh: vertex 5 has a non-finite"):
        Reference(m).metrics((V, m.F))


def test_empty_meshes_are_rejected():
    m = models.icosphere(1)
    with pytest.raises(MeshValidationError, match="test mesh: mesh has no vertices"):
        Reference(m).E_v((np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(MeshValidationError, match="test mesh: mesh has no faces"):
        Reference(m).E_n((m.V, np.zeros((0, 3), int)))
    with pytest.raises(MeshValidationError, match="reference mesh: mesh has no vertices"):
        Reference((np.zeros((0, 3)), np.zeros((0, 3), int)))


def test_reference_with_only_degenerate_faces_is_rejected():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]])
    with pytest.raises(MeshValidationError, match=r"reference mesh: all 2 faces are degenerate"):
        Reference((V, [[0, 1, 2], [1, 2, 3]]))


def test_test_mesh_with_zero_area_is_rejected():
    m = models.icosphere(1)
    collapsed = m.with_vertices(np.zeros_like(m.V))
    ref = Reference(m)
    for method in (ref.E_v, ref.E_n, ref.metrics, ref.face_normal_deviations):
        with pytest.raises(MeshValidationError, match="test mesh has zero total area"):
            method(collapsed)


def test_wrong_argument_types_are_rejected():
    with pytest.raises(MeshsmoothError, match="unknown ties rule 'nearest'"):
        Reference(models.icosphere(1), ties="nearest")
    with pytest.raises(MeshValidationError, match="reference mesh must be a Mesh, a "):
        Reference(42)
    with pytest.raises(MeshValidationError, match="test mesh must be a Mesh, a "):
        Reference(models.icosphere(1)).metrics("sphere")


def test_overflowing_coordinates_are_rejected():
    m = models.icosphere(1)
    with pytest.raises(MeshValidationError, match="overflows"):
        Reference(m).metrics(m.with_vertices(1e200 * m.V))


# -- command line --------------------------------------------------------------------------
def _cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "meshsmooth", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=cwd, timeout=120)


@pytest.mark.shared
def test_cli_metrics_json_equals_api(shared_meshes, shared_mesh):
    ref, test = "pairs/Fandisk0.3/original.obj", "pairs/Fandisk0.3/noisy.obj"
    proc = _cli("metrics", shared_meshes / ref, shared_meshes / test, "--json")
    assert proc.returncode == 0, proc.stderr
    api = error_metrics(shared_mesh(ref), shared_mesh(test))
    assert json.loads(proc.stdout) == api
    text = _cli("metrics", shared_meshes / ref, shared_meshes / test)
    assert text.stdout.split() == ["E_v", f"{api['E_v']:.6g}", "E_n", f"{api['E_n']:.6g}"]
    assert f"{api['E_v']:.4g}" == "0.03325"  # the value published with the pair
    first = _cli("metrics", shared_meshes / ref, shared_meshes / test, "--json", "--ties", "first")
    assert json.loads(first.stdout)["E_n"] == Reference(shared_mesh(ref), ties="first").E_n(
        shared_mesh(test))


def test_cli_metrics_bad_input_is_one_line(tmp_path):
    proc = _cli("metrics", "sphere", tmp_path / "missing.obj")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "missing.obj" in proc.stderr


def test_tracker_normals_are_those_of_unit_face_normals_bit_for_bit():
    # run_curve hands them to NormalChange instead of computing them a second time
    from meshsmooth import add_noise
    from meshsmooth.geometry import unit_face_normals

    m = models.get("cad-part")
    track = Reference(m).tracker()
    for seed in range(3):
        V = add_noise(m, sigma=0.4, seed=seed).V * (1.0 + seed)
        V[m.F[5, 1]] = V[m.F[5, 0]]  # a zero-area face: a zero normal in both
        track.metrics(m.with_vertices(V))
        assert np.array_equal(track.normals, unit_face_normals(V, m.F)[0])
        assert not track.normals[5].any()
