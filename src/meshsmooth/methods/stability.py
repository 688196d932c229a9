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

The check is one pass over the positions (a compiled min/max), about a third of the cheapest
kernel step (a uniform Laplacian pass over a 556k-vertex mesh). :meth:`Smoother.run` on the
kernel path therefore checks every one of the first :data:`CHECKED_EVERY_UNTIL` iterations,
then every :data:`CHECK_STRIDE`-th, and always the last: a divergence is caught within 8
iterations (it is named "by iteration N", with the last iteration that was checked sound),
and the result it returns has passed the check. Every other path (steps, :meth:`iterate`,
the automatic stop, the numpy reference path) and the flows held to a box that never grows
check every iteration.

References
----------
G. Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995 (the transfer
function ``f(k) = (1 - lam k)(1 - mu k)`` of the lambda|mu filter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from numba import prange

from ..kernels.jit import kernel, launch, serial_kernel

__all__ = ["StableRange", "GROWTH_LIMIT", "COLLAPSED", "CHECKED_EVERY_UNTIL", "CHECK_STRIDE",
           "check_parameters", "stable_ranges", "DivergenceGuard", "box"]

#: Largest ratio of bounding box diagonals (positions / start positions) of a sound run.
GROWTH_LIMIT = 1e3

#: Ratio of diagonals below which a shrinking flow counts as collapsed to a point.
COLLAPSED = 1e-3

#: A strided guard checks every iteration up to this one ...
CHECKED_EVERY_UNTIL = 4

#: ... and then every ``CHECK_STRIDE``-th (and the last of the run).
CHECK_STRIDE = 8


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


@serial_kernel
def _box_rows(X, start, stop, out, b):
    """Per-axis minima and maxima of ``X[start:stop]`` into ``out[b, :6]``, and in
    ``out[b, 6]`` a sum that is 0 exactly when all those values are finite.

    Branch-free, on scalars held in registers: ``x * 0`` is 0 for a finite ``x`` and NaN
    for an infinite or NaN one.
    """
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    zero = 0.0
    for i in range(start, stop):
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        lo0, hi0 = min(lo0, x), max(hi0, x)
        lo1, hi1 = min(lo1, y), max(hi1, y)
        lo2, hi2 = min(lo2, z), max(hi2, z)
        zero += x * 0.0 + y * 0.0 + z * 0.0
    out[b, 0], out[b, 1], out[b, 2] = lo0, lo1, lo2
    out[b, 3], out[b, 4], out[b, 5] = hi0, hi1, hi2
    out[b, 6] = zero


@kernel
def _box_blocks(X, block, out):
    n = X.shape[0]
    for b in prange(out.shape[0]):
        _box_rows(X, b * block, min(n, (b + 1) * block), out, b)


#: Rows per block of the parallel bounding box (min and max do not depend on the order).
_BOX_BLOCK = 1 << 16


def box(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(lo, hi, finite)``: the bounding box of ``X`` (n, 3) and whether ``X`` is finite."""
    X = np.asarray(X, dtype=np.float64)
    if len(X) == 0:
        return np.zeros(3), np.zeros(3), True
    parts = np.empty((-(-len(X) // _BOX_BLOCK), 7))
    with launch(len(X)):
        _box_blocks(X, _BOX_BLOCK, parts)
    # a NaN coordinate makes its block's sum NaN; min/max of the blocks skip nothing else
    return parts[:, :3].min(axis=0), parts[:, 3:6].max(axis=0), bool((parts[:, 6] == 0).all())


def _diagonal(lo, hi) -> float:
    """Length of the box diagonal, in Python floats (no overflow warning: ``inf``)."""
    return math.hypot(*(float(h) - float(l) for l, h in zip(lo, hi)))


class DivergenceGuard:
    """The divergence check of one run of a smoother (see the module notes).

    Parameters
    ----------
    smoother : Smoother
        For its name, weighting, class (stable ranges, ``box_never_grows``) and mesh.
    X0 : (n, 3) float array
        Start positions (any vertex numbering: only their box is used).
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

    def __init__(self, smoother, X0: np.ndarray, *, strided: bool = False):
        self.smoother = smoother
        self.iteration = 0
        self.sound = 0  # the last iteration checked sound
        lo, hi, _ = box(X0)
        self.lo, self.hi = lo, hi
        self.diagonal = _diagonal(lo, hi)
        self.monotone = bool(getattr(smoother, "box_never_grows", False))
        self.slack = smoother.mesh.mean_edge_length if self.monotone else 0.0
        self.strided = strided and not self.monotone

    def due(self, *, last: bool = False) -> bool:
        """Whether the iteration :meth:`check` counts next is checked."""
        t = self.iteration + 1
        return (not self.strided or last or t <= CHECKED_EVERY_UNTIL
                or t % CHECK_STRIDE == 0)

    def check(self, X: np.ndarray, *, last: bool = False) -> np.ndarray:
        """Count one iteration and check its positions ``X`` (n, 3) when it is due (every
        iteration unless ``strided``; ``last``: the run's last, always checked); returns
        ``X``.

        Raises
        ------
        SmoothingError
            When ``X`` is not finite, its box diagonal exceeds :data:`GROWTH_LIMIT` times
            that of the start, or (``box_never_grows``) its box left the previous one by
            more than one mean edge length.
        """
        if not self.due(last=last):
            self.iteration += 1
            return X
        self.iteration += 1
        lo, hi, finite = box(X)
        if not finite:
            raise self._error("a coordinate became non-finite")
        diagonal = _diagonal(lo, hi)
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
        return X

    def _error(self, what: str):
        from .base import SmoothingError

        sm = self.smoother
        when = f"at iteration {self.iteration}"
        if self.iteration - self.sound > 1:  # iterations between checks went unchecked
            when = (f"by iteration {self.iteration} (checked sound at iteration {self.sound}; "
                    f"a long run is checked every {CHECK_STRIDE} iterations)")
        return SmoothingError(
            f"{sm.name} ({sm.weights or 'no weights'}): diverged {when}: {what}; "
            f"stable range: {stable_ranges(type(sm))}"
        )
