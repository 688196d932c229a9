"""Stable ranges of the step parameters, and the divergence check of every iteration.

Two safeguards keep an unstable run from ending in silently wrong coordinates:

* **At parameter time** (:func:`check_parameters`): a value outside the stable range its
  method declares is refused with a :class:`~meshsmooth.methods.base.ParameterError` that
  names the range, unless the smoother is built with ``allow_unstable=True``. A method
  declares a range on the :class:`~meshsmooth.methods.base.Param` itself
  (``stable=StableRange(...)``) and, for a condition that ties several parameters together
  (Taubin's lambda and mu), with a static method ``stability_problem(params) -> str | None``
  and the text ``stability_note``. A method that declares nothing passes this check.
* **At every iteration** (:class:`DivergenceGuard`, whatever ``allow_unstable`` says): the
  positions must stay finite and their bounding box diagonal within
  :data:`GROWTH_LIMIT` (``1e3``) times the diagonal of the start positions; no smoothing
  method enlarges a mesh that much when it is stable. A method whose iterations never
  enlarge the bounding box when they are sound (``box_never_grows = True``: implicit mean
  curvature flow, a convex combination of the previous positions when its weights are
  non-negative) is held to that too, with a slack of one mean edge length of the input per
  iteration, until the mesh has shrunk below :data:`COLLAPSED` (``1e-3``) of its start
  diagonal (a flow that reached its singularity, where round-off rules); collinear or needle-like faces make the cotangent system indefinite and then
  throw single vertices far outside their neighbours, which this catches. A breach raises
  :class:`~meshsmooth.methods.base.SmoothingError` naming the method, the iteration and the
  stable range of its step parameters.

The check needs the bounding box of the positions and their finiteness
(:mod:`meshsmooth.kernels.bounds`): one pass over them (a compiled min/max), about a third of
the cheapest kernel step (a uniform Laplacian pass over a 556k-vertex mesh), or none of its
own where a pass the run makes anyway computes it on the way: the copy or gather into and
out of the kernels' numbering (the start of a run, its result, every state :meth:`iterate`
hands out), the automatic stop's discrepancy, the finiteness check of a result kept in
the input numbering, or the last pass of an iteration (the uniform and frozen averaging passes,
``kernel_bounds`` of :class:`~meshsmooth.methods.base.Smoother`: on rows still in cache, at
about two thirds of the cost of a pass of its own). :meth:`Smoother.run` on the kernel path
checks every :data:`CHECK_STRIDE`-th iteration and always the last: a divergence is caught
within 32 iterations (it is named "by iteration N", with the last iteration that was
checked sound), and the result it returns has passed the check. (A uniform pass with a
step ``lam`` in its stable range does not enlarge the positions; a run that overflows
between two checks is still stopped, as "a coordinate became non-finite".) Every
other path (steps, :meth:`iterate`, the automatic stop, the numpy reference path) and the
flows held to a box that never grows check every iteration.

References
----------
G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995 (the transfer
function ``f(k) = (1 - lam k)(1 - mu k)`` of the lambda|mu filter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernels.bounds import Box, box

__all__ = ["StableRange", "GROWTH_LIMIT", "COLLAPSED", "CHECK_STRIDE", "check_parameters",
           "stable_ranges", "DivergenceGuard", "box"]

#: Largest ratio of bounding box diagonals (positions / start positions) of a sound run.
GROWTH_LIMIT = 1e3

#: Ratio of diagonals below which a shrinking flow counts as collapsed to a point.
COLLAPSED = 1e-3

#: A strided guard checks every ``CHECK_STRIDE``-th iteration (and the last of the run).
#: The box a uniform pass takes on the way costs about 0.3 of a uniform Laplacian iteration
#: at 556k vertices, so the checks of a run cost under 1 % of its cheapest iterations.
CHECK_STRIDE = 32


@dataclass(frozen=True)
class StableRange:
    """The interval of a parameter in which its method is stable.

    Parameters
    ----------
    low, high : float
        Ends of the interval (``-inf``/``inf`` for none).
    low_open, high_open : bool
        Whether an end is excluded.
    condition : str
        When the range holds (e.g. ``"for non-negative weights"``), for messages.
    """

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = False
    condition: str = ""

    def __contains__(self, x) -> bool:
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return bool(above and below)

    def text(self, name: str) -> str:
        """E.g. ``"0 < lam <= 1"``."""
        parts = []
        if self.low != -math.inf:
            parts.append(f"{self.low:g} {'<' if self.low_open else '<='} ")
        parts.append(name)
        if self.high != math.inf:
            parts.append(f" {'<' if self.high_open else '<='} {self.high:g}")
        return "".join(parts) + (f" ({self.condition})" if self.condition else "")


def stable_ranges(cls) -> str:
    """The stable ranges a smoother class declares, as one phrase for messages."""
    texts = [p.stable.text(p.name) for p in cls.parameters if getattr(p, "stable", None)]
    note = getattr(cls, "stability_note", "")
    if note:
        texts.append(note)
    return "; ".join(texts) if texts else f"{cls.name} declares no stable range"


def check_parameters(cls, params: dict, *, allow_unstable: bool = False) -> None:
    """Refuse parameters outside the stable ranges of ``cls`` (see the module notes).

    Raises
    ------
    ParameterError
        Naming the parameter, its value and the stable range; not with ``allow_unstable``.
    """
    if allow_unstable:
        return
    from .base import ParameterError

    hint = "; pass allow_unstable=True (--allow-unstable) to run it anyway"
    for p in cls.parameters:
        stable = getattr(p, "stable", None)
        if stable is not None and params[p.name] not in stable:
            raise ParameterError(
                f"{cls.name}: {p.name}={params[p.name]!r} is outside the stable range "
                f"{stable.text(p.name)}{hint}"
            )
    problem = getattr(cls, "stability_problem", None)
    message = problem(params) if problem is not None else None
    if message:
        raise ParameterError(f"{cls.name}: {message}; stable: {stable_ranges(cls)}{hint}")


class DivergenceGuard:
    """The divergence check of one run of a smoother (see the module notes).

    Parameters
    ----------
    smoother : Smoother
        For its name, weighting, class (stable ranges, ``box_never_grows``) and mesh.
    X0 : (n, 3) float array, optional
        Start positions (any vertex numbering: only their box is used).
    start : Box, optional
        Their :class:`~meshsmooth.kernels.bounds.Box`, where a pass over them already
        computed it (instead of ``X0``).
    strided : bool
        Check only the iterations of the module notes' schedule (and those passed with
        ``last=True``); a flow whose box never grows is checked every iteration regardless.

    Examples
    --------
    >>> import numpy as np, meshsmooth
    >>> sm = meshsmooth.smoother(meshsmooth.models.icosphere(1), "laplacian")
    >>> guard = DivergenceGuard(sm, sm.mesh.V)
    >>> guard.check(2 * sm.mesh.V) is not None
    True
    >>> guard.check(1e4 * sm.mesh.V)
    Traceback (most recent call last):
    ...
    meshsmooth.methods.base.SmoothingError: laplacian (uniform): diverged at iteration 2: ...
    """

    def __init__(self, smoother, X0: np.ndarray | None = None, *, start: Box | None = None,
                 strided: bool = False):
        self.smoother = smoother
        self.iteration = 0
        self.sound = 0  # the last iteration checked sound
        start = box(X0) if start is None else start
        self.lo, self.hi = start.lo, start.hi
        self.diagonal = start.diagonal
        self.monotone = bool(getattr(smoother, "box_never_grows", False))
        self.slack = smoother.mesh.mean_edge_length if self.monotone else 0.0
        self.strided = strided and not self.monotone

    def due(self, *, last: bool = False) -> bool:
        """Whether the iteration :meth:`check` counts next is checked."""
        return not self.strided or last or (self.iteration + 1) % CHECK_STRIDE == 0

    @property
    def pending(self) -> bool:
        """Whether the last iteration counted is still unchecked."""
        return self.sound < self.iteration

    def advance(self) -> None:
        """Count one iteration without checking it (its check may follow, by :meth:`verify`
        with a box a later pass over its positions computes)."""
        self.iteration += 1

    def check(self, X: np.ndarray, *, last: bool = False) -> np.ndarray:
        """Count one iteration and check its positions ``X`` (n, 3) when it is due (every
        iteration unless ``strided``; ``last``: the run's last, always checked); returns
        ``X``.

        Raises
        ------
        SmoothingError
            As :meth:`verify`.
        """
        due = self.due(last=last)
        self.advance()
        if due:
            self.verify(box(X))
        return X

    def verify(self, bounds: Box) -> None:
        """Check the iteration counted last, whose positions have the box ``bounds``.

        Raises
        ------
        SmoothingError
            When the positions are not finite, their box diagonal exceeds
            :data:`GROWTH_LIMIT` times that of the start, or (``box_never_grows``) their box
            left the previous one by more than one mean edge length.
        """
        lo, hi = bounds.lo, bounds.hi
        if not bounds.finite:
            raise self._error("a coordinate became non-finite")
        diagonal = bounds.diagonal
        if diagonal > GROWTH_LIMIT * self.diagonal and diagonal > 0:
            raise self._error(
                f"the bounding box diagonal grew to {diagonal / max(self.diagonal, 1e-300):.4g}"
                f" times the start's (limit {GROWTH_LIMIT:g})"
            )
        if self.monotone and diagonal >= COLLAPSED * self.diagonal:
            out = max(float((self.lo - lo).max()), float((hi - self.hi).max()))
            if out > self.slack:
                raise self._error(
                    f"a vertex left the previous bounding box by {out / self.slack:.3g} mean "
                    "edge lengths, which this flow never does when its weights are "
                    "non-negative (degenerate faces: collinear corners or needles?)"
                )
            self.lo, self.hi = lo, hi
        self.sound = self.iteration

    def _error(self, what: str):
        from .base import SmoothingError

        sm = self.smoother
        when = f"at iteration {self.iteration}"
        if self.iteration - self.sound > 1:  # iterations between checks went unchecked
            since = f"at iteration {self.sound}" if self.sound else "at the start"
            when = (f"by iteration {self.iteration} (checked sound {since}; a run is checked "
                    f"every {CHECK_STRIDE} iterations and at its last)")
        return SmoothingError(
            f"{sm.name} ({sm.weights or 'no weights'}): diverged {when}: {what}; "
            f"stable range: {stable_ranges(type(sm))}"
        )
