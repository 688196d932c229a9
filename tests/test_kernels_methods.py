"""The smoothing methods run on the kernels; each agrees with its scipy.sparse reference
(``Smoother.reference_step``) to a relative difference of 1e-12, iteration after iteration,
on shared meshes and on meshes with boundaries, degenerate faces and unreferenced vertices."""

from __future__ import annotations

import numpy as np
import pytest

import meshsmooth
from conftest import grid_mesh
from test_kernels import bumpy, defective_mesh, rel_diff

RTOL = 1e-12
EXPLICIT = [(m, w) for m in ("laplacian", "taubin", "bilaplacian")
            for w in ("uniform", "inverse-distance", "cotangent")]


def reference_iterates(sm, V, n):
    out = []
    X = np.array(V)
    for _ in range(n):
        Y = sm.reference_step(X)
        Y[sm.fixed] = X[sm.fixed]
        out.append(Y)
        X = Y
    return out


def assert_matches(sm, V, n=3, rtol=RTOL):
    got = list(sm.iterate(V, n))
    want = reference_iterates(sm, V, n)
    for t, (a, b) in enumerate(zip(got, want), 1):
        assert np.isfinite(a).all()
        assert rel_diff(a, b) <= rtol, (sm.name, sm.weights, t, rel_diff(a, b))
        assert np.array_equal(a[sm.fixed], np.asarray(V)[sm.fixed])
    single = sm.step(V)
    assert np.array_equal(single, got[0])


@pytest.mark.parametrize(("method", "weights"), EXPLICIT)
@pytest.mark.parametrize("freeze", [False, True])
def test_explicit_methods_small_meshes(method, weights, freeze):
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, method, weights=weights, freeze_weights=freeze)
        assert_matches(sm, bumpy(mesh, seed=2))


@pytest.mark.shared
@pytest.mark.parametrize(("method", "weights"), EXPLICIT)
def test_explicit_methods_shared_meshes(shared_mesh, method, weights):
    for name in ("fandisk.obj", "stanford-bunny.obj"):
        mesh = shared_mesh(name)
        sm = meshsmooth.smoother(mesh, method, weights=weights)
        assert_matches(sm, bumpy(mesh, seed=3), n=2)


def solver_rtol(sm, V) -> float:
    """1e-12, or more where the system is so ill-conditioned that two backward-stable direct
    solvers (Cholesky and LU) can only agree to about ``cond * eps``."""
    from meshsmooth.methods.mcf import mcf_operators, mcf_system

    P = sm.mesh.V if sm.params["freeze_operator"] else V
    K, M = mcf_operators(P, sm.mesh.F, mass=sm.params["mass"])
    cond = np.linalg.cond(mcf_system(K, M, sm.time_step, sm.free).toarray())
    return max(RTOL, 10 * cond * np.finfo(float).eps)


@pytest.mark.parametrize("mass", ["voronoi", "barycentric"])
@pytest.mark.parametrize("freeze", [False, True])
def test_mcf_small_meshes(mass, freeze):
    # frozen on the defective mesh: its exactly degenerate faces get floored masses and a
    # condition number of about 3e7
    for mesh in (grid_mesh(8, 9, jitter=0.3, seed=1), defective_mesh()):
        sm = meshsmooth.smoother(mesh, "mcf", mass=mass, freeze_operator=freeze)
        V = bumpy(mesh, seed=4)
        assert_matches(sm, V, n=2, rtol=solver_rtol(sm, V))


def test_mcf_preserve_volume_on_a_closed_mesh():
    mesh = meshsmooth.models.icosphere(2)
    sm = meshsmooth.smoother(mesh, "mcf", preserve_volume=True, dt=2.0)
    assert_matches(sm, bumpy(mesh, seed=5), n=2)


@pytest.mark.shared
def test_mcf_shared_mesh(shared_mesh):
    mesh = shared_mesh("stanford-bunny.obj")
    sm = meshsmooth.smoother(mesh, "mcf")
    assert_matches(sm, bumpy(mesh, seed=6), n=2)


def test_unstable_step_raises_with_the_vertex():
    mesh = grid_mesh(6, 6, jitter=0.2, seed=7)
    sm = meshsmooth.smoother(mesh, "laplacian", lam=1e308)
    with pytest.raises(meshsmooth.methods.SmoothingError, match=r"vertex \d+ became non-finite"):
        list(sm.iterate(bumpy(mesh, seed=8), 3))
