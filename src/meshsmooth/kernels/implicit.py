"""The linear system of one implicit mean-curvature-flow step, assembled and solved fast.

One step solves ``(M - dt K) x = M x_old`` (Desbrun et al. 1999): ``K`` the cotangent
stiffness (``igl.cotmatrix`` convention), ``M`` the lumped mass (mixed Voronoi or
barycentric), both at ``x_old``, fixed vertices held as Dirichlet conditions (identity rows,
their columns moved to the right-hand side), masses floored at ``1e-10`` times the mean
positive mass. The reference is :mod:`meshsmooth.methods.mcf` (scipy.sparse and SuperLU).

What is done here instead
-------------------------
* The sparsity pattern never changes: it is built once (:class:`ImplicitSystem`), and every
  step refills its values with one pass over the vertices, each row gathered from the
  vertex's incident faces (no sparse matrix products, no duplicate summation); every
  reduction (the mean mass) is summed by fixed blocks in a fixed order, so results do not
  depend on the thread count.
* The matrix is symmetric positive definite (for a mesh without degenerate faces): below
  :data:`~meshsmooth.numerics.sparse.LDL_BELOW` unknowns :mod:`meshsmooth.methods.mcf`
  factors it by qdldl's LDL^T, its ordering and symbolic analysis kept from step to step
  (:class:`~meshsmooth.numerics.sparse.PatternFactor`), above by the supernodal sparse
  Cholesky factorization of CHOLMOD (the cholespy wheel), about twice as fast as SuperLU in
  symmetric mode there; it checks the residual and falls back on SuperLU where those fail.

Measured and rejected: a Jacobi-preconditioned conjugate gradient converges in 80-150
iterations on the noisy bunny (139k vertices), but the small floored masses of badly shaped
triangles make the system ill-conditioned enough that a relative residual of 1e-14 still
leaves errors of 1e-9 against a direct solve; reverse Cuthill–McKee before SuperLU multiplies
the fill by seven.

References
----------
M. Desbrun, M. Meyer, P. Schroeder, A. H. Barr, "Implicit fairing of irregular meshes using
diffusion and curvature flow", SIGGRAPH 1999. A. Belyaev and Y. Ohtake, "A Comparison of Mesh
Smoothing Methods", Sec. 4.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..numerics.sparse import cholesky
from ..numerics.tolerances import MASS_FLOOR
from .averaging import triangle_at
from .connectivity import CompactTopology, _pointer_dtype
from .jit import BLOCK, kernel, launch, serial_kernel

__all__ = ["ImplicitSystem", "cholesky", "MASS_FLOOR"]

# -- pattern ------------------------------------------------------------------------------------
@kernel
def _pattern_counts(indptr, indices, movable, counts):
    for r in prange(len(indptr) - 1):
        c = 1
        if movable[r]:
            for q in range(indptr[r], indptr[r + 1]):
                if movable[indices[q]]:
                    c += 1
        counts[r] = c


@kernel
def _pattern_fill(indptr, indices, movable, a_indptr, a_indices, vf_indptr, corners, slots):
    """Columns of each row (diagonal first, then the movable neighbours in adjacency order)
    and, for each (vertex, incident face), the positions in the row of the face's two other
    vertices (-1 for a fixed one)."""
    for r in prange(len(indptr) - 1):
        o = a_indptr[r]
        a_indices[o] = r
        if not movable[r]:
            continue
        p = 1
        for q in range(indptr[r], indptr[r + 1]):
            if movable[indices[q]]:
                a_indices[o + p] = indices[q]
                p += 1
        for t in range(vf_indptr[r], vf_indptr[r + 1]):
            for side in range(2):
                other = corners[t, side]
                slot = -1
                for s in range(1, p):
                    if a_indices[o + s] == other:
                        slot = s
                        break
                slots[t, side] = slot


# -- assembly -----------------------------------------------------------------------------------
@serial_kernel(inline="always")
def _add_edge(data, o, slot, dtw, P, j, fixed_rhs, r):
    """The entry ``-dt K_rj`` of a movable neighbour ``j``; for a fixed one, its term
    ``dt K_rj P_j`` of the right-hand side."""
    if slot >= 0:
        data[o + slot] -= dtw
    else:
        for c in range(3):
            fixed_rhs[r, c] += dtw * P[j, c]


@kernel
def _assemble(vf_indptr, corners, slots, movable, a_indptr, P, dt, voronoi, data, mass,
              fixed_rhs):
    """Off-diagonal values ``-dt K_ij``, the diagonal without its mass ``dt sum_j K_ij``,
    the mass of every vertex and ``dt sum_{j fixed} K_ij P_j`` of the movable rows."""
    for r in prange(len(a_indptr) - 1):
        o = a_indptr[r]
        for q in range(o, a_indptr[r + 1]):
            data[q] = 0.0
        diag = 0.0
        m = 0.0
        for c in range(3):
            fixed_rhs[r, c] = 0.0
        for t in range(vf_indptr[r], vf_indptr[r + 1]):
            j = corners[t, 0]
            k = corners[t, 1]
            cot_j, cot_k, sq_rj, sq_rk, sq_jk, cross = triangle_at(P, r, j, k)
            # mass: the corner of the face at r (sq_rj is opposite corner k, sq_rk corner j)
            area = 0.5 * cross
            if voronoi:
                if sq_jk > sq_rj + sq_rk:
                    m += 0.5 * area
                elif sq_rj > sq_jk + sq_rk or sq_rk > sq_jk + sq_rj:
                    m += 0.25 * area
                else:
                    m += (sq_rj * cot_k + sq_rk * cot_j) / 8.0
            else:
                m += area / 3.0
            if movable[r]:
                wj = 0.5 * cot_k
                wk = 0.5 * cot_j
                diag += dt * (wj + wk)
                _add_edge(data, o, slots[t, 0], dt * wj, P, j, fixed_rhs, r)
                _add_edge(data, o, slots[t, 1], dt * wk, P, k, fixed_rhs, r)
        mass[r] = m
        data[o] = diag if movable[r] else 1.0


@kernel
def _positive_mean(values, block):
    n = len(values)
    nb = (n + block - 1) // block
    total = np.zeros(max(nb, 1))
    count = np.zeros(max(nb, 1))
    for b in prange(nb):
        s = 0.0
        c = 0.0
        for i in range(b * block, min(n, (b + 1) * block)):
            if values[i] > 0:
                s += values[i]
                c += 1.0
        total[b] = s
        count[b] = c
    s = 0.0
    c = 0.0
    for b in range(nb):
        s += total[b]
        c += count[b]
    return s / c if c > 0 else 1.0


@kernel
def _finish(movable, a_indptr, P, mass, floor, fixed_rhs, data, rhs, diag):
    for r in prange(len(a_indptr) - 1):
        o = a_indptr[r]
        if movable[r]:
            m = max(mass[r], floor)
            data[o] += m
            for c in range(3):
                rhs[r, c] = m * P[r, c] + fixed_rhs[r, c]
        else:
            for c in range(3):
                rhs[r, c] = P[r, c]
        diag[r] = data[o]


class ImplicitSystem:
    """``(M - dt K)`` with Dirichlet rows for the fixed vertices, on a fixed sparsity pattern.

    Parameters
    ----------
    topo : CompactTopology
        Connectivity (its ``movable`` mask gives the free vertices); positions are passed in
        its internal numbering.
    mass : {"voronoi", "barycentric"}

    Attributes
    ----------
    indptr : (n + 1,) uint32 array (int64 beyond 2**32 entries)
    indices : (nnz,) uint32 array
        The pattern, internal numbering; each row holds its diagonal first.
    data : (nnz,) float64 array
        The values of the last :meth:`assemble`.
    rhs : (n, 3) float64 array
        The right-hand side of the last :meth:`assemble`.
    """

    def __init__(self, topo: CompactTopology, *, mass: str = "voronoi"):
        if mass not in ("voronoi", "barycentric"):
            raise ValueError(f"unknown mass matrix kind {mass!r}; valid: voronoi, barycentric")
        self.topo = topo
        self.voronoi = mass == "voronoi"
        n = topo.n_vertices
        counts = np.empty(n, dtype=np.int64)
        vf_indptr, corners = topo.vertex_corners
        self.slots = np.empty((len(corners), 2), dtype=np.int32)
        with launch(topo.n_vertices):
            _pattern_counts(topo.indptr, topo.indices, topo.movable, counts)
            self.indptr = np.zeros(n + 1, dtype=_pointer_dtype(int(counts.sum())))
            np.cumsum(counts, out=self.indptr[1:])
            self.indices = np.empty(self.indptr[-1], dtype=np.uint32)
            _pattern_fill(topo.indptr, topo.indices, topo.movable, self.indptr, self.indices,
                          vf_indptr, corners, self.slots)
        self.data = np.zeros(len(self.indices))
        self.rhs = np.zeros((n, 3))
        self.diag = np.ones(n)
        self.mass = np.zeros(n)
        self._fixed_rhs = np.zeros((n, 3))

    def assemble(self, P: np.ndarray, dt: float) -> None:
        """Fill :attr:`data` and :attr:`rhs` for positions ``P`` (n, 3) and time step ``dt``."""
        topo = self.topo
        vf_indptr, corners = topo.vertex_corners
        with launch(topo.n_vertices):
            _assemble(vf_indptr, corners, self.slots, topo.movable, self.indptr, P, float(dt),
                      self.voronoi, self.data, self.mass, self._fixed_rhs)
            floor = MASS_FLOOR * _positive_mean(self.mass, BLOCK)
            _finish(topo.movable, self.indptr, P, self.mass, floor, self._fixed_rhs,
                    self.data, self.rhs, self.diag)

    def matrix(self):
        """The assembled matrix as a scipy.sparse CSR matrix (internal numbering)."""
        import scipy.sparse as sp

        n = self.topo.n_vertices
        A = sp.csr_matrix((self.data.copy(), self.indices.astype(np.int64), self.indptr),
                          shape=(n, n))
        A.sort_indices()
        return A

    # -- solver ----------------------------------------------------------------------------
    def solve(self) -> np.ndarray:
        """Solution (n, 3) of the assembled system (internal numbering), by sparse Cholesky;
        raises ``RuntimeError`` where that is not available or fails."""
        solve = cholesky(self.matrix())
        if solve is None:
            raise RuntimeError("sparse Cholesky factorization not available or failed")
        return solve(self.rhs)
