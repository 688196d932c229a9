"""Checked sparse direct solves: sparse Cholesky (CHOLMOD via cholespy) with SuperLU as the
fallback, each solution accepted only at round-off-level residual; and, for a sequence of
systems of one sparsity pattern (implicit MCF, one system per step), an LDL^T factorization
(qdldl) that keeps its symbolic analysis from one system to the next.

``A = M - dt K`` of implicit mean curvature flow is symmetric positive definite for a mesh
without degenerate faces; a degenerate mesh can make it indefinite, where Cholesky fails or
leaves a large residual, and the pivoted LU factorization takes over.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import contextlib
import os
import sys
import tempfile
import threading

import numpy as np

from .tolerances import RESIDUAL_TOL

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["SingularSystemError", "native_output", "cholesky", "factor", "fast_factor",
           "accepted", "PatternFactor", "LDL_BELOW"]


class SingularSystemError(ArithmeticError):
    """A sparse system that no factorization can solve (raised as the caller's error)."""


def accepted(A, x, rhs, scale: float) -> bool:
    """Whether ``x`` solves ``A x = rhs`` to round-off: finite, and ``max |A x - rhs| <=
    RESIDUAL_TOL (scale max|x| + max|rhs|)`` with ``scale = ||A||_inf``."""
    if not np.isfinite(x).all():
        return False
    residual = np.abs(A @ x - rhs).max()
    return residual <= RESIDUAL_TOL * (scale * np.abs(x).max() + np.abs(rhs).max())


#: One capture at a time: the file descriptors are the process's, not a thread's.
_CAPTURE_LOCK = threading.Lock()


@contextlib.contextmanager
def native_output():
    """Capture what compiled code writes to the file descriptors 1 and 2 meanwhile.

    CHOLMOD prints its warnings (``CHOLMOD warning: not positive definite. file: ...``) with
    C ``printf`` on the process's standard output, past Python's ``sys.stdout``: they would
    end up in the middle of a command's output. Yields a one-item list that holds the
    captured text after the block.

    The descriptors belong to the whole process: off the main thread (a job run in the
    calling process by :class:`~meshsmooth.study.driver_pool.DriverPool`) only descriptor 1
    is captured, so that what the main thread reports on standard error meanwhile (progress,
    warnings, an interruption) still shows; one capture runs at a time.
    """
    said = [""]
    fds = (1, 2) if threading.current_thread() is threading.main_thread() else (1,)
    with _CAPTURE_LOCK:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(AttributeError, ValueError, OSError):
                stream.flush()
        saved = []
        with tempfile.TemporaryFile() as sink:
            try:
                for fd in fds:
                    try:
                        saved.append((fd, os.dup(fd)))
                    except OSError:
                        continue
                    os.dup2(sink.fileno(), fd)
                yield said
            finally:
                for fd, copy in saved:
                    os.dup2(copy, fd)
                    os.close(copy)
                sink.seek(0)
                said[0] = sink.read().decode("utf-8", errors="replace")


def cholesky(A):
    """``solve(rhs)`` by the sparse Cholesky factorization (CHOLMOD, via cholespy) of a
    symmetric positive definite matrix; None without cholespy or when it fails.

    Parameters
    ----------
    A : (n, n) scipy.sparse matrix
        Symmetric; only its lower triangle is read.

    Returns
    -------
    callable or None
        ``solve(rhs)`` for (n,) or (n, k) right-hand sides, returning a new array; None as
        well, without calling CHOLMOD, when a diagonal entry is not positive (the matrix is
        not positive definite).
    """
    import scipy.sparse as sp

    try:
        import cholespy
    except ImportError:
        return None

    n = A.shape[0]
    diagonal = A.diagonal()
    if n == 0 or not (diagonal > 0).all():
        # not positive definite; and CHOLMOD, through cholespy, corrupts the heap when it
        # fails on a matrix without entries (glibc then aborts the process later)
        return None
    lower = sp.tril(A, format="csc")
    lower.sort_indices()
    try:
        with native_output() as said:
            solver = cholespy.CholeskySolverD(n, lower.indptr.astype(np.int32),
                                              lower.indices.astype(np.int32),
                                              np.ascontiguousarray(lower.data, dtype=np.float64),
                                              cholespy.MatrixType.CSC)
    except (RuntimeError, ValueError):
        return None
    if "not positive definite" in said[0]:
        return None  # CHOLMOD factored a leading block only; the caller falls back on LU

    def solve(rhs):
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        out = np.zeros_like(b)
        solver.solve(b, out)
        return out

    return solve


def factor(A: sp.csc_matrix):
    """``solve(rhs)`` for ``A x = rhs`` by a sparse LU factorization.

    SuperLU runs in its symmetric mode (minimum-degree ordering of ``A + A^T``, diagonal
    pivots: about five times faster than with partial pivoting); a solve that is not
    :func:`accepted` is redone with a partially pivoted factorization.

    Raises
    ------
    SingularSystemError
        When ``A`` is singular.
    """
    from scipy.sparse.linalg import splu  # here: importing it costs the explicit methods time

    pivoted = []

    def general():
        if not pivoted:
            try:
                pivoted.append(splu(A, permc_spec="COLAMD"))
            except RuntimeError as exc:
                raise SingularSystemError(str(exc)) from None
        return pivoted[0]

    try:
        symmetric = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                         options={"SymmetricMode": True})
    except RuntimeError:
        return lambda rhs: general().solve(rhs)
    return _checked(A, symmetric.solve, lambda: general().solve)


def fast_factor(A: sp.spmatrix):
    """``solve(rhs)`` for ``A x = rhs`` by :func:`cholesky`, falling back on :func:`factor`
    where Cholesky is not available, fails, or leaves a solution that is not
    :func:`accepted`.

    Raises
    ------
    SingularSystemError
        When ``A`` is singular.
    """
    chol = cholesky(A)
    if chol is None:
        return factor(A.tocsc())
    return _checked(A, chol, lambda: factor(A.tocsc()))


def _checked(A, first, make_fallback):
    """``solve(rhs)``: ``first(rhs)`` where it is :func:`accepted`, else the solution of the
    factorization ``make_fallback()`` builds on the first rejection and keeps."""
    scale = abs(A).sum(axis=1).max()
    fallback = []

    def solve(rhs):
        x = first(rhs)
        if accepted(A, x, rhs, scale):
            return x
        if not fallback:
            fallback.append(make_fallback())
        return fallback[0](rhs)

    return solve


#: A :class:`PatternFactor` factors systems with fewer unknowns than this by qdldl's LDL^T
#: (AMD ordering and elimination tree kept while the pattern stays), larger ones by
#: :func:`fast_factor` (CHOLMOD's supernodal factorization is faster there). Implicit MCF
#: systems, a numeric factorization and three solves against CHOLMOD's whole factorization
#: and solves: 642 unknowns 0.67 against 1.97 ms, 2,982 2.9 against 14.5 ms, 35,947 93
#: against 230 ms, 139,122 3.16 s against 1.58 s.
LDL_BELOW = 50_000


class PatternFactor:
    """``factor(A) -> solve(rhs)`` for a sequence of symmetric positive definite systems
    that keep one sparsity pattern (the matrix of implicit MCF at every step).

    Below :data:`LDL_BELOW` unknowns a system is factored by qdldl's LDL^T, whose ordering
    and symbolic factorization are computed once for the pattern and reused while the
    pattern (``indptr`` and ``indices`` of the CSC matrix) stays the same; only the numeric
    factorization is redone. Every solution is :func:`accepted` or recomputed by
    :func:`fast_factor`, as is every system whose first factorization qdldl refuses (a zero
    pivot), a larger one, or any system when qdldl is not installed. (qdldl's numeric
    refactorization reports no zero pivot: it keeps the previous factors, whose solutions
    the residual test then rejects.)

    A ``solve`` is valid until the next call of the factory (it shares the factorization,
    which the next call overwrites): a stale one raises ``RuntimeError``.

    Raises
    ------
    SingularSystemError
        From a solve, when ``A`` is singular (through :func:`fast_factor`).
    """

    def __init__(self):
        self._solver = None
        self._pattern = None
        self._calls = 0

    def __call__(self, A):
        self._calls += 1
        n = A.shape[0]
        if n >= LDL_BELOW:
            return fast_factor(A)
        try:
            import qdldl
        except ImportError:
            return fast_factor(A)
        A = A.tocsc()
        if n == 0 or not (A.diagonal() > 0).all():
            return fast_factor(A)  # not positive definite
        try:
            if self._pattern is not None and self._pattern.matches(A):
                self._solver.update(self._upper(A), upper=True)
            else:
                self._pattern = _Pattern(A)
                self._solver = qdldl.Solver(self._upper(A), upper=True)
        except (RuntimeError, ValueError):  # a zero pivot (first factorization only)
            self._solver, self._pattern = None, None
            return fast_factor(A)
        solver, call = self._solver, self._calls

        def ldl(b):
            return (solver.solve(b) if b.ndim == 1 else
                    np.column_stack([solver.solve(np.ascontiguousarray(b[:, j]))
                                     for j in range(b.shape[1])]))

        checked = _checked(A, ldl, lambda: fast_factor(A))

        def solve(rhs):
            if call != self._calls:
                raise RuntimeError("PatternFactor: this solve was overwritten by a later "
                                   "factorization")
            return checked(np.asarray(rhs, dtype=np.float64))

        return solve

    def _upper(self, A):
        """The upper triangle of ``A`` (CSC, the pattern's), from the pattern's mask."""
        import scipy.sparse as sp

        p = self._pattern
        return sp.csc_matrix((A.data[p.upper], p.upper_indices, p.upper_indptr), shape=A.shape)


class _Pattern:
    """A CSC pattern and the entries of its upper triangle (row <= column)."""

    def __init__(self, A):
        self.indptr, self.indices = A.indptr.copy(), A.indices.copy()
        counts = np.diff(self.indptr)
        column = np.repeat(np.arange(A.shape[1]), counts)
        self.upper = np.flatnonzero(self.indices <= column)
        self.upper_indices = self.indices[self.upper]
        self.upper_indptr = np.zeros(A.shape[1] + 1, dtype=self.indptr.dtype)
        np.cumsum(np.bincount(column[self.upper], minlength=A.shape[1]),
                  out=self.upper_indptr[1:])

    def matches(self, A) -> bool:
        """Whether the CSC matrix ``A`` has this pattern."""
        return (np.array_equal(self.indptr, A.indptr)
                and np.array_equal(self.indices, A.indices))
