"""The :class:`Smoother` base class shared by every smoothing method.

A smoother is built once for a mesh: it validates its parameters, derives the mask of the
vertices that must not move (boundary vertices unless ``fix_boundary=False``, and always the
unreferenced vertices) and precomputes whatever does not depend on the vertex positions.
Then :meth:`Smoother.step` maps positions to new positions, one iteration of the method at a
time, without touching the topology again.

Every step

* takes an (n, 3) array and returns a new float64 array (the argument is never modified);
* puts the fixed vertices back at exactly their input positions;
* raises :class:`SmoothingError` instead of returning a non-finite coordinate, or positions
  that diverge (:mod:`~meshsmooth.methods.stability`).

Parameters outside the stable range a method declares are refused when the smoother is built,
unless ``allow_unstable=True``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Iterator

import numpy as np

from ..errors import MeshsmoothError, MeshValidationError, UnknownNameError
from ..kernels.bounds import block_parts, merge
from ..mesh import as_mesh
from ..validation import first_non_finite
from . import stability
from .selection import selection_mask
from .style import PlotStyle, default_style

__all__ = [
    "Param",
    "Smoother",
    "SmoothingError",
    "ParameterError",
    "UnknownMethodError",
    "as_mesh",
    "fixed_vertex_mask",
    "FIX_BOUNDARY",
    "check_iterations",
    "positive",
    "negative",
]


class SmoothingError(MeshsmoothError):
    """A smoothing step that cannot produce finite positions (a singular system, a blow-up)."""


class ParameterError(MeshsmoothError):
    """An unknown method, weighting or parameter, or a parameter value out of range."""


class UnknownMethodError(ParameterError, UnknownNameError):
    """A method name that no installed method has."""


_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclass(frozen=True)
class Param:
    """A parameter of a smoothing method.

    Parameters
    ----------
    name : str
        Keyword used by the API and by ``--param name=value`` on the command line.
    default : bool, int, float or str
    doc : str
        One line on what the parameter means (with its unit where it has one).
    kind : {"float", "int", "bool", "choice"}
    choices : tuple of str, optional
        Valid values of a ``choice`` parameter.
    check : callable, optional
        ``check(value) -> bool``; a value for which it is false is rejected.
    requirement : str
        What ``check`` requires, for the error message (e.g. ``"> 0"``).
    peer : str
        The same parameter's name in the peer libraries that implement the method, e.g.
        ``"trimesh: alpha; PyMeshLab: alpha"`` (empty where no peer has it).
    stable : StableRange, optional
        The values for which the method is stable (:mod:`~meshsmooth.methods.stability`);
        others are refused unless ``allow_unstable=True``. ``None``: no range declared.
    """

    name: str
    default: Any
    doc: str
    kind: str = "float"
    choices: tuple = field(default=())
    check: Callable[[Any], bool] | None = None
    requirement: str = ""
    peer: str = ""
    stable: stability.StableRange | None = None

    def convert(self, value, method: str):
        """Convert ``value`` (a Python value or a command-line string) and validate it."""
        bad = ParameterError(
            f"{method}: parameter {self.name!r} must be {self._expected()}, got {value!r}"
        )
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                out = bool(value)
            elif isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
                out = value.strip().lower() in _TRUE
            else:
                raise bad
        elif self.kind == "int":
            try:
                if isinstance(value, (bool, np.bool_)):
                    raise TypeError
                number = float(value)
                if not float(number).is_integer():
                    raise ValueError
                out = int(number)
            except (TypeError, ValueError, OverflowError):
                raise bad from None
        elif self.kind == "float":
            try:
                if isinstance(value, (bool, np.bool_)):
                    raise TypeError
                out = float(value)
            except (TypeError, ValueError):
                raise bad from None
            if not np.isfinite(out):
                raise bad
        else:
            out = str(value)
            if out not in self.choices:
                raise bad
        if self.check is not None and not self.check(out):
            raise bad
        return out

    def _expected(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        text = {"float": "a finite number", "int": "an integer", "bool": "true or false"}
        return text[self.kind] + (f" {self.requirement}" if self.requirement else "")

    def describe(self) -> dict:
        """JSON-ready description: name, kind, default, meaning (and choices)."""
        out = {"name": self.name, "kind": self.kind, "default": self.default, "doc": self.doc}
        if self.choices:
            out["choices"] = list(self.choices)
        if self.requirement:
            out["requirement"] = self.requirement
        if self.peer:
            out["peer"] = self.peer
        if self.stable is not None:
            out["stable"] = self.stable.text(self.name)
        return out


FIX_BOUNDARY = Param(
    "fix_boundary", True, "keep the boundary vertices where they are", kind="bool"
)


def fixed_vertex_mask(topology, *, fix_boundary: bool = True) -> np.ndarray:
    """Vertices a smoother must not move: unreferenced ones, and boundary ones if asked.

    Parameters
    ----------
    topology : Topology
    fix_boundary : bool

    Returns
    -------
    (n,) bool array
    """
    boundary = topology.boundary_vertices if fix_boundary else None  # builds the rings first
    fixed = ~topology.referenced_vertices
    if boundary is not None:
        fixed |= boundary
    return fixed


#: Every Smoother subclass that states its own non-empty ``name``, by name, in the order of
#: definition (read by :mod:`meshsmooth.methods.registry`).
DEFINED: dict[str, type] = {}


class Smoother:
    """Base class of the smoothing methods: parameters, fixed vertices and the iterations.

    A method is a subclass that states its :attr:`name` and :attr:`summary` and supplies one
    iteration as a hook; :meth:`step`, :meth:`iterate` and :meth:`run` are the one
    iteration engine of every method (validation of the positions, fixed vertices put back,
    non-finite checks). The hooks:

    * :meth:`_setup` (optional): precompute what does not depend on the positions;
    * :meth:`_step` ``(V) -> V``: one iteration on numpy positions in the input numbering;
    * or :meth:`_kernel_step` ``(X, out, work) -> X``: one iteration on positions in the
      internal numbering of the :class:`~meshsmooth.kernels.connectivity.CompactTopology`
      ``self._topo`` (built by ``_setup``, or by :meth:`_plan` when the numbering depends
      on the length of the first call); the positions are renumbered once per run (an
      automatic run that chose the input numbering may renumber once on the way,
      :meth:`_replan`);
    * :meth:`reference_step` (with ``_kernel_step``): the same iteration in plain
      numpy/scipy, the reference the kernel is tested against.

    Parameters
    ----------
    mesh : Mesh, (V, F) pair or another library's mesh (:func:`meshsmooth.peers.as_mesh`)
        The mesh whose topology (and, where a method freezes them, whose operators) the
        smoother is built for. Its positions are the default start of :meth:`iterate`.
    weights : str, optional
        Edge weighting, one of :attr:`weightings`; default :attr:`default_weights`.
    allow_unstable : bool
        Accept parameter values outside the stable ranges the method declares (refused by
        default). The divergence check of every iteration still applies.
    fixed : (n,) bool array_like or int array_like, optional
        Vertices that must not move (a mask or indices), in addition to those always kept.
    only : (n,) bool array_like or int array_like, optional
        The vertices to smooth; every other vertex is fixed.
    feature_angle : float, optional
        Degrees; keep the vertices on edges sharper than this fixed (explicit filters only,
        see :mod:`~meshsmooth.methods.selection`).
    **params
        Method parameters (see :attr:`parameters`); unknown names are rejected.

    Attributes
    ----------
    name : str
        Registry name of the method.
    weights : str or None
        The effective weighting (None for a method without one).
    params : dict
        Effective parameters, defaults filled in.
    mesh : Mesh
    fixed : (n,) bool array
        Vertices that never move.

    Examples
    --------
    The smallest method: a name, a summary and one step (here: move every vertex half way
    to the centroid of the mesh).

    >>> import numpy as np
    >>> import meshsmooth
    >>> class Shrink(meshsmooth.Smoother):
    ...     name = "doc-shrink"
    ...     summary = "x <- (x + centroid) / 2"
    ...     def _step(self, V):
    ...         return 0.5 * (V + V.mean(axis=0))
    >>> [p.name for p in Shrink.parameters]          # the base class's, inherited
    ['fix_boundary']
    >>> mesh = meshsmooth.models.icosphere(1)
    >>> V = Shrink(mesh).run(mesh.V, 2)
    >>> bool(np.allclose(np.linalg.norm(V, axis=1), 0.25))
    True
    >>> meshsmooth.methods.registry.unregister("doc-shrink")
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    #: the article the method comes from (authors, title, venue, year)
    reference: ClassVar[str] = ""
    weightings: ClassVar[tuple] = ()
    default_weights: ClassVar[str | None] = None
    #: the method's parameters; a subclass lists its own and inherits the others (a
    #: parameter listed again replaces the inherited one of that name)
    parameters: ClassVar[tuple] = (FIX_BOUNDARY,)
    #: how figures draw the method (default: :func:`~meshsmooth.methods.style.default_style`
    #: of the name)
    style: ClassVar[PlotStyle | None] = None
    #: ``c`` of the automatic stop (:mod:`meshsmooth.autostop`): the run stops when the RMS
    #: normal displacement reaches ``c`` times the estimated noise; None: the automatic stop
    #: is the method's default run (``default_iterations``, an article's schedule)
    auto_stop_factor: ClassVar[float | None] = 1.0
    #: the automatic stop's plateau test (:data:`meshsmooth.autostop.PLATEAU`): D has
    #: levelled off when it grows by less than this fraction of its first increment per
    #: iteration
    auto_plateau: ClassVar[float] = 0.01
    #: whether a first iteration that alone crosses the automatic stop's target is taken in
    #: part, ``x(0) + s (x(1) - x(0))`` with ``s = target / D(1)`` (methods that move the
    #: vertices themselves: for a linear filter, the same filter with a step s times
    #: smaller); False for the normal filters, whose vertices are fitted to filtered normals
    auto_partial_step: ClassVar[bool] = True
    #: the family the method is tabulated in (the automatic stop's goal table, AUTOSTOP.md):
    #: ``"vertex filters"`` (averaging, diffusion and low-pass filters of the positions),
    #: ``"normal filters"`` (the face normals filtered, then the vertices fitted to them),
    #: ``"vertex denoisers"`` (feature-preserving moves of the vertices) or
    #: ``"global minimisation"``
    family: ClassVar[str] = "vertex filters"
    #: the length of the method's default run where its article prescribes one (None)
    default_iterations: ClassVar[int | None] = None
    #: the main parameter the automatic run chooses among candidates
    #: (:class:`~meshsmooth.autoparam.AutoParameter`: a name of :attr:`parameters` and a grid),
    #: unless it is given; None: only the count is chosen
    auto_parameter: ClassVar[Any] = None
    #: what the last :meth:`run_auto` chose (None before)
    auto_stop = None
    #: whether the method takes ``feature_angle=`` (:mod:`~meshsmooth.methods.selection`)
    takes_feature_angle: ClassVar[bool] = False
    #: the weightings a default comparison runs (default: only :attr:`default_weights`)
    study_weightings: ClassVar[tuple | None] = None
    #: whether :meth:`_kernel_step` takes ``parts=``, a
    #: :func:`~meshsmooth.kernels.bounds.block_parts` array it fills with the bounding boxes
    #: of the state it returns (computed by its last pass on the way), so that the iterations
    #: a run checks need no pass of their own. Like :attr:`kernel_keeps_fixed`, it describes
    #: the ``_kernel_step`` of the class that sets it: a subclass that defines its own
    #: ``_kernel_step`` (or another of :attr:`kernel_hooks`) starts again from False.
    kernel_bounds: ClassVar[bool] = False
    #: whether :meth:`_kernel_step` writes the rows of the fixed vertices exactly as they were
    #: (the engine otherwise puts them back after each iteration, a gather per iteration)
    kernel_keeps_fixed: ClassVar[bool] = False
    #: whether :meth:`_kernel_step` leaves its input positions ``X`` as they were (writing
    #: only ``out`` and ``work``): the state before an iteration then survives it, and the
    #: automatic stop keeps it without a copy, in case the stop falls back on it
    kernel_keeps_input: ClassVar[bool] = False
    #: the methods these three promises are about: a subclass that defines one of them
    #: starts again from False (a method whose ``_kernel_step`` calls a hook of its own
    #: names it here too)
    kernel_hooks: ClassVar[tuple[str, ...]] = ("_kernel_step",)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if any(hook in cls.__dict__ for hook in cls.kernel_hooks):  # the promises are theirs
            for flag in _KERNEL_PROMISES:
                if flag not in cls.__dict__:
                    setattr(cls, flag, False)
        cls.parameters = _merged_parameters(cls)
        if cls.__dict__.get("auto_parameter") is not None:
            _check_auto_parameter(cls)
        if "name" in cls.__dict__ and cls.name:
            _define(cls)

    def __init__(self, mesh, *, weights: str | None = None, allow_unstable: bool = False,
                 fixed=None, only=None, feature_angle: float | None = None, **params):
        self.mesh = as_mesh(mesh)
        self.weights = self.check_weights(weights)
        self.params = self.resolve_params(params)
        #: the parameters given explicitly (never searched by :meth:`run_auto`)
        self.given = frozenset(params)
        self.allow_unstable = bool(allow_unstable)
        stability.check_parameters(type(self), self.params, allow_unstable=allow_unstable)
        if feature_angle is not None and not self.takes_feature_angle:
            raise ParameterError(f"{self.name}: feature_angle is for the explicit filters "
                                 "(laplacian, taubin, bilaplacian, windowed-sinc); use "
                                 "fixed= or only=")
        self.fixed = fixed_vertex_mask(self.mesh.topology, fix_boundary=self.params["fix_boundary"])
        self.fixed |= selection_mask(self.mesh, fixed=fixed, only=only,
                                     feature_angle=feature_angle)
        self.fixed.setflags(write=False)
        self.free = ~self.fixed
        self._topo = None
        self._setup()

    # -- description ---------------------------------------------------------------------
    @classmethod
    def parameter_names(cls) -> list[str]:
        return [p.name for p in cls.parameters]

    @classmethod
    def resolve_params(cls, params: dict) -> dict:
        """Defaults completed by ``params``, each converted and validated.

        This is the one check of method parameters: the API, the command line and the sweep
        configuration call it before any work.

        Raises
        ------
        ParameterError
            On an unknown name (the message lists the valid ones) or an invalid value.
        """
        known = {p.name: p for p in cls.parameters}
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ParameterError(
                f"{cls.name}: unknown parameter {unknown[0]!r}; "
                f"valid: {', '.join(cls.parameter_names())}"
            )
        return {
            name: p.convert(params[name], cls.name) if name in params else p.default
            for name, p in known.items()
        }

    @classmethod
    def check_weights(cls, weights: str | None) -> str | None:
        """The effective weighting: ``weights``, or :attr:`default_weights` for None.

        Raises
        ------
        ParameterError
            For a weighting the method does not have (the message lists the valid ones).
        """
        if weights is None:
            return cls.default_weights
        if weights not in cls.weightings:
            valid = ", ".join(cls.weightings) if cls.weightings else "none (omit weights)"
            raise ParameterError(f"{cls.name}: unknown weights {weights!r}; valid: {valid}")
        return weights

    @classmethod
    def plot_style(cls) -> PlotStyle:
        """:attr:`style`, or the default style derived from the name."""
        return cls.style if cls.style is not None else default_style(cls.name)

    @classmethod
    def has_kernel(cls) -> bool:
        """Whether the method iterates on kernels (:meth:`_kernel_step`)."""
        return cls._kernel_step is not Smoother._kernel_step

    @classmethod
    def has_reference(cls) -> bool:
        """Whether the method has a separate plain numpy :meth:`reference_step`."""
        return cls.reference_step is not Smoother.reference_step

    # -- hooks ---------------------------------------------------------------------------
    def _setup(self) -> None:
        """Precompute what does not depend on the positions (called once)."""

    def _plan(self, iterations: int | None) -> None:
        """Called before each :meth:`run`, :meth:`iterate` (``iterations`` = their count),
        :meth:`step` (None: a series of unknown length) and automatic run (1, then
        :meth:`_replan` as it goes on), so that what depends on the length of a call (the
        explicit filters' vertex numbering) is chosen by the first one."""

    def _replan(self, iterations: int) -> bool:
        """Called by :meth:`run_auto` after each iteration of a run that :meth:`_plan` numbered
        as a short one: renumber ``self._topo`` as a first call of ``iterations`` iterations
        would, if that differs from the input numbering it has, and say whether it did (the
        caller then maps its positions to the new numbering). Default: never."""
        return False

    def _step(self, V: np.ndarray) -> np.ndarray:
        """One iteration: positions (n, 3), a private copy, in; new positions out."""
        raise NotImplementedError(f"{type(self).__name__} defines neither _step nor _kernel_step")

    def _kernel_step(self, X: np.ndarray, out: np.ndarray, work: np.ndarray) -> np.ndarray:
        """One iteration on internal positions ``X`` (n, 3) of ``self._topo``; returns the
        new positions, written into ``out`` or into ``X`` (the engine owns all three arrays;
        ``work`` is scratch). With :attr:`kernel_bounds`, also takes ``parts=`` (None or an
        array to fill with the boxes of the result)."""
        raise NotImplementedError

    def reference_step(self, V: np.ndarray) -> np.ndarray:
        """One iteration in plain numpy/scipy, input numbering (fixed vertices need not be
        put back): the reference of :meth:`_kernel_step`."""
        raise NotImplementedError(f"{self.name} has no separate reference step")

    # -- positions -----------------------------------------------------------------------
    def check_positions(self, V) -> np.ndarray:
        """``V`` as a new (n, 3) float64 array, validated against the smoother's mesh."""
        if V is None:
            return np.array(self.mesh.V, dtype=np.float64)
        X = self.check_shape(V)
        X = np.array(X, dtype=np.float64)
        if not np.isfinite(X).all():
            raise self.non_finite_input(X)
        return X

    def check_shape(self, V) -> np.ndarray:
        """``V`` as an array (not copied where it already is one), its shape checked."""
        X = np.asarray(V, dtype=np.float64)
        if X.shape != self.mesh.V.shape:
            raise MeshValidationError(f"vertices must have shape {self.mesh.V.shape}, got {X.shape}")
        return X

    @staticmethod
    def non_finite_input(X: np.ndarray) -> MeshValidationError:
        """The error for positions ``X`` (n, 3) with a non-finite coordinate (the first)."""
        i = int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])
        return MeshValidationError(f"vertex {i} has a non-finite coordinate {X[i].tolist()}")

    def _unstable(self, i: int) -> SmoothingError:
        return SmoothingError(
            f"{self.name} ({self.weights or 'no weights'}): vertex {i} became non-finite; "
            "the step is unstable for this mesh (try a smaller step size)"
        )

    # -- the iteration engine ------------------------------------------------------------
    def step(self, V=None) -> np.ndarray:
        """One iteration of the method.

        Parameters
        ----------
        V : (n, 3) array_like, optional
            Positions to smooth (default: those of the smoother's mesh); not modified.

        Returns
        -------
        (n, 3) float64 array
            New positions; fixed vertices keep their input positions exactly.

        Raises
        ------
        SmoothingError
            If the step produced a non-finite coordinate.
        """
        self._plan(None)  # steps come in series of unknown length
        return self.run(V, 1)

    def iterate(self, V=None, n: int = 1) -> Iterator[np.ndarray]:
        """Generator of the positions after 1, 2, ..., ``n`` iterations.

        Parameters
        ----------
        V : (n_vertices, 3) array_like, optional
            Start positions (default: those of the smoother's mesh); not modified.
        n : int
            Number of iterations (>= 0).

        Yields
        ------
        (n_vertices, 3) float64 array
            A new array per iteration.
        """
        n = check_iterations(n)
        self._plan(n)
        return self._yield_states(*self._begin(V), n)

    def run(self, V=None, n: int | str = 1) -> np.ndarray:
        """Positions after ``n`` iterations (a copy of ``V`` when ``n == 0``).

        On the kernel path the iterations stay in the internal numbering; the result is
        mapped back (and checked: a non-finite coordinate anywhere on the way stays
        non-finite) once. ``n = "auto"`` chooses the count without a reference mesh
        (:meth:`run_auto`; what it chose is then in :attr:`auto_stop`).
        """
        if isinstance(n, str) and n.strip().lower() == "auto":
            return self.run_auto(V)
        n = check_iterations(n)
        self._plan(n)
        X, start = self._begin(V)
        guard = self._guard(X, start, strided=True)
        states = self._states(X, guard=guard, unchecked=n)
        for _ in range(n):
            X = next(states)
        return self._end(X, last=True, guard=guard)

    def run_auto(self, V=None, *, max_iterations: int | None = None) -> np.ndarray:
        """Positions after an automatically chosen number of iterations (and main parameter).

        The count is chosen from the start positions alone by the discrepancy principle of
        :mod:`meshsmooth.autostop`: the run stops when the RMS normal displacement from the
        start reaches :attr:`auto_stop_factor` times the estimated noise level (or levels
        off first). A method that declares :attr:`auto_parameter` runs so once per
        candidate of that parameter, unless it was given explicitly, and keeps the candidate
        whose residual is the most white (:func:`meshsmooth.autoparam.search`). What was
        chosen is stored as :attr:`auto_stop` (:class:`~meshsmooth.autostop.AutoStop`).

        Parameters
        ----------
        V : (n, 3) array_like, optional
            Start positions (default: those of the smoother's mesh), the noisy mesh.
        max_iterations : int, optional
            Cap (default :data:`meshsmooth.autostop.MAX_AUTO_ITERATIONS`).

        Returns
        -------
        (n, 3) float64 array
        """
        spec = self.auto_parameter
        if spec is None or spec.name in self.given:
            return self._run_auto_count(V, max_iterations)
        from ..autoparam import search

        X, self.auto_stop = search(self, self._start_mesh(V), max_iterations=max_iterations)
        return X

    def _start_mesh(self, V, *, finite: bool = True):
        """The smoother's mesh at the start positions ``V``, validated: a read-only view of
        ``V`` where it is a C-contiguous float64 array (a run copies it once, in
        :meth:`_begin`). ``finite=False``: the coordinates are not checked here, for a
        caller whose :meth:`_begin` checks them before anything reads them."""
        if V is None:
            return self.mesh
        X = np.ascontiguousarray(self.check_shape(V))
        if finite and first_non_finite(X) >= 0:
            raise self.non_finite_input(X)
        return type(self.mesh)._from_checked(X.view(), self.mesh.F, self.mesh.topology,
                                             self.mesh.attributes)

    def _run_auto_count(self, V, max_iterations: int | None) -> np.ndarray:
        """:meth:`run_auto` with the parameters as they are: only the count is chosen."""
        from ..autostop import MAX_AUTO_ITERATIONS, AutoStop, DiscrepancyMonitor

        cap = check_iterations(MAX_AUTO_ITERATIONS if max_iterations is None
                               else max_iterations)
        if self.auto_stop_factor is None:  # the method's own schedule decides
            start = self._start_mesh(V)
            n = min(check_iterations(self.default_iterations or 0), cap)
            monitor = DiscrepancyMonitor(start, 1.0, fixed=self.fixed)
            X = self.run(start.V, n)
            self.auto_stop = AutoStop(iterations=n, criterion="schedule", noise=monitor.noise,
                                      displacement=monitor.displacement(X),
                                      target=monitor.target)
            return X
        start = self._start_mesh(V, finite=False)  # checked by _begin, before the monitor
        # numbered as a run of one iteration would be (most automatic runs are short), and
        # renumbered by _replan once the run has gone on as long as renumbering pays for;
        # only a numbering this run chose itself: one an earlier call built may still be in
        # use by a live iterate() generator
        replannable = self._topo is None
        self._plan(1)
        X, start_box = self._begin(start.V)
        monitor = DiscrepancyMonitor(start, self.auto_stop_factor, fixed=self.fixed,
                                     plateau=self.auto_plateau,
                                     partial=self.auto_partial_step)
        kernel_path = self._topo is not None and self.has_kernel()
        if kernel_path and not self._topo.identity:
            monitor.renumber(self._topo)
        # the state before the last is kept only near the target, where the stop may fall
        # back on it (otherwise a fall-back reruns the iterations): as it is where the next
        # iteration leaves it intact (a new array per iteration on the numpy path; a kernel
        # that keeps its input), else copied into one buffer. The start is the monitor's own.
        in_place = not kernel_path or self.kernel_keeps_input
        previous, kept, criterion, buffer = None, -1, None, None
        # every state is checked with the box of the D pass over every vertex; a sampled
        # monitor reads a few rows only, and the run is then checked as a fixed one is
        boxed = monitor.rows is None
        guard = self._guard(X, start_box, strided=not boxed)
        states = self._states(X, guard=guard, unchecked=True if boxed else None)
        for t in range(1, cap + 1):
            if t == 1:
                previous, kept = monitor.start, 0
            elif monitor.near():
                if not in_place:
                    buffer = np.empty_like(X) if buffer is None else buffer
                    np.copyto(buffer, X)
                previous, kept = (X if in_place else buffer), t - 1
            X = next(states)
            criterion = monitor.update(X)
            if boxed:
                guard.verify(monitor.bounds)
            if criterion is not None:
                break
            if kernel_path and replannable and self._replan(t):  # from the input numbering to the new one
                to_internal = self._topo.to_internal
                X = to_internal(X)
                monitor.renumber(self._topo)
                previous = None if previous is None else to_internal(previous)
                buffer = None
                states = self._states(X, guard=guard, unchecked=True if boxed else None)
        self.auto_stop = monitor.result(criterion)
        n = self.auto_stop.iterations
        if criterion == "partial":  # x(0) + s (x(1) - x(0)): D meets the target
            X = previous + self.auto_stop.fraction * (X - previous)
        elif criterion is not None and n < t:  # the stop fell back one iteration
            if kept != n:
                return self.run(start.V, n)
            X = previous if n > 0 else previous.copy()  # not the monitor's start
            if n > 0 and not boxed:  # a strided check may have skipped that state
                guard.verify(stability.box(X))
        return self._end(X, last=True, guard=guard)  # verified unless the guard is pending

    def _yield_states(self, X: np.ndarray, start, n: int) -> Iterator[np.ndarray]:
        guard = self._guard(X, start)
        states = self._states(X, guard=guard, unchecked=True)
        for _ in range(n):
            yield self._end(next(states), guard=guard)

    def _begin(self, V):
        """Start positions (default: the mesh's), validated, as a new array, and their
        :class:`~meshsmooth.kernels.bounds.Box` (None where no pass computed it); in the
        internal numbering on the kernel path (renumbering, finiteness check and box in one
        pass)."""
        if self._topo is None or not self.has_kernel():
            return self.check_positions(V), None
        if V is None or V is self.mesh.V:  # validated finite when the mesh was made
            return self._topo.to_internal_checked(self.mesh.V)
        V = self.check_shape(V)
        X, start = self._topo.to_internal_checked(V)
        if not start.finite:
            raise self.non_finite_input(V)
        return X, start

    def _guard(self, X: np.ndarray, start, *, strided: bool = False) -> stability.DivergenceGuard:
        """The divergence check of a run from :meth:`_begin`'s ``(X, start)``; ``strided``
        (the schedule of a whole :meth:`run`) on the kernel path only."""
        kernel_path = self._topo is not None and self.has_kernel()
        return stability.DivergenceGuard(self, X, start=start, strided=strided and kernel_path)

    def _end(self, X: np.ndarray, *, last: bool = False,
             guard: stability.DivergenceGuard | None = None) -> np.ndarray:
        """A state of :meth:`_states` as a new array in the input numbering; ``last``: the
        final state of a run, which no later iteration overwrites, is handed over as it is
        where the kernels keep the input numbering (checked, not copied). ``guard``: the
        check of the state, where :meth:`_states` left it to this pass (its box comes from
        the mapping back)."""
        if self._topo is None or not self.has_kernel():
            return X  # a new array per iteration already
        pending = guard is not None and guard.pending
        if last and self._topo.identity:
            Y = X
            if pending:
                guard.verify(stability.box(X))  # raises where X is not finite
            # a guard's state is verified (finite) by now; without one, check it here
            bad = -1 if guard is not None else first_non_finite(X)
        else:
            Y, bad, bounds = self._topo.to_external_checked(X)
            if pending:
                guard.verify(bounds)
        if bad >= 0:
            raise self._unstable(bad)
        return Y

    def _states(self, X: np.ndarray, *, guard: stability.DivergenceGuard,
                unchecked: int | bool | None = None) -> Iterator[np.ndarray]:
        """Endless iterations from the :meth:`_begin` positions ``X`` (which they may
        overwrite); a yielded array may be overwritten by a later iteration.

        ``guard``: the divergence check of the run (strided for a whole :meth:`run`: the
        schedule of :mod:`~meshsmooth.methods.stability`). ``unchecked``, on the kernel path:
        an iteration (``True``: every one) that this generator only counts, whose check the
        caller makes with the box of a pass it makes over the state anyway (mapping it back,
        :meth:`_end`; the automatic stop's discrepancy)."""
        kernel_path = self._topo is not None and self.has_kernel()
        if not kernel_path:
            fixed = self.fixed
            while True:
                Y = np.array(self._step(X.copy()), dtype=np.float64)
                Y[fixed] = X[fixed]
                finite = np.isfinite(Y).all(axis=1)
                if not finite.all():
                    raise self._unstable(int(np.flatnonzero(~finite)[0]))
                X = guard.check(Y)
                yield X
        rows = [] if self.kernel_keeps_fixed else np.flatnonzero(self._topo.movable == 0)
        kept = X[rows] if len(rows) else None
        a, b, work = X, np.empty_like(X), np.empty_like(X)  # pages untouched until written
        # the kernel's box is that of the state only where no row is put back after it
        parts = block_parts(len(X)) if self.kernel_bounds and kept is None else None
        while True:
            out = b if X is a else a
            checked = not (unchecked is True or guard.iteration + 1 == unchecked)
            fused = checked and parts is not None and guard.due()  # the box on the way
            X = (self._kernel_step(X, out, work, parts=parts) if fused
                 else self._kernel_step(X, out, work))
            if kept is not None:
                X[rows] = kept
            if fused:
                guard.advance()
                guard.verify(merge(parts))
            elif checked:
                guard.check(X)
            else:
                guard.advance()
            yield X

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        w = f", weights={self.weights!r}" if self.weights else ""
        return f"{type(self).__name__}({self.name!r}{w}, {args})"


#: The class flags that describe a method's kernel step (:attr:`Smoother.kernel_hooks`).
_KERNEL_PROMISES = ("kernel_bounds", "kernel_keeps_fixed", "kernel_keeps_input")


def _merged_parameters(cls) -> tuple:
    """The parameters a class lists, then those of its bases it does not list again."""
    own = tuple(cls.__dict__.get("parameters", ()))
    for p in own:
        if not isinstance(p, Param):
            raise TypeError(f"{cls.__qualname__}.parameters holds {p!r}, not a Param")
    out, seen = [], set()
    inherited = (p for base in cls.__bases__ for p in getattr(base, "parameters", ()))
    for p in (*own, *inherited):
        if p.name not in seen:
            seen.add(p.name)
            out.append(p)
    return tuple(out)


def _check_auto_parameter(cls) -> None:
    """A declared :attr:`Smoother.auto_parameter` names a parameter of the class, and each
    candidate is a valid value of it."""
    spec = cls.auto_parameter
    known = {p.name: p for p in cls.parameters}
    if getattr(spec, "name", None) not in known:
        raise TypeError(f"{cls.__qualname__}.auto_parameter {spec!r} does not name one of "
                        f"its parameters ({', '.join(known)})")
    for value in spec.grid:
        try:
            known[spec.name].convert(value, cls.name or cls.__qualname__)
        except ParameterError as exc:
            raise TypeError(f"{cls.__qualname__}.auto_parameter: {exc}") from None


def _define(cls) -> None:
    """Record a method class under its name (one class per name; a class defined again at
    the same place, as on reloading a module, replaces the earlier one)."""
    if not isinstance(cls.name, str):
        raise TypeError(f"{cls.__qualname__}.name must be a string, got {cls.name!r}")
    old = DEFINED.get(cls.name)
    if old is not None and _origin(old) != _origin(cls):
        raise TypeError(f"method name {cls.name!r} is defined twice: by {_origin(old)} and "
                        f"by {_origin(cls)}")
    DEFINED[cls.name] = cls


def _origin(cls) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def check_iterations(n) -> int:
    try:
        ok = not isinstance(n, (bool, np.bool_)) and float(n).is_integer() and n >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(f"iterations must be a non-negative integer, got {n!r}")
    return int(n)


def positive(x) -> bool:
    """``x > 0``: the check of step sizes."""
    return x > 0


def negative(x) -> bool:
    """``x < 0``: the check of Taubin's mu."""
    return x < 0
