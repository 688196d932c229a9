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

from typing import TYPE_CHECKING

import numpy as np

from ..kernels.averaging import averaging_step
from ..kernels.bounds import box_blocks
from ..operators import WEIGHTS, averaging_laplacian
from . import stability
from .base import Param, Smoother, positive
from .style import PlotStyle
from .volume import VOLUME_CONSTRAINT, VolumeConstraint

if TYPE_CHECKING:  # annotations only: scipy is imported where a matrix is built, so that a
    import scipy.sparse as sp  # run on the kernels does not pay for its import (~0.1 s)

__all__ = ["laplacian_step", "ExplicitSmoother", "UnweightedExplicitSmoother",
           "LaplacianSmoother", "FREEZE_WEIGHTS", "RENUMBER_AFTER", "RCM_AFTER", "reordering",
           "renumbering_pays", "explicit_step_range"]


def explicit_step_range(high: float) -> stability.StableRange:
    """The stable range ``0 < lam <= high`` of an explicit step, which holds for non-negative
    weights (eigenvalues of ``-L`` in ``[0, 2]``); cotangent weights can exceed 2."""
    return stability.StableRange(0.0, high, condition="for non-negative weights")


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


#: Taubin iterations (two passes over the mesh each; a Laplacian iteration is one pass) of
#: one call from which a breadth-first renumbering of the vertices
#: (:func:`meshsmooth.kernels.connectivity.breadth_first`: one serial pass that numbers the
#: vertices and renumbers the adjacency) costs less than it saves, by weighting. Measured
#: by the ``setup`` section of ``benchmarks.run`` (the renumbering's extra build time, with
#: the positions mapped in and out, over the time it saves per Taubin iteration) at 556k
#: vertices on a loaded machine: it paid after 4.8 uniform and 6.2 cotangent iterations;
#: but a whole 10-iteration uniform Taubin call on one thread took as long renumbered as
#: not (the numbering +27 ms, the iterations -24 ms of CPU), hence 12 for uniform weights.
#: Inverse-distance weights keep the former threshold (the benchmark's row also times the
#: face tables, which they never read, and its saving was within the noise). Recomputed
#: cotangent weights take their faces through a window that only a local numbering keeps
#: small (:mod:`meshsmooth.kernels.cotangent`): in the input numbering of the benchmark mesh
#: a pass took 51 against 15.7 ms of CPU breadth-first (one thread, 556k vertices), so the
#: renumbering (about 0.1 s with the positions mapped in and out) pays from the second
#: iteration. Frozen (inverse-distance or cotangent) weights, ``"frozen"``: their pass reads
#: one stored weight per half-edge, and the input numbering slows it more than the uniform
#: one (at 556k, 9.7 ms a Taubin iteration against 6.1 breadth-first, the ``one-shot``
#: section's cotangent rows), but renumbered they also renumber the face tables their
#: weights are computed from: with the face tables built by counting sorts, a one-shot
#: frozen cotangent call took 246–273 ms renumbered against 210–223 in the input numbering
#: at 10 iterations, 289–342 against 272–278 at 20 and 336–359 against 335–346 at 30
#: (in-process, interleaved, 11 runs each), so the numbering pays after 30 to 40 iterations.
#: With the frozen pass in blocks of rows (2026-12-17), two series of 7 interleaved calls
#: gave, renumbered against not: 436/344 and 261/212 ms at 10 iterations, 517/509 and
#: 317/271 at 20, 335/342 at 25, 562/577 and 363/404 at 30, 362/350 at 35, 648/727 at 40:
#: the break-even still lies between 25 and 40.
RENUMBER_AFTER = {"uniform": 12, "frozen": 40, "inverse-distance": 12, "cotangent": 2}

#: Taubin iterations of one call from which the reverse Cuthill–McKee numbering with
#: irregular blocks sorted by degree (:mod:`meshsmooth.kernels.connectivity`) is taken
#: instead: it cost 150 ms more than the breadth-first one at 556k vertices and saved
#: nothing more with uniform or cotangent weights (it gains where degrees vary, about 20 %
#: of a uniform pass on a scanned mesh), 13 ms more per inverse-distance iteration; long
#: runs and series of steps (a count not known in advance, as in the comparison curves)
#: take it.
RCM_AFTER = {"uniform": 200, "frozen": 200, "inverse-distance": 25, "cotangent": 100}


def reordering(weights: str, iterations: int | None, *, passes: int = 2) -> str | None:
    """The vertex numbering of the explicit filters' kernels for a first call of
    ``iterations`` iterations (``None``: unknown, a series of steps) of ``passes`` passes
    over the mesh each: the input one below :data:`RENUMBER_AFTER` Taubin iterations (two
    passes each), breadth-first up to :data:`RCM_AFTER`, then ``"rcm-degree"``.

    Renumbering changes no bit of a result (module notes of
    :mod:`meshsmooth.kernels.connectivity`), only the time.

    Examples
    --------
    >>> [reordering("uniform", n, passes=p) for n, p in ((12, 2), (12, 1), (None, 1))]
    ['bfs', None, 'rcm-degree']
    """
    if iterations is None or iterations * passes >= 2 * RCM_AFTER[weights]:
        return "rcm-degree"
    return "bfs" if iterations * passes >= 2 * RENUMBER_AFTER[weights] else None


def renumbering_pays(weights: str, iterations: int | None, *, passes: int = 2) -> bool:
    """Whether the explicit filters renumber the vertices at all for a first call of
    ``iterations`` iterations (:func:`reordering`)."""
    return reordering(weights, iterations, passes=passes) is not None


class RenumberingSmoother(Smoother):
    """Base of the smoothers whose kernels' connectivity ``self._topo`` is built by their
    first call, in the vertex numbering :func:`reordering` picks for its length (in
    iterations of :attr:`passes_per_iteration` passes over the mesh), and renumbered by
    :meth:`_replan` as an automatic run goes on. Subclasses compute what depends on the
    numbering in :meth:`_numbered`."""

    #: Passes over the mesh per iteration, for :func:`reordering` (Taubin and the bilaplacian
    #: make two; the Laplacian and most peer filters set one).
    passes_per_iteration = 2
    #: A numbering for every call instead of the rule (a method whose results depend on the
    #: kernels' vertex order, through a whole-mesh sum in that order, keeps one).
    numbering: str | None = None

    def _reordering_weights(self) -> str:
        """The weighting whose thresholds :func:`reordering` applies."""
        return self.weights or "uniform"

    def _numbered(self, topo) -> None:
        """Precompute what depends on the numbering of ``topo``, the new ``self._topo``
        (called each time one is built)."""

    def _plan(self, iterations: int | None) -> None:
        """Build ``self._topo``, the kernels' connectivity, once, for a first call of
        ``iterations`` iterations (None: not known, as for steps), in the numbering of
        :func:`reordering`."""
        if self._topo is not None:
            return
        from ..kernels.connectivity import CompactTopology

        reorder = self.numbering or reordering(self._reordering_weights(), iterations,
                                               passes=self.passes_per_iteration)
        self._topo = CompactTopology(self.mesh.topology, fixed=self.fixed, reorder=reorder)
        self._numbered(self._topo)

    def _replan(self, iterations: int) -> bool:
        """Renumber an input-numbered ``self._topo`` once a run has gone on for
        ``iterations`` iterations, where :func:`renumbering_pays` for a first call of that
        many (an automatic run, whose length is not known in advance)."""
        if self._topo is None or not self._topo.identity or self.numbering or \
                not renumbering_pays(self._reordering_weights(), iterations,
                                     passes=self.passes_per_iteration):
            return False
        self._topo = None
        self._plan(iterations)
        return not self._topo.identity


class ExplicitSmoother(RenumberingSmoother):
    """Base of the explicit filters built on the averaging Laplacian (Laplacian, Taubin,
    bilaplacian).

    Iterations run on the fused kernels of :mod:`meshsmooth.kernels.averaging`, on positions
    kept in the kernels' internal vertex numbering (the one :func:`reordering` picks for the
    first call: the input numbering, breadth-first, or reverse Cuthill–McKee with irregular
    blocks sorted by degree) between iterations; every yielded array is in the input numbering.
    The weights are evaluated on the fly: from the current positions, or with
    ``freeze_weights=True`` from the smoother's mesh. Subclasses implement
    :meth:`_kernel_step` (one iteration on the internal positions of ``self._topo``) and
    :meth:`reference_step`, the same iteration with the scipy.sparse operator of
    :meth:`operator`, the reference the kernels are tested against; the iterations
    themselves are those of :class:`~meshsmooth.methods.base.Smoother`.
    """

    weightings = WEIGHTS
    default_weights = "uniform"
    parameters = (FREEZE_WEIGHTS,)
    takes_feature_angle = True

    def _setup(self) -> None:
        self._frozen = None  # scipy operator of the reference path, built on first use
        self._weights_at = None  # self._topo is built by the first call (_plan)

    def _reordering_weights(self) -> str:
        """Frozen weights take their own thresholds (``"frozen"`` of :data:`RENUMBER_AFTER`):
        their pass reads one stored weight per half-edge and no faces."""
        if self.weights != "uniform" and self.params["freeze_weights"]:
            return "frozen"
        return self.weights

    def _numbered(self, topo) -> None:
        if self.weights != "uniform" and self.params["freeze_weights"]:
            from ..kernels.frozen import FrozenWeights

            self._weights_at = FrozenWeights(topo, self.weights, topo.to_internal(self.mesh.V))

    def _build(self, V: np.ndarray) -> sp.csr_matrix:
        return averaging_laplacian(V, self.mesh.topology, self.weights, fixed=self.fixed)

    def operator(self, V: np.ndarray) -> sp.csr_matrix:
        """The averaging Laplacian to apply at positions ``V`` (n, 3), as scipy.sparse."""
        if self.weights == "uniform" or self.params["freeze_weights"]:
            if self._frozen is None:
                self._frozen = self._build(self.mesh.V)
            return self._frozen
        return self._build(V)


class UnweightedExplicitSmoother(RenumberingSmoother):
    """Base of the explicit filters with their own fixed weights (no ``weights`` choice):
    the filters of the peer libraries, numbered as the uniform filters are
    (:class:`RenumberingSmoother`); subclasses implement :meth:`_kernel_step`, a
    :meth:`reference_step` that builds its operators itself and, for what needs the
    kernels' numbering, :meth:`_numbered`."""

    passes_per_iteration = 1


class LaplacianSmoother(ExplicitSmoother):
    """Explicit Laplacian flow: one iteration is ``x <- x + lam L x``.

    With ``volume_constraint=True`` the movable vertices are then scaled about the input's
    centre of mass back to its enclosed volume, as trimesh's
    ``filter_laplacian(volume_constraint=True)`` does (:mod:`meshsmooth.methods.volume`).
    """

    name = "laplacian"
    summary = "explicit Laplacian flow x <- x + lam L x (shrinks)"
    reference = ("G. Taubin, \"A signal processing approach to fair surface design\", "
                 "SIGGRAPH 1995 (the umbrella operator and its weights)")
    parameters = (
        Param("lam", 0.5, "step size lambda (stable for 0 < lam <= 1)", check=positive,
              requirement="> 0", stable=explicit_step_range(1.0),
              peer="trimesh: lamb; Open3D: lambda_filter"),
        VOLUME_CONSTRAINT,
    )
    style = PlotStyle("o", "\u25cb", "Laplacian", "#1f77b4")
    passes_per_iteration = 1

    def _setup(self) -> None:
        super()._setup()
        self._volume = VolumeConstraint(self) if self.params["volume_constraint"] else None

    # the averaging passes copy fixed rows from their base and take the box of their
    # result on the way, and the input is only read (Smoother.kernel_keeps_fixed,
    # kernel_bounds, kernel_keeps_input)
    kernel_keeps_fixed = kernel_bounds = kernel_keeps_input = True

    def _kernel_step(self, X, out, work, parts=None):
        if self._volume is None:
            return averaging_step(X, self._topo, self.weights, self.params["lam"],
                                  weights_at=self._weights_at, out=out, parts=parts)
        Y = self._volume.apply(averaging_step(X, self._topo, self.weights, self.params["lam"],
                                              weights_at=self._weights_at, out=out))
        if parts is not None:  # the box of the rescaled positions
            box_blocks(Y, parts)
        return Y

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        Y = laplacian_step(V, self.operator(V), self.params["lam"])
        return Y if self._volume is None else self._volume.reference(Y, self.mesh.F,
                                                                      self.free)
