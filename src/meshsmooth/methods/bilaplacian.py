"""Explicit bilaplacian flow ``x <- x - lam L (L x)``.

Stability
---------
``L = D^-1 W - I`` is similar to a symmetric matrix, so its eigenvalues ``-k`` are real, and
for non-negative weights (uniform, inverse-distance) ``0 <= k <= 2``. The step multiplies an
eigenvector by ``1 - lam k^2``, which stays in ``[-1, 1]`` iff ``lam <= 2 / k_max^2``; so
``lam <= 1/2`` is always stable for those weights. The default ``lam = 1/4`` is the largest
value for which ``1 - lam k^2 >= 0`` on the whole range ``k <= 2``: no frequency is
amplified or flips sign. Cotangent weights can be negative and push ``k_max`` past 2; the
largest ``k`` measured on the shared test meshes is 2.38 (cow), for which ``lam = 1/4`` is
still stable (it is for ``k_max < 2 sqrt 2``).

The rows of the fixed vertices are zero, so ``(L x)`` is taken as 0 there when ``L`` is
applied the second time.

References
----------
L. Kobbelt, S. Campagna, J. Vorsatz, H.-P. Seidel, "Interactive multi-resolution modeling on
arbitrary meshes", SIGGRAPH 1998. A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing
Methods", Sec. 4.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..kernels.averaging import bilaplacian_step as kernel_bilaplacian_step
from .base import Param, positive
from .laplacian import ExplicitSmoother, explicit_step_range
from .style import PlotStyle

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["bilaplacian_step", "BilaplacianSmoother"]


def bilaplacian_step(V: np.ndarray, L: sp.spmatrix, lam: float) -> np.ndarray:
    """One explicit bilaplacian step ``V - lam * L (L V)``.

    Parameters
    ----------
    V : (n, 3) float array
    L : (n, n) sparse averaging Laplacian
    lam : float

    Returns
    -------
    (n, 3) float array
    """
    return V - lam * (L @ (L @ V))


class BilaplacianSmoother(ExplicitSmoother):
    """Explicit bilaplacian flow: one iteration is ``x <- x - lam L(L x)``."""

    name = "bilaplacian"
    summary = "explicit bilaplacian flow x <- x - lam L(L x) (Kobbelt et al. 1998)"
    reference = ("L. Kobbelt, S. Campagna, J. Vorsatz, H.-P. Seidel, \"Interactive "
                 "multi-resolution modeling on arbitrary meshes\", SIGGRAPH 1998")
    parameters = (
        Param("lam", 0.25, "step size lambda (stable for lam <= 2/k_max^2, 1/2 for k_max = 2)",
              check=positive, requirement="> 0", stable=explicit_step_range(0.5)),
    )
    style = PlotStyle("^", "\u25b3", "bilaplacian", "#d62728")

    # the averaging passes copy fixed rows from their base and take the box of their
    # result on the way, and the input is only read (Smoother.kernel_keeps_fixed,
    # kernel_bounds, kernel_keeps_input)
    kernel_keeps_fixed = kernel_bounds = kernel_keeps_input = True

    def _kernel_step(self, X, out, work, parts=None):
        return kernel_bilaplacian_step(X, self._topo, self.weights, self.params["lam"],
                                       weights_at=self._weights_at, work=work, out=out,
                                       parts=parts)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        return bilaplacian_step(V, self.operator(V), self.params["lam"])
