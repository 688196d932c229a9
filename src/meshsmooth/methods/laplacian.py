"""Explicit Laplacian flow ``x <- x + lam L x`` and the operator shared by the explicit filters.

``L = D^-1 W - I`` is the normalized averaging Laplacian of :mod:`meshsmooth.operators`
(uniform, inverse-distance or cotangent weights ``W``), with zero rows for the fixed
vertices. Its eigenvalues are real and lie in ``[-2, 0]`` for non-negative weights, so the
step is stable for ``0 < lam <= 1``; the default ``lam = 0.5`` damps every frequency.

References
----------
A. Belyaev and Y. Ohtake, "A Comparison of Mesh Smoothing Methods", Sec. 4 (Laplacian
smoothing flow). G. Taubin, "A signal processing approach to fair surface design",
SIGGRAPH 1995 (the umbrella operator and its weights).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..operators import WEIGHTS, averaging_laplacian
from .base import FIX_BOUNDARY, Param, Smoother, positive

__all__ = ["laplacian_step", "ExplicitSmoother", "LaplacianSmoother", "FREEZE_WEIGHTS"]

FREEZE_WEIGHTS = Param(
    "freeze_weights",
    False,
    "compute inverse-distance/cotangent weights once, from the input mesh, "
    "instead of from the current positions at every step",
    kind="bool",
)


def laplacian_step(V: np.ndarray, L: sp.spmatrix, lam: float) -> np.ndarray:
    """One explicit Laplacian step ``V + lam * L V``.

    Parameters
    ----------
    V : (n, 3) float array
    L : (n, n) sparse matrix
        Averaging Laplacian (zero rows for vertices that must not move).
    lam : float
        Step size (negative for Taubin's inflating mu step).

    Returns
    -------
    (n, 3) float array
        A new array.
    """
    return V + lam * (L @ V)


class ExplicitSmoother(Smoother):
    """Base of the explicit filters built on the averaging Laplacian (Laplacian, Taubin,
    bilaplacian).

    The uniform operator, and with ``freeze_weights=True`` the inverse-distance and
    cotangent ones, are built once from the smoother's mesh; otherwise :meth:`operator`
    rebuilds the weights from the positions it is given.
    """

    weightings = WEIGHTS
    default_weights = "uniform"

    def _setup(self) -> None:
        self._frozen = None
        if self.weights == "uniform" or self.params["freeze_weights"]:
            self._frozen = self._build(self.mesh.V)

    def _build(self, V: np.ndarray) -> sp.csr_matrix:
        return averaging_laplacian(V, self.mesh.topology, self.weights, fixed=self.fixed)

    def operator(self, V: np.ndarray) -> sp.csr_matrix:
        """The averaging Laplacian to apply at positions ``V`` (n, 3)."""
        return self._frozen if self._frozen is not None else self._build(V)


class LaplacianSmoother(ExplicitSmoother):
    """Explicit Laplacian flow: one iteration is ``x <- x + lam L x``."""

    name = "laplacian"
    summary = "explicit Laplacian flow x <- x + lam L x (shrinks)"
    parameters = (
        Param("lam", 0.5, "step size lambda (stable for 0 < lam <= 1)", check=positive,
              requirement="> 0"),
        FREEZE_WEIGHTS,
        FIX_BOUNDARY,
    )

    def _step(self, V: np.ndarray) -> np.ndarray:
        return laplacian_step(V, self.operator(V), self.params["lam"])
