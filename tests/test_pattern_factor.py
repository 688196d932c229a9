"""The factorization of a sequence of systems of one sparsity pattern
(meshsmooth.numerics.sparse.PatternFactor): SuperLU's solutions to round-off, one symbolic
analysis per pattern, and the fallbacks where LDL^T does not apply."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from meshsmooth import add_noise, models, smoother
from meshsmooth.numerics import sparse

qdldl = pytest.importorskip("qdldl")
_SOLVER = qdldl.Solver


def _mcf_systems(steps=4, seed=0):
    """The matrices and right-hand sides of implicit MCF along a run on a noisy sphere."""
    noisy = add_noise(models.icosphere(3), sigma=0.3, seed=seed)
    sm = smoother(noisy, "mcf", dt=2.0)
    X = sm._topo.to_internal(noisy.V)
    out = []
    for _ in range(steps):
        sm._system.assemble(X, sm.time_step)
        A, b = sm._system.matrix(), sm._system.rhs.copy()
        out.append((A, b))
        X = spsolve(A.tocsc(), b)
    return out


def _assert_solves(A, x, b):
    """A backward-stable solution: residual at round-off of ||A|| |x| + |b|."""
    scale = abs(A).sum(axis=1).max()
    residual = np.abs(A @ x - b).max()
    assert residual <= 1e-12 * (scale * np.abs(x).max() + np.abs(b).max())


class _Recorder:
    """qdldl.Solver, counting its analyses and numeric refactorizations."""

    made, updated = [], []

    def __init__(self, A, upper=False):
        _Recorder.made.append(A.shape[0])
        self._s = _SOLVER(A, upper=upper)

    def update(self, A, upper=False):
        _Recorder.updated.append(A.shape[0])
        self._s.update(A, upper=upper)

    def solve(self, b):
        return self._s.solve(b)


@pytest.fixture
def recorder(monkeypatch):
    _Recorder.made, _Recorder.updated = [], []
    monkeypatch.setattr(qdldl, "Solver", _Recorder)
    return _Recorder


def test_solutions_of_a_flow_match_superlu_with_one_analysis(recorder, monkeypatch):
    factor = sparse.PatternFactor()
    systems = _mcf_systems()
    fallbacks = []
    monkeypatch.setattr(sparse, "fast_factor", lambda A: fallbacks.append(A))
    for A, b in systems:
        x = factor(A)(b)
        _assert_solves(A, x, b)
        want = spsolve(A.tocsc(), b)
        np.testing.assert_allclose(x, want, rtol=0, atol=1e-10 * np.abs(want).max())
    n = systems[0][0].shape[0]
    assert recorder.made == [n] and recorder.updated == [n] * (len(systems) - 1)
    assert fallbacks == []  # every solution LDL^T's own


def test_a_refactorization_that_meets_a_zero_pivot_falls_back():
    # qdldl's update keeps the previous factors without a word: the residual test catches it
    factor = sparse.PatternFactor()
    factor(sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 2.0]])))
    M = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-300]])  # same pattern, positive diagonal
    b = np.array([1.0, 3.0])
    with pytest.raises(sparse.SingularSystemError):
        factor(sp.csr_matrix(M))(b)
    A = sp.csr_matrix(np.array([[1.0, 1.0], [1.0, 3.0]]))  # after it, a regular one
    np.testing.assert_allclose(factor(A)(b), [0.0, 1.0], atol=1e-15)


def test_a_new_pattern_is_analysed_again(recorder):
    factor = sparse.PatternFactor()
    (A, b), = _mcf_systems(1)
    factor(A)(b)
    B = (A + sp.eye(A.shape[0], k=5) + sp.eye(A.shape[0], k=-5)).tocsr()  # more entries
    _assert_solves(B, factor(B)(b), b)
    assert len(recorder.made) == 2 and recorder.updated == []


def test_a_solve_is_stale_after_the_next_factorization():
    factor = sparse.PatternFactor()
    (A, b), (A2, b2) = _mcf_systems(2)
    first = factor(A)
    x = first(b)
    factor(A2)
    with pytest.raises(RuntimeError, match="overwritten"):
        first(b)
    _assert_solves(A, x, b)


def test_one_right_hand_side_and_several():
    factor = sparse.PatternFactor()
    (A, b), = _mcf_systems(1)
    solve = factor(A)
    np.testing.assert_allclose(solve(b[:, 1]), solve(b)[:, 1], rtol=0, atol=0)


def test_large_systems_go_to_cholmod(monkeypatch, recorder):
    monkeypatch.setattr(sparse, "LDL_BELOW", 10)
    (A, b), = _mcf_systems(1)
    x = sparse.PatternFactor()(A)(b)
    assert recorder.made == []
    np.testing.assert_array_equal(x, sparse.fast_factor(A)(b))


def test_without_qdldl_the_factorization_is_fast_factors(monkeypatch):
    monkeypatch.setitem(sys.modules, "qdldl", None)  # import fails
    (A, b), = _mcf_systems(1)
    np.testing.assert_array_equal(sparse.PatternFactor()(A)(b), sparse.fast_factor(A)(b))


@pytest.mark.parametrize("M, singular", [
    (np.array([[1.0, 1.0], [1.0, 1.0]]), True),     # singular: no factorization solves it
    (np.array([[1.0, 2.0], [2.0, 1.0]]), False),    # indefinite but regular
    (np.array([[0.0, 1.0], [1.0, 3.0]]), False),    # a zero on the diagonal
])
def test_systems_ldlt_cannot_take(M, singular):
    A = sp.csr_matrix(M)
    b = np.array([1.0, 2.0])
    factor = sparse.PatternFactor()
    if singular:
        with pytest.raises(sparse.SingularSystemError):
            factor(A)(b)
    else:
        np.testing.assert_allclose(factor(A)(b), np.linalg.solve(M, b), rtol=1e-14)


def test_mcf_runs_on_the_pattern_factor_as_on_superlu():
    # the kernel path (LDL^T) against the scipy reference step (SuperLU), along a run
    noisy = add_noise(models.icosphere(3), sigma=0.3, seed=2)
    sm = smoother(noisy, "mcf", dt=2.0)
    V = W = noisy.V
    for _ in range(5):
        V, W = sm.step(V), sm.reference_step(W)
        np.testing.assert_allclose(V, W, rtol=0, atol=1e-12)
