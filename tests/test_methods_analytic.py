"""Analytic and qualitative properties of the smoothing methods.

Transfer functions on eigenvectors of the averaging Laplacian, the shrinking of spheres
(with the continuous rate ``r(t)^2 = r0^2 - 4t`` of mean curvature flow), Taubin's volume
preservation, and the fixed points, gradient and denoising power of the normal mean filter.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import meshsmooth
from meshsmooth import Mesh
from meshsmooth.geometry import enclosed_volume, face_areas, unit_face_normals
from meshsmooth.methods import normal_filter as nf
from meshsmooth.operators import averaging_laplacian

from conftest import grid_mesh


def dense_spectrum(mesh, weights="uniform"):
    """Eigenvalues -k and eigenvectors of the averaging Laplacian of a closed mesh."""
    L = averaging_laplacian(mesh.V, mesh.topology, weights).toarray()
    ev, U = scipy.linalg.eig(L)
    assert np.abs(ev.imag).max() < 1e-9  # similar to a symmetric matrix: real spectrum
    return -ev.real, U.real


@pytest.fixture(scope="module")
def small_sphere():
    return meshsmooth.models.icosphere(2)


@pytest.fixture(scope="module")
def small_sphere_spectrum(small_sphere):
    return dense_spectrum(small_sphere)


@pytest.fixture(scope="module")
def sphere():
    return meshsmooth.models.icosphere(4)


# -- explicit filters: transfer functions -------------------------------------------------
@pytest.mark.parametrize("method", ["laplacian", "taubin", "bilaplacian"])
def test_transfer_function_on_eigenvectors(small_sphere, small_sphere_spectrum, method):
    k, U = small_sphere_spectrum
    sm = meshsmooth.smoother(small_sphere, method)
    lam = sm.params["lam"]
    expected = {
        "laplacian": lambda k: 1 - lam * k,
        "taubin": lambda k: (1 - lam * k) * (1 - sm.params["mu"] * k),
        "bilaplacian": lambda k: 1 - lam * k**2,
    }[method]
    for idx in [np.argmax(k), np.argsort(k)[len(k) // 2], np.argsort(k)[1]]:
        u = U[:, idx]
        V = np.outer(u, [1.0, 0.5, -2.0])
        np.testing.assert_allclose(sm.step(V), expected(k[idx]) * V, atol=1e-12)


def test_bilaplacian_default_step_is_stable(small_sphere):
    """|1 - lam k^2| <= 1 over the whole spectrum, for k <= 2 (non-negative weights)."""
    lam = meshsmooth.smoother(small_sphere, "bilaplacian").params["lam"]
    assert lam <= 2 / 2.0**2
    for weights in ("uniform", "inverse-distance"):
        k, _ = dense_spectrum(small_sphere, weights)
        assert k.max() <= 2 + 1e-12
        assert np.abs(1 - lam * k**2).max() <= 1


def test_bilaplacian_default_stable_on_shared_meshes(shared_mesh):
    """The largest k of every weighting on real meshes stays under 2 sqrt 2 (= stable at 1/4)."""
    from scipy.sparse.linalg import eigs

    lam = meshsmooth.smoother(meshsmooth.models.icosphere(1), "bilaplacian").params["lam"]
    for name in ("cow.obj", "pairs/Fandisk0.3/noisy.obj"):
        mesh = shared_mesh(name)
        for weights in ("uniform", "inverse-distance", "cotangent"):
            L = averaging_laplacian(mesh.V, mesh.topology, weights)
            k_max = np.abs(eigs(L, k=1, which="LM", return_eigenvectors=False, tol=1e-6)).max()
            assert lam * k_max**2 < 2, (name, weights, k_max)


# -- shrinking and volume -------------------------------------------------------------------
def radii(V):
    return np.linalg.norm(V, axis=1)


@pytest.mark.parametrize("method", ["laplacian", "mcf"])
def test_flow_shrinks_a_sphere(sphere, method):
    r_prev = radii(sphere.V).mean()
    for V in meshsmooth.smoother(sphere, method).iterate(sphere.V, 5):
        r = radii(V)
        assert r.mean() < r_prev
        assert r.std() < 1e-2 * r.mean()  # stays round
        r_prev = r.mean()


def test_mcf_follows_the_continuous_rate():
    """Under dx/dt = Δx a sphere obeys r(t)^2 = r0^2 - 4t. Backward Euler follows it with an
    error of first order in the step: halving dt halves the deviation."""
    sphere = meshsmooth.models.icosphere(3)
    r0_sq = (radii(sphere.V) ** 2).mean()
    errors = []
    for dt_rel, steps in ((0.1, 60), (0.05, 120)):
        sm = meshsmooth.smoother(sphere, "mcf", dt=dt_rel)
        assert sm.time_step == pytest.approx(dt_rel * sphere.mean_edge_length**2)
        t = steps * sm.time_step
        assert 0.5 < 4 * t / r0_sq < 0.6  # half of the sphere's lifetime r0^2 / 4
        r_sq = (radii(sm.run(sphere.V, steps)) ** 2).mean()
        errors.append((r0_sq - r_sq) / (4 * t) - 1)
    assert abs(errors[1]) < 0.01
    assert 1.6 < errors[0] / errors[1] < 2.4


def test_mcf_preserve_volume_keeps_volume(sphere):
    noisy = Mesh(sphere.V * (1 + 0.05 * np.random.default_rng(0).random((len(sphere.V), 1))),
                 sphere.F)
    vol0 = enclosed_volume(noisy.V, noisy.F)
    for V in meshsmooth.smoother(noisy, "mcf", preserve_volume=True, dt=1.0).iterate(noisy.V, 3):
        assert enclosed_volume(V, noisy.F) == pytest.approx(vol0, rel=1e-12)
    plain = meshsmooth.smooth(noisy, method="mcf", dt=1.0, iterations=3)
    assert enclosed_volume(plain.V, noisy.F) < 0.97 * vol0


def test_taubin_preserves_volume_much_better_than_laplacian(sphere):
    vol0 = enclosed_volume(sphere.V, sphere.F)
    change = {}
    for method, params in (("taubin", {}), ("laplacian", {"lam": 0.5})):
        V = meshsmooth.smooth(sphere.V, sphere.F, method=method, iterations=100, **params)
        change[method] = abs(enclosed_volume(V, sphere.F) - vol0)
    assert change["laplacian"] > 0.05 * vol0
    assert change["taubin"] < change["laplacian"] / 5


# -- normal mean filter ---------------------------------------------------------------------
def test_mean_face_normals_match_the_definition():
    mesh = grid_mesh(4, 3, jitter=0.3)
    V = mesh.V.copy()
    V[:, 2] = np.random.default_rng(3).normal(0, 0.1, len(V))
    F = mesh.F
    n, a = unit_face_normals(V, F)
    got = nf.mean_face_normals(V, F, nf.face_ring_matrix(mesh.topology))
    for t in range(len(F)):
        ring = [s for s in range(len(F)) if set(F[s]) & set(F[t])]  # shares an edge or vertex
        m = (a[ring, None] * n[ring]).sum(axis=0)
        np.testing.assert_allclose(got[t], m / np.linalg.norm(m), atol=1e-14)


def random_bumpy_mesh(seed=0):
    mesh = grid_mesh(5, 5, jitter=0.3, seed=seed)
    V = mesh.V.copy()
    V[:, 2] = np.random.default_rng(seed).normal(0, 0.05, len(V))
    return V, mesh.F


def test_fit_energy_is_area_weighted_normal_misfit():
    V, F = random_bumpy_mesh()
    rng = np.random.default_rng(1)
    m = rng.normal(size=(len(F), 3)) + [0, 0, 3]
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    n, a = unit_face_normals(V, F)
    expected = (a * ((n - m) ** 2).sum(axis=1)).sum()
    assert nf.fit_energy(V, F, m) == pytest.approx(expected, rel=1e-12)


def test_fit_gradient_matches_finite_differences():
    V, F = random_bumpy_mesh(2)
    rng = np.random.default_rng(2)
    m = rng.normal(size=(len(F), 3)) + [0, 0, 2]
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    G = nf.fit_gradient(V, m, nf.EdgeOperators(F, len(V)))
    eps = 1e-6
    for i in rng.choice(len(V), 8, replace=False):
        for c in range(3):
            Vp, Vm = V.copy(), V.copy()
            Vp[i, c] += eps
            Vm[i, c] -= eps
            fd = (nf.fit_energy(Vp, F, m) - nf.fit_energy(Vm, F, m)) / (2 * eps)
            assert G[i, c] == pytest.approx(fd, abs=1e-7)


def test_line_minimum_finds_the_minimum_along_the_line():
    V, F = random_bumpy_mesh(4)
    ring = nf.face_ring_matrix(Mesh(V, F).topology)
    m = nf.mean_face_normals(V, F, ring)
    ops = nf.EdgeOperators(F, len(V))
    D = -nf.fit_gradient(V, m, ops)
    t_max = 10.0 / np.abs(D).max()
    t = nf.line_minimum(V, m, D, ops, t_max)
    assert 0 < t < t_max
    grid = np.linspace(0, 2 * t, 201)
    energies = [nf.fit_energy(V + s * D, F, m) for s in grid]
    assert nf.fit_energy(V + t * D, F, m) <= min(energies) + 1e-12


@pytest.mark.parametrize("fix_boundary", [True, False])
def test_normal_mean_leaves_a_planar_mesh_fixed(fix_boundary):
    mesh = grid_mesh(10, 10, jitter=0.4)
    # tilt the plane so that no coordinate is trivially zero
    R = scipy.linalg.expm(np.array([[0, -0.3, 0.5], [0.3, 0, -0.2], [-0.5, 0.2, 0]]))
    mesh = Mesh(mesh.V @ R.T + [1.0, -2.0, 0.5], mesh.F)
    V = meshsmooth.smooth(mesh, method="normal-mean", iterations=5, fix_boundary=fix_boundary)
    assert np.abs(V.V - mesh.V).max() <= 1e-9 * mesh.mean_edge_length


def subdivided_cube(n: int) -> Mesh:
    """The surface of [-1, 1]^3 with each side an n x n grid of squares split in two."""
    g = np.linspace(-1, 1, n + 1)
    pts, faces = [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            base = len(pts)
            for i in range(n + 1):
                for j in range(n + 1):
                    p = [0.0, 0.0, 0.0]
                    p[axis], p[u], p[v] = sign, g[i], g[j]
                    pts.append(p)
            for i in range(n):
                for j in range(n):
                    a, b = base + i * (n + 1) + j, base + (i + 1) * (n + 1) + j
                    faces += [[a, b, b + 1], [a, b + 1, a + 1]]
    P, F = np.array(pts), np.array(faces)
    _, first, inverse = np.unique(np.round(P * n).astype(int), axis=0, return_index=True,
                                  return_inverse=True)
    V, F = P[first], inverse.ravel()[F]
    normals, _ = unit_face_normals(V, F)
    inward = (normals * V[F].mean(axis=1)).sum(axis=1) < 0
    F[inward] = F[inward][:, ::-1]
    return Mesh(V, F)


def test_normal_mean_denoises_the_flat_sides_of_a_cube():
    cube = subdivided_cube(16)
    h = cube.mean_edge_length
    noisy = Mesh(cube.V + np.random.default_rng(0).normal(0, 0.2 * h, cube.V.shape), cube.F)
    # faces more than two rings away from the cube's edges
    on_edge = (np.abs(cube.V) > 1 - 1e-9).sum(axis=1) >= 2
    ring = nf.face_ring_matrix(cube.topology)
    near = on_edge[cube.F].any(axis=1)
    for _ in range(2):
        near = (ring @ near.astype(float)) > 0
    far = ~near
    assert far.sum() > 1000
    exact, _ = unit_face_normals(cube.V, cube.F)

    def mean_angle(V):
        n, _ = unit_face_normals(V, cube.F)
        return np.degrees(np.arccos(np.clip((n * exact).sum(axis=1), -1, 1)))[far].mean()

    assert mean_angle(noisy.V) > 20
    V = meshsmooth.smooth(noisy, method="normal-mean", iterations=10).V
    assert mean_angle(V) < 2.0
    assert face_areas(V, cube.F).min() > 0
