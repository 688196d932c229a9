"""Frozen weights: the coefficients of ``L`` computed once per adjacency entry equal the
scipy.sparse reference operator (``averaging_laplacian``) entry by entry, and a pass with them
equals ``L(P) Y`` to round-off, in both numberings, with fixed, unreferenced and
fallback rows."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from conftest import grid_mesh
from meshsmooth import Mesh
from meshsmooth.operators import averaging_laplacian
from test_kernels import RTOL, bumpy, defective_mesh, fixed_mask, rel_diff

pytest.importorskip("numba")
from meshsmooth.kernels import averaging as av  # noqa: E402
from meshsmooth.kernels.connectivity import CompactTopology  # noqa: E402
from meshsmooth.kernels.frozen import FrozenWeights, frozen_pass  # noqa: E402

FROZEN = ["inverse-distance", "cotangent"]


def coefficient_matrix(topo: CompactTopology, frozen: FrozenWeights) -> sp.csr_matrix:
    """The coefficients as an (n, n) matrix in the original numbering."""
    n = topo.n_vertices
    rows = np.repeat(np.arange(n), np.diff(topo.indptr.astype(np.int64)))
    C = sp.csr_matrix((frozen.coeff, (topo.order[rows], topo.order[topo.indices])),
                      shape=(n, n))
    return C


@pytest.mark.parametrize("weights", FROZEN)
@pytest.mark.parametrize("reorder", [None, "rcm-degree"])
@pytest.mark.parametrize("which", ["grid", "defective"])
def test_coefficients_are_the_reference_operator_off_its_diagonal(weights, reorder, which):
    mesh = grid_mesh(9, 7, jitter=0.35, seed=1) if which == "grid" else defective_mesh()
    fixed = fixed_mask(mesh)
    P = bumpy(mesh, seed=5)
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder=reorder)
    frozen = FrozenWeights(topo, weights, topo.to_internal(P))
    L = averaging_laplacian(P, mesh.topology, weights, fixed=fixed)
    off = (L - sp.diags(L.diagonal())).toarray()
    C = coefficient_matrix(topo, frozen).toarray()
    np.testing.assert_allclose(C, off, rtol=1e-13, atol=1e-13 * np.abs(off).max())
    active = np.zeros(mesh.n_vertices, dtype=bool)
    active[topo.order] = frozen.active > 0
    np.testing.assert_array_equal(active, L.diagonal() == -1)  # zero rows: not active
    # rows of L + I sum to one on active rows
    np.testing.assert_allclose(C[active].sum(axis=1), 1.0, rtol=1e-13)


@pytest.mark.parametrize("weights", FROZEN)
def test_a_frozen_pass_is_the_reference_operator_at_the_frozen_positions(weights):
    mesh = defective_mesh()
    fixed = fixed_mask(mesh)
    P, Y = bumpy(mesh, seed=6), bumpy(mesh, seed=7)
    topo = CompactTopology(mesh.topology, fixed=fixed, reorder="rcm")
    frozen = FrozenWeights(topo, weights, topo.to_internal(P))
    X = topo.to_internal(Y)
    L = averaging_laplacian(P, mesh.topology, weights, fixed=fixed)
    step = topo.to_external(frozen_pass(X, topo, frozen, 0.6, base=X))
    apply = topo.to_external(frozen_pass(X, topo, frozen, 1.0))
    assert rel_diff(step, Y + 0.6 * (L @ Y)) <= RTOL
    assert rel_diff(apply, L @ Y) <= RTOL
    # the on-the-fly pass at the same positions: equal to round-off
    fly = topo.to_external(av.laplacian_pass(X, topo, weights, 1.0, P=topo.to_internal(P)))
    assert rel_diff(apply, fly) <= RTOL
    # laplacian_pass hands frozen coefficients to the frozen pass
    assert np.array_equal(av.laplacian_pass(X, topo, weights, 1.0, P=frozen),
                          frozen_pass(X, topo, frozen, 1.0))


def test_cotangent_fallback_row_is_uniform_when_frozen():
    # the collinear triangle of test_kernels.test_cotangent_fallback_row_is_uniform: rows 0
    # and 1 have a negative cotangent sum and fall back to 1/3 per neighbour
    V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, -0.5, 0.0]])
    mesh = Mesh(V, np.array([[0, 1, 2], [1, 0, 3]]))
    topo = CompactTopology(mesh.topology, reorder=None)
    C = coefficient_matrix(topo, FrozenWeights(topo, "cotangent", V)).toarray()
    np.testing.assert_allclose(C[0], [0, 1 / 3, 1 / 3, 1 / 3], rtol=1e-15)
    np.testing.assert_allclose(C[1], [1 / 3, 0, 1 / 3, 1 / 3], rtol=1e-15)


def test_uniform_weights_are_not_frozen():
    mesh = grid_mesh(4, 4)
    topo = CompactTopology(mesh.topology, reorder=None)
    with pytest.raises(ValueError, match="inverse-distance or cotangent"):
        FrozenWeights(topo, "uniform", mesh.V)


@pytest.mark.parametrize("degree", [0, 1, 5, 6, 7, 9])
def test_weighted_sum_is_the_loops_whatever_the_degree(degree):
    """Rows of six take an unrolled path: it must give the plain loop's sum bit for bit,
    the loop compiled with the kernels' options (fused multiply-adds allowed), and agree with
    numpy's dot product to rounding."""
    import numba

    from meshsmooth.kernels.frozen import _weighted_sum

    @numba.njit(fastmath={"contract"}, error_model="numpy")
    def loop(indices, coeff, a, b, Y):
        s0 = s1 = s2 = 0.0
        for k in range(a, b):
            c = coeff[k]
            j = indices[k]
            s0 += c * Y[j, 0]
            s1 += c * Y[j, 1]
            s2 += c * Y[j, 2]
        return s0, s1, s2

    rng = np.random.default_rng(degree)
    indices = rng.choice(50, size=degree + 4, replace=False).astype(np.uint32)
    for _ in range(200):  # many draws: a different fusion would show in some of them
        Y = rng.standard_normal((50, 3)) * 10.0 ** rng.integers(-8, 8, size=(50, 1))
        coeff = rng.random(degree + 4)
        a, b = np.uint32(2), np.uint32(2 + degree)
        got = _weighted_sum(indices, coeff, a, b, Y)
        assert got == loop(indices, coeff, a, b, Y)
        want = coeff[a:b] @ Y[indices[a:b]] if degree else np.zeros(3)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("weights", FROZEN)
def test_a_frozen_pass_is_a_plain_loop_bit_for_bit(weights):
    """The pass (blocks, unrolled rows of six) gives what one plain loop over the rows gives,
    compiled with the kernels' options (fused multiply-adds allowed), with and without a
    base, on a mesh whose rows are mostly of six neighbours."""
    import numba

    @numba.njit(fastmath={"contract"}, error_model="numpy")
    def plain(indptr, indices, coeff, active, Y, lam, base, use_base, out):
        for r in range(len(indptr) - 1):
            if active[r]:
                s0 = s1 = s2 = 0.0
                for k in range(indptr[r], indptr[r + 1]):
                    c = coeff[k]
                    j = indices[k]
                    s0 += c * Y[j, 0]
                    s1 += c * Y[j, 1]
                    s2 += c * Y[j, 2]
                d0, d1, d2 = lam * (s0 - Y[r, 0]), lam * (s1 - Y[r, 1]), lam * (s2 - Y[r, 2])
                if use_base:
                    d0, d1, d2 = base[r, 0] + d0, base[r, 1] + d1, base[r, 2] + d2
                out[r, 0], out[r, 1], out[r, 2] = d0, d1, d2
            elif use_base:
                for c in range(3):
                    out[r, c] = base[r, c]
            else:
                for c in range(3):
                    out[r, c] = 0.0

    mesh = grid_mesh(40, 30, jitter=0.3, seed=4)
    topo = CompactTopology(mesh.topology, fixed=fixed_mask(mesh), reorder="bfs")
    assert np.mean(np.diff(topo.indptr.astype(np.int64)) == 6) > 0.8
    frozen = FrozenWeights(topo, weights, topo.to_internal(bumpy(mesh, seed=2)))
    Y, B = topo.to_internal(bumpy(mesh, seed=3)), topo.to_internal(bumpy(mesh, seed=4))
    for base in (None, Y, B):
        want = np.empty_like(Y)
        plain(topo.indptr, topo.indices, frozen.coeff, frozen.active, Y, 0.6,
              Y if base is None else base, base is not None, want)
        assert np.array_equal(frozen_pass(Y, topo, frozen, 0.6, base=base), want)
