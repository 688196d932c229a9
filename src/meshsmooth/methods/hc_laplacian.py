"""HC Laplacian smoothing (Vollmer, Mencl and Müller 1999): a Laplacian step, then a push back.

One iteration, with ``q`` the current positions, ``o`` the original ones (those of the
smoother's mesh) and ``avg`` the uniform average over the neighbours:

    p   = avg(q)
    b   = p - (alpha o + (1 - alpha) q)
    q'  = p - (beta b + (1 - beta) avg(b))

which is trimesh's ``filter_humphrey`` iteration (defaults ``alpha = 0.1``, ``beta = 0.5``
there and here). Fixed vertices keep their positions and push nothing (``b = 0``).
The iteration is stable for ``beta >= 1/2`` (:func:`hc_transfer`; with MeshLab's sign also
for any ``beta`` when ``alpha = 0``): other values amplify some frequency and are refused
unless ``allow_unstable=True``.

MeshLab's ``apply_coord_hc_laplacian_smoothing`` (vcglib ``VertexCoordLaplacianHC``) has no
parameters: it is ``alpha = 0``, ``beta = 0.5``, and it *adds* the neighbours' mean
difference, ``q' = p - beta b + (1 - beta) avg(b)``, against the article's sign;
``variant="meshlab"`` reproduces it. It moves boundary vertices (``fix_boundary=False``).

References
----------
J. Vollmer, R. Mencl and H. Müller, "Improved Laplacian smoothing of noisy surface meshes",
Computer Graphics Forum 18(3), 1999 (Eurographics), Sec. 3 (the HC algorithm).
"""

from __future__ import annotations

import numpy as np

from ..kernels.peer_filters import hc_iteration
from ..operators import averaging_laplacian
from .base import FIX_BOUNDARY, Param
from .laplacian import UnweightedExplicitSmoother
from .style import PlotStyle

__all__ = ["hc_step", "hc_transfer", "stability_problem", "BETA_STABLE",
           "HCLaplacianSmoother"]


def hc_step(V, O, L, alpha: float, beta: float, *, meshlab: bool = False) -> np.ndarray:
    """One HC iteration with scipy.sparse (the reference of the kernel).

    Parameters
    ----------
    V, O : (n, 3) float arrays
        Current and original positions.
    L : (n, n) sparse matrix
        Uniform averaging Laplacian ``D^-1 A - I`` with zero rows at the fixed vertices.
    alpha, beta : float
    meshlab : bool
        Add the neighbours' mean difference instead of subtracting it.

    Returns
    -------
    (n, 3) float array
    """
    p = V + L @ V
    moving = np.asarray(abs(L).sum(axis=1)).ravel() > 0
    b = np.where(moving[:, None], p - (alpha * O + (1.0 - alpha) * V), 0.0)
    mean_b = b + L @ b
    sign = 1.0 if meshlab else -1.0
    return np.where(moving[:, None], p - beta * b + sign * (1.0 - beta) * mean_b, V)


def _unit_interval(x) -> bool:
    return 0.0 <= x <= 1.0


def hc_transfer(w, alpha: float, beta: float, *, meshlab: bool = False):
    """The gain of one HC iteration on an eigenvector of the averaging matrix ``W`` with
    eigenvalue ``w`` (in ``[-1, 1]``), the original positions left out.

    With ``p = w q`` and ``b = p - (1 - alpha) q``, the iteration multiplies ``q`` by
    ``w - beta (w - 1 + alpha) -+ (1 - beta) w (w - 1 + alpha)`` (``-``: the article, ``+``:
    MeshLab). The article's gain is ``-1 + (2 beta - 1)(2 - alpha)`` at ``w = -1`` and at most
    1 on ``[-1, 1]`` for ``alpha, beta`` in ``[0, 1]``: it is stable for ``beta >= 1/2``.
    MeshLab's gain is ``1 - alpha`` at ``w = -1`` and ``1 + alpha (1 - 2 beta)`` at ``w = 1``
    (its extremes): stable for ``beta >= 1/2`` too, or ``alpha = 0`` (MeshLab's own).

    Examples
    --------
    >>> float(hc_transfer(-1.0, 0.1, 0.5)), float(hc_transfer(-1.0, 0.0, 0.0))
    (-1.0, -3.0)
    """
    d = w - 1.0 + alpha
    sign = 1.0 if meshlab else -1.0
    return w - beta * d + sign * (1.0 - beta) * w * d


#: The stable range of the article's HC iteration (:func:`hc_transfer`).
BETA_STABLE = 0.5


def stability_problem(params: dict) -> str | None:
    """Why ``alpha``, ``beta`` are unstable (:func:`hc_transfer`), or ``None``."""
    alpha, beta, meshlab = params["alpha"], params["beta"], params["variant"] == "meshlab"
    if beta >= BETA_STABLE or (meshlab and alpha == 0):
        return None
    w = 1.0 if meshlab else -1.0
    gain = abs(float(hc_transfer(w, alpha, beta, meshlab=meshlab)))
    return (f"beta={beta!r} amplifies {'the mean' if meshlab else 'the highest frequencies'} "
            f"(gain {gain:.4g} > 1 per iteration at the eigenvalue {w:g} of the averaging)")


class HCLaplacianSmoother(UnweightedExplicitSmoother):
    """HC Laplacian: a uniform Laplacian step pushed back towards the original and the
    previous positions (module notes)."""

    name = "hc-laplacian"
    summary = ("HC Laplacian (Vollmer et al. 1999): a Laplacian step, then a push back by "
               "the differences")
    reference = ("J. Vollmer, R. Mencl and H. Müller, Improved Laplacian smoothing of noisy "
                 "surface meshes, Computer Graphics Forum 18(3), 1999")
    parameters = (
        Param("alpha", 0.1, "weight of the original positions in the push back (0: the "
              "previous positions only)", check=_unit_interval, requirement="in [0, 1]",
              peer="trimesh: alpha; PyMeshLab: none (0)"),
        Param("beta", 0.5, "weight of a vertex's own difference against its neighbours' "
              "mean difference", check=_unit_interval, requirement="in [0, 1]",
              peer="trimesh: beta; PyMeshLab: none (0.5)"),
        Param("variant", "vollmer", "vollmer: the article and trimesh; meshlab: MeshLab's "
              "sign of the neighbours' term", kind="choice", choices=("vollmer", "meshlab")),
        FIX_BOUNDARY,
    )

    style = PlotStyle("D", "\u25c7", "HC Laplacian", "#8c564b")
    stability_problem = staticmethod(stability_problem)
    stability_note = "beta >= 1/2 (any beta with variant=meshlab and alpha=0)"

    passes_per_iteration = 2  # the Laplacian step, then the push back

    def _setup(self) -> None:
        super()._setup()
        self._meshlab = self.params["variant"] == "meshlab"

    def _numbered(self, topo) -> None:
        self._original = topo.to_internal(self.mesh.V)

    # the kernels of kernels.peer_filters copy fixed rows and only read their input
    kernel_keeps_fixed = kernel_keeps_input = True

    def _kernel_step(self, X, out, work):
        return hc_iteration(X, self._original, self._topo, self.params["alpha"],
                            self.params["beta"], meshlab=self._meshlab, work=work, out=out)

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        L = averaging_laplacian(self.mesh.V, self.mesh.topology, "uniform", fixed=self.fixed)
        return hc_step(V, self.mesh.V, L, self.params["alpha"], self.params["beta"],
                       meshlab=self._meshlab)
