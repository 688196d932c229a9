"""Solving a sequence of SPD systems with a reused factorization
(``meshsmooth.numerics.pcg``): the preconditioned conjugate gradient solves agree with
SuperLU to round-off, an exact preconditioner converges at once, the factor is reused, and a
repeated sequence gives the same bits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from meshsmooth.numerics import pcg
from meshsmooth.numerics.sparse import SingularSystemError, factor

from conftest import grid_mesh


def laplacian(n_side: int = 15) -> sp.csr_matrix:
    """The uniform graph Laplacian (positive semidefinite) of a triangulated grid."""
    g = grid_mesh(n_side, n_side, jitter=0.2, seed=1)
    E = g.topology.edges
    n = g.n_vertices
    W = sp.csr_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    W = W + W.T
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def sequence(n_systems: int):
    """``I + beta_k L`` with beta growing by sqrt(2) per system, as in L0's schedule."""
    L = laplacian()
    eye = sp.identity(L.shape[0], format="csr")
    return [(eye + 0.1 * math.sqrt(2) ** k * L).tocsr() for k in range(n_systems)]


def test_exact_preconditioner_converges_in_one_iteration():
    A = sequence(3)[2]
    b = np.random.default_rng(0).normal(size=(A.shape[0], 3))
    lu = splu(A.tocsc())
    x, it, ok = pcg.pcg(A, b, np.zeros_like(b), lu.solve,
                        scale=float(abs(A).sum(axis=1).max()))
    assert ok and it <= 2
    np.testing.assert_allclose(x, lu.solve(b), rtol=0, atol=1e-12 * np.abs(x).max())


def test_sequence_agrees_with_direct_solves_and_reuses_the_factor():
    rng = np.random.default_rng(1)
    systems = sequence(10)
    solver = pcg.FactorReuse()
    x = np.zeros((systems[0].shape[0], 3))
    for A in systems:
        b = x + rng.normal(size=x.shape)        # each right-hand side from the last result
        x = solver.solve(A, b, x)
        want = splu(A.tocsc()).solve(b)
        residual = np.abs(A @ x - b).max()
        assert residual <= 1e-12 * (abs(A).sum(axis=1).max() * np.abs(x).max()
                                    + np.abs(b).max())
        np.testing.assert_allclose(x, want, rtol=0, atol=1e-10 * np.abs(want).max())
    assert solver.iterations[0] == 0                     # the first system is factored
    assert 1 <= solver.factorizations < len(systems) // 2
    assert len(solver.iterations) == len(systems)
    assert all(0 < it <= pcg.MAX_ITERATIONS for it in solver.iterations if it)


def test_a_repeated_sequence_gives_the_same_bits():
    systems = sequence(6)
    rhs = np.random.default_rng(2).normal(size=(systems[0].shape[0], 3))
    runs = []
    for _ in range(2):
        solver = pcg.FactorReuse()
        x = np.zeros_like(rhs)
        out = []
        for A in systems:
            x = solver.solve(A, rhs + x, x)
            out.append(x)
        runs.append(out)
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_a_slow_solve_refactors_the_next_system():
    """A preconditioner far from the system (beta 1000 times larger) makes CG slow: past
    ``REFACTOR_AFTER`` iterations, or at ``MAX_ITERATIONS``, the system is factored."""
    systems = sequence(21)
    b = np.random.default_rng(3).normal(size=(systems[0].shape[0], 3))
    solver = pcg.FactorReuse(max_iterations=5, refactor_after=2)
    solver.solve(systems[0], b, np.zeros_like(b))
    x = solver.solve(systems[20], b, np.zeros_like(b))
    assert solver.factorizations == 2 and solver.iterations == [0, 0]
    np.testing.assert_allclose(x, factor(systems[20].tocsc())(b), rtol=1e-10)


def test_singular_system_is_reported():
    A = sp.csr_matrix((4, 4))
    with pytest.raises(SingularSystemError):
        pcg.FactorReuse().solve(A, np.ones((4, 3)), np.zeros((4, 3)))


def test_native_output_off_the_main_thread_captures_standard_output_only(capfd):
    import os
    import threading

    from meshsmooth.numerics.sparse import native_output

    said = {}

    def job():
        with native_output() as captured:
            os.write(1, b"thread out\n")
            os.write(2, b"thread err\n")
        said["thread"] = captured[0]

    worker = threading.Thread(target=job)
    worker.start()
    worker.join()
    with native_output() as captured:
        os.write(1, b"main out\n")
        os.write(2, b"main err\n")
    out, err = capfd.readouterr()
    # a thread's capture leaves the main thread's standard error (progress, errors) alone
    assert said["thread"] == "thread out\n" and "thread err" in err and "thread" not in out
    assert captured[0] == "main out\nmain err\n" and "main" not in out + err


@pytest.mark.parametrize("A", [sp.csc_matrix((4, 4)), sp.csc_matrix(np.diag([1.0, 0.0, 2.0])),
                               sp.csc_matrix(np.diag([1.0, -1.0]))], ids=["empty", "zero", "neg"])
def test_a_matrix_with_a_diagonal_entry_not_positive_never_reaches_cholmod(A, monkeypatch):
    # CHOLMOD (through cholespy) corrupts the heap when it fails on a matrix without entries:
    # the glibc abort came tests later ("corrupted double-linked list"); such a matrix is not
    # positive definite, so it goes to LU without being factored
    cholespy = pytest.importorskip("cholespy")
    from meshsmooth.numerics.sparse import cholesky

    calls = []

    def record(*args, **kwargs):
        calls.append(args[0])
        raise RuntimeError("recorded")

    monkeypatch.setattr(cholespy, "CholeskySolverD", record)
    assert cholesky(A) is None and calls == []
    n = A.shape[0]
    assert cholesky(sp.csc_matrix(3.0 * sp.identity(n))) is None and calls == [n]  # reached
