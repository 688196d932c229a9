"""The implicit mean-curvature-flow system of :mod:`meshsmooth.kernels.implicit` against a
scipy.sparse assembly of ``M - dt K`` (``igl.cotmatrix``/``massmatrix`` conventions) and a
SuperLU solve, on shared meshes and on meshes with boundaries and degenerate faces."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from conftest import grid_mesh
from meshsmooth.operators import cotangent_stiffness, mass_matrix

pytest.importorskip("numba")
from meshsmooth.kernels.connectivity import CompactTopology  # noqa: E402
from meshsmooth.kernels.implicit import ImplicitSystem  # noqa: E402
from test_kernels import bumpy, defective_mesh, rel_diff  # noqa: E402

RTOL = 1e-12


def reference_system(V, F, free, dt, kind):
    """``A x = rhs`` of one implicit step, fixed vertices as identity rows (scipy)."""
    K = cotangent_stiffness(V, F, len(V))
    M = mass_matrix(V, F, kind, len(V)).diagonal()
    positive = M[M > 0]
    M = np.maximum(M, 1e-10 * (positive.mean() if len(positive) else 1.0))
    Df = sp.diags(free.astype(float))
    A = (Df @ (sp.diags(M) - dt * K) @ Df + sp.diags((~free).astype(float))).tocsc()
    Vb = np.where(free[:, None], 0.0, V)
    rhs = np.where(free[:, None], M[:, None] * V + dt * (K @ Vb), V)
    return A, rhs


def check(mesh, V, fixed, dt, kind, reorder):
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=reorder)
    system = ImplicitSystem(topo, mass=kind)
    system.assemble(topo.to_internal(V), dt)
    free = topo.movable[topo.rank].astype(bool)
    A, rhs = reference_system(V, mesh.F, free, dt, kind)
    o = topo.order
    A_ref = A.tocsr()[o][:, o]
    assert abs(system.matrix() - A_ref).max() <= RTOL * abs(A_ref).max()
    assert rel_diff(system.rhs, rhs[o]) <= RTOL
    x_ref = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                 options={"SymmetricMode": True}).solve(rhs)
    x = topo.to_external(system.solve())
    assert rel_diff(x, x_ref) <= RTOL
    held = ~free
    assert np.array_equal(x[held], V[held])  # identity rows, decoupled from the others
    return system


@pytest.mark.parametrize("kind", ["voronoi", "barycentric"])
@pytest.mark.parametrize("reorder", [None, "rcm"])
def test_small_meshes_match_reference(kind, reorder):
    for mesh in (grid_mesh(9, 8, jitter=0.35, seed=2), defective_mesh()):
        V = bumpy(mesh, seed=1)
        fixed = mesh.topology.boundary_vertices.copy()
        fixed[::13] = True
        check(mesh, V, fixed, 2.0 * mesh.mean_edge_length**2, kind, reorder)


@pytest.mark.shared
@pytest.mark.parametrize("name", ["fandisk.obj", "stanford-bunny.obj", "spot.obj"])
def test_shared_meshes_match_reference(shared_mesh, name):
    mesh = shared_mesh(name)
    V = bumpy(mesh, seed=4)
    check(mesh, V, mesh.topology.boundary_vertices, mesh.mean_edge_length**2, "voronoi", "rcm")


def test_no_fixed_vertex_and_a_constant_field():
    # without fixed vertices the rows of K sum to zero: a translation of all positions by the
    # same vector moves the solution by that vector (to rounding)
    mesh = grid_mesh(7, 7, jitter=0.3, seed=3)
    V = bumpy(mesh, seed=5)
    topo = CompactTopology(mesh.topology)
    system = ImplicitSystem(topo)
    system.assemble(topo.to_internal(V), mesh.mean_edge_length**2)
    x = system.solve()
    system.assemble(topo.to_internal(V + [3.0, -2.0, 1.0]), mesh.mean_edge_length**2)
    np.testing.assert_allclose(system.solve(), x + [3.0, -2.0, 1.0], atol=1e-12)


def test_without_cholespy_cholesky_returns_none(monkeypatch):
    import builtins

    from meshsmooth.kernels.implicit import cholesky

    real_import = builtins.__import__

    def no_cholespy(name, *args, **kwargs):
        if name == "cholespy":
            raise ImportError("no cholespy")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_cholespy)
    assert cholesky(sp.identity(3, format="csr")) is None


def test_unknown_mass_kind_raises():
    mesh = grid_mesh(3, 3)
    with pytest.raises(ValueError, match="unknown mass matrix kind 'lumped'"):
        ImplicitSystem(CompactTopology(mesh.topology), mass="lumped")
