"""Agreement with peer libraries: trimesh and PyMeshLab (Taubin), libigl (implicit MCF).

Conventions matched:

* ``trimesh.smoothing.filter_taubin(mesh, lamb, nu, iterations)`` alternates a ``lamb`` step
  (even passes) and a ``-nu`` step (odd passes) of the uniform umbrella operator built from
  ``mesh.edges``, with no boundary handling and no volume constraint: N of our iterations
  are 2N of its passes with ``nu = -mu``; compared on a closed mesh (no boundary).
* PyMeshLab's ``apply_coord_taubin_smoothing(lambda_, mu, stepsmoothnum)`` runs
  ``stepsmoothnum`` (lambda step, mu step) pairs with mu negative as ours, the uniform
  operator, Jacobi updates. It keeps double coordinates but takes lambda and mu as float32,
  so it agrees to ~1e-9 with our double parameters and to round-off with float32-rounded
  ones. On a boundary it smooths boundary vertices along the boundary instead of fixing them;
  hence again a closed mesh.
* libigl: the reference implicit step is assembled from ``igl.cotmatrix`` and
  ``igl.massmatrix(..., MASSMATRIX_TYPE_VORONOI)`` and solved with ``spsolve``.

Open3D's wheel cannot be imported with pip alone here (it needs a system library), so it is
not compared.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as sla

import meshsmooth

from conftest import grid_mesh

LAM, MU = 0.6307, -0.6732
N = 10


@pytest.fixture(scope="module")
def cow(shared_mesh):
    mesh = shared_mesh("cow.obj")
    assert len(mesh.topology.boundary_edges) == 0
    return mesh


def test_taubin_matches_trimesh(cow):
    trimesh = pytest.importorskip("trimesh")
    import trimesh.smoothing

    tm = trimesh.Trimesh(cow.V.copy(), cow.F.copy(), process=False)
    trimesh.smoothing.filter_taubin(tm, lamb=LAM, nu=-MU, iterations=2 * N)
    ours = meshsmooth.smooth(cow.V, cow.F, method="taubin", iterations=N, lam=LAM, mu=MU)
    assert np.abs(np.asarray(tm.vertices) - ours).max() <= 1e-12 * cow.bbox_diagonal
    assert np.abs(ours - cow.V).max() > 1e-3 * cow.bbox_diagonal


def pymeshlab_taubin(mesh, lam, mu, steps):
    pymeshlab = pytest.importorskip("pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.V, face_matrix=mesh.F))
    ms.apply_coord_taubin_smoothing(lambda_=lam, mu=mu, stepsmoothnum=steps)
    out = ms.current_mesh().vertex_matrix()
    assert out.shape == mesh.V.shape  # no vertex merged or reordered
    return out


def test_taubin_matches_pymeshlab(cow):
    theirs = pymeshlab_taubin(cow, LAM, MU, N)
    ours = meshsmooth.smooth(cow.V, cow.F, method="taubin", iterations=N, lam=LAM, mu=MU)
    assert np.abs(theirs - ours).max() <= 1e-6 * cow.bbox_diagonal
    # with lambda and mu rounded to float32, as PyMeshLab takes them, to round-off
    lam32, mu32 = float(np.float32(LAM)), float(np.float32(MU))
    ours32 = meshsmooth.smooth(cow.V, cow.F, method="taubin", iterations=N, lam=lam32, mu=mu32)
    assert np.abs(theirs - ours32).max() <= 1e-12 * cow.bbox_diagonal


def igl_reference_step(V, F, dt, fixed):
    igl = pytest.importorskip("igl")
    L = igl.cotmatrix(V, F).tocsr()
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI).tocsr()
    A = (M - dt * L).tocsr()
    free = ~fixed
    out = V.copy()
    rhs = (M @ V)[free] - A[free][:, fixed] @ V[fixed]
    out[free] = sla.spsolve(A[free][:, free].tocsc(), rhs)
    return out


@pytest.mark.parametrize("dt", [0.125, 2.0])
def test_mcf_step_matches_libigl_closed(cow, dt):
    sm = meshsmooth.smoother(cow, "mcf", dt=dt)
    ref = igl_reference_step(cow.V, cow.F, dt * cow.mean_edge_length**2,
                             np.zeros(len(cow.V), bool))
    got = sm.step(cow.V)
    assert np.abs(got - ref).max() <= 1e-8 * cow.bbox_diagonal
    assert np.abs(got - cow.V).max() > 1e-4 * cow.bbox_diagonal


def test_mcf_step_matches_libigl_with_fixed_boundary():
    grid = grid_mesh(30, 30, jitter=0.3)
    x, y = grid.V[:, 0], grid.V[:, 1]
    V = grid.V + np.stack([0 * x, 0 * x, 0.2 * np.sin(5 * x) * np.cos(4 * y)], axis=1)
    V[:, 2] += np.random.default_rng(0).normal(0, 0.01, len(V))
    mesh = meshsmooth.Mesh(V, grid.F)
    boundary = mesh.topology.boundary_vertices
    ref = igl_reference_step(mesh.V, mesh.F, 0.5 * mesh.mean_edge_length**2, boundary)
    got = meshsmooth.smoother(mesh, "mcf", dt=0.5).step(mesh.V)
    np.testing.assert_array_equal(got[boundary], mesh.V[boundary])
    assert np.abs(got - ref).max() <= 1e-8 * mesh.bbox_diagonal
    assert np.abs(got - mesh.V).max() > 1e-3 * mesh.bbox_diagonal
