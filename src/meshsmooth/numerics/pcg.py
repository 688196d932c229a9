"""A sequence of related sparse SPD systems: the Cholesky factor of one system preconditions
the conjugate gradient solves of the next ones, and is refactored when they slow down.

The systems ``A_k x = b_k`` of an alternating minimisation (L0 denoising's ``I + alpha R^T R
+ beta D^T D`` with ``beta`` growing by a constant factor per step) change a little from step
to step. With ``P`` the factored ``A_j`` of an earlier step, the eigenvalues of ``P^-1 A_k``
stay in a narrow band (about ``[1, beta_k / beta_j]`` when only ``beta`` changes), so the
preconditioned conjugate gradient method reaches round-off in a few iterations, each one
triangular solve with the factor (the expensive symbolic and numeric factorization is
reused). Every solve is accepted with the test of the direct solves
(:func:`meshsmooth.numerics.sparse.accepted`, :data:`RESIDUAL_TOL`); where it is not met
within :data:`MAX_ITERATIONS`, the system is factored and solved directly, and that factor
preconditions the next systems.

The three columns of a right-hand side (x, y, z) run in lockstep, each with its own step
lengths; every operation is deterministic, so that a sequence of solves gives the same bits
whenever it is repeated.

References
----------
Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, Alg. 9.1
(preconditioned conjugate gradient).
"""

from __future__ import annotations

import numpy as np

from .sparse import SingularSystemError, accepted, cholesky, factor
from .tolerances import RESIDUAL_TOL

__all__ = ["MAX_ITERATIONS", "REFACTOR_AFTER", "pcg", "FactorReuse"]

#: conjugate gradient iterations of one solve before falling back on a new factorization
MAX_ITERATIONS = 40
#: a solve that needed more iterations than this refactors at the next system (one
#: factorization costs about as much as 40 to 60 preconditioned iterations at 35k unknowns)
REFACTOR_AFTER = 12


def _converged(residual, x, b, scale: float) -> np.ndarray:
    """(k,) bool: the columns that pass :func:`~meshsmooth.numerics.sparse.accepted`."""
    r = np.abs(residual).max(axis=0)
    return r <= RESIDUAL_TOL * (scale * np.abs(x).max(axis=0) + np.abs(b).max(axis=0))


def pcg(A, b: np.ndarray, x0: np.ndarray, precondition, *, scale: float,
        max_iterations: int = MAX_ITERATIONS) -> tuple[np.ndarray, int, bool]:
    """Preconditioned conjugate gradient on the columns of ``b``, in lockstep.

    Parameters
    ----------
    A : (n, n) scipy.sparse matrix
        Symmetric positive definite.
    b, x0 : (n, k) float arrays
        Right-hand sides and the starting guess.
    precondition : callable
        ``z = precondition(r)`` for (n, k) arrays, an SPD approximation of ``A^-1``.
    scale : float
        ``||A||_inf`` (the acceptance test's scale).
    max_iterations : int

    Returns
    -------
    x : (n, k) float array
    iterations : int
    ok : bool
        Whether every column passed the acceptance test (on the true residual).
    """
    x = np.array(x0, dtype=np.float64)
    r = b - A @ x
    done = _converged(r, x, b, scale)
    if done.all():
        return x, 0, True
    z = precondition(r)
    p = z.copy()
    rz = np.einsum("ij,ij->j", r, z)
    for it in range(1, max_iterations + 1):
        q = A @ p
        pq = np.einsum("ij,ij->j", p, q)
        alpha = np.divide(rz, pq, out=np.zeros_like(rz), where=(pq > 0) & ~done)
        x += alpha * p
        r -= alpha * q
        done = _converged(r, x, b, scale)
        if done.all():
            r_true = b - A @ x  # the recurrence drifts: decide on the true residual
            if _converged(r_true, x, b, scale).all():
                return x, it, True
            r = r_true
            done[:] = False
        z = precondition(r)
        rz_new = np.einsum("ij,ij->j", r, z)
        beta = np.divide(rz_new, rz, out=np.zeros_like(rz), where=rz > 0)
        p = z + beta * p
        rz = rz_new
    return x, max_iterations, bool(_converged(b - A @ x, x, b, scale).all())


class FactorReuse:
    """Solves a sequence of SPD systems of one size, reusing a factorization (module notes).

    Attributes
    ----------
    factorizations : int
        Systems factored so far.
    iterations : list of int
        Preconditioned iterations of each solve (0 for a direct solve).
    """

    def __init__(self, *, max_iterations: int = MAX_ITERATIONS,
                 refactor_after: int = REFACTOR_AFTER):
        self.max_iterations = int(max_iterations)
        self.refactor_after = int(refactor_after)
        self.factorizations = 0
        self.iterations: list[int] = []
        self._precondition = None

    def solve(self, A, b: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """``x`` with ``A x = b`` (accepted at round-off), from the guess ``x0``.

        Parameters
        ----------
        A : (n, n) scipy.sparse matrix
            Symmetric positive definite.
        b, x0 : (n, 3) float arrays

        Raises
        ------
        SingularSystemError
            When ``A`` is singular.
        """
        b = np.ascontiguousarray(b, dtype=np.float64)
        scale = float(abs(A).sum(axis=1).max())
        if self._precondition is not None:
            x, it, ok = pcg(A, b, x0, self._precondition, scale=scale,
                            max_iterations=self.max_iterations)
            if ok:
                self.iterations.append(it)
                if it > self.refactor_after:
                    self._precondition = None
                return x
        self.factorizations += 1
        self.iterations.append(0)
        chol = cholesky(A)
        if chol is not None:
            x = chol(b)
            if accepted(A, x, b, scale):
                self._precondition = chol
                return x
        lu = factor(A.tocsc())  # checked, partially pivoted where needed
        self._precondition = lu
        x = lu(b)
        if not np.isfinite(x).all():
            raise SingularSystemError("the factorization gives non-finite values")
        return x
