"""The registry of smoothing methods: name -> class, parameters, weightings, description.

A method is found, not listed: the registry holds every :class:`~meshsmooth.methods.base.Smoother`
subclass that states its own non-empty ``name``, from

* the modules of the package :mod:`meshsmooth.methods` (all imported on first use);
* the entry points of the group ``meshsmooth.methods`` of the installed distributions (each
  names a Smoother subclass or a module defining some);
* any other module that defines one (a script, a test): defining the class registers it.

The paper's five methods come first, in the paper's order of presentation (:data:`ORDER`);
the others follow in the order they were found. ``docs/extending.md`` walks through adding one.

Examples
--------
>>> from meshsmooth.methods import registry
>>> registry.names()[:5]
['laplacian', 'taubin', 'bilaplacian', 'mcf', 'normal-mean']
>>> registry.default_variants()[:3]
[('laplacian', 'uniform'), ('taubin', 'uniform'), ('taubin', 'inverse-distance')]
>>> registry.get("gauss")
Traceback (most recent call last):
...
meshsmooth.methods.base.UnknownMethodError: unknown method 'gauss'; valid: laplacian, ...
"""

from __future__ import annotations

import importlib
import pkgutil
import warnings

from .base import DEFINED, ParameterError, Smoother, UnknownMethodError
from .style import PlotStyle, default_style

__all__ = [
    "ENTRY_POINT_GROUP",
    "ORDER",
    "names",
    "get",
    "methods",
    "describe",
    "check_params",
    "check_method_params",
    "parse_param_options",
    "check_variant",
    "style",
    "default_variants",
    "all_variants",
    "register",
    "unregister",
]

#: The entry point group through which installed distributions add methods.
ENTRY_POINT_GROUP = "meshsmooth.methods"

#: Names listed first, in the paper's order of presentation; the other methods follow by name.
ORDER = ("laplacian", "taubin", "bilaplacian", "mcf", "normal-mean")

# modules of meshsmooth.methods that define no method
_NOT_METHODS = {"base", "registry", "style"}
_discovered = False


def _discover() -> None:
    """Import the package's method modules and load the entry points (once)."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    package = importlib.import_module(__package__)
    for info in pkgutil.iter_modules(package.__path__):
        if info.name not in _NOT_METHODS and not info.name.startswith("_"):
            importlib.import_module(f"{__package__}.{info.name}")
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break the rest
            warnings.warn(f"method plug-in {ep.name!r} ({ep.value}) cannot be loaded: "
                          f"{type(exc).__name__}: {exc}", stacklevel=2)
            continue
        if isinstance(obj, type) and issubclass(obj, Smoother) and obj.name:
            register(obj)


def methods() -> dict[str, type[Smoother]]:
    """Name -> class of every method, in registry order."""
    _discover()
    first = [DEFINED[n] for n in ORDER if n in DEFINED]
    # the others by name, so that the order does not depend on which modules were imported first
    rest = sorted((cls for n, cls in DEFINED.items() if n not in ORDER), key=lambda c: c.name)
    return {cls.name: cls for cls in first + rest}


def names() -> list[str]:
    """Names of the methods."""
    return list(methods())


def get(name) -> type[Smoother]:
    """The class of method ``name`` (a Smoother subclass is returned as it is).

    Raises
    ------
    UnknownMethodError
        For an unknown name (a :class:`ParameterError` and a ``KeyError``); the message lists
        the valid ones.
    """
    if isinstance(name, type) and issubclass(name, Smoother):
        return name
    found = methods()
    if isinstance(name, str) and name in found:
        return found[name]
    raise UnknownMethodError(f"unknown method {name!r}; valid: {', '.join(found)}")


def register(cls: type[Smoother]) -> type[Smoother]:
    """Add a method class (defining a subclass with a ``name`` already does); returns it."""
    if not (isinstance(cls, type) and issubclass(cls, Smoother) and cls.name):
        raise TypeError(f"{cls!r} is not a Smoother subclass with a name")
    DEFINED[cls.name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove a method (for tests and interactive sessions); an unknown name is ignored."""
    DEFINED.pop(getattr(name, "name", name), None)


def check_params(method, params: dict | None = None, *, weights=None,
                 allow_unstable: bool = False) -> dict:
    """Validate a method's weighting and parameters before any work; the effective parameters.

    The one check shared by the API, the command line and the sweep configuration: each
    value is converted and checked by the method's own :class:`~meshsmooth.methods.base.Param`.

    Parameters
    ----------
    method : str or Smoother subclass
    params : dict, optional
        Parameter values (Python values or command-line strings).
    weights : str, optional
    allow_unstable : bool
        Accept values outside the method's stable ranges (:mod:`.stability`).

    Returns
    -------
    dict
        Every parameter, defaults filled in, values converted.

    Raises
    ------
    ParameterError
        For an unknown method, weighting or parameter, or an invalid or (without
        ``allow_unstable``) unstable value.

    Examples
    --------
    >>> check_params("taubin", {"lam": "0.5"})["lam"]
    0.5
    >>> check_params("taubin", {"lam": -1})
    Traceback (most recent call last):
    ...
    meshsmooth.methods.base.ParameterError: taubin: parameter 'lam' must be a finite number > 0, got -1
    """
    from .stability import check_parameters

    cls = get(method)
    cls.check_weights(weights)
    resolved = cls.resolve_params(dict(params or {}))
    check_parameters(cls, resolved, allow_unstable=allow_unstable)
    return resolved


def check_variant(method, weights=None) -> tuple[str, str | None]:
    """``(name, effective weights)`` of a variant, both checked (:class:`ParameterError`)."""
    cls = get(method)
    return cls.name, cls.check_weights(weights)


def style(method) -> PlotStyle:
    """How figures draw ``method``: its class's style, or the default of the name for a name
    no method has (so that figures of stored results never fail on a method not installed)."""
    try:
        return get(method).plot_style()
    except ParameterError:
        return default_style(str(method))


def describe(name: str | None = None):
    """JSON-ready description of one method, or a list of all of them.

    Each entry has ``name``, ``summary`` (one line), ``reference`` (the article),
    ``weightings`` (supported edge weights), ``default_weights``, ``parameters`` (name, kind,
    default and meaning of each, and ``stable``: its stable range where one is declared),
    ``stability`` (a joint stability condition, or ``""``), ``style`` (marker, symbol, label, colour), ``kernel``
    (whether it iterates on kernels), ``module`` (where the class is defined) and
    ``auto_parameter`` (the parameter ``iterations="auto"`` chooses and its candidates, or
    None).
    """
    if name is None:
        return [describe(n) for n in names()]
    cls = get(name)
    s = cls.plot_style()
    return {
        "name": cls.name,
        "summary": cls.summary,
        "reference": cls.reference,
        "weightings": list(cls.weightings),
        "default_weights": cls.default_weights,
        "parameters": [p.describe() for p in cls.parameters],
        "stability": getattr(cls, "stability_note", ""),
        "style": {"marker": s.marker, "symbol": s.symbol, "label": s.label, "color": s.color},
        "kernel": cls.has_kernel(),
        "module": cls.__module__,
        "auto_parameter": None if cls.auto_parameter is None else {
            "name": cls.auto_parameter.name, "candidates": list(cls.auto_parameter.grid)},
    }


def default_variants() -> list[tuple[str, str | None]]:
    """The (method, weights) pairs the study runs by default.

    Every method with its ``study_weightings`` (default: its default weighting); Taubin runs
    with each of its three weightings (the paper picks the best of them per model).
    """
    out = []
    for cls in methods().values():
        ws = cls.study_weightings if cls.study_weightings is not None else (cls.default_weights,)
        out.extend((cls.name, w) for w in ws)
    return out


def all_variants() -> list[tuple[str, str | None]]:
    """Every (method, weights) pair the methods support."""
    return [(cls.name, w) for cls in methods().values() for w in (cls.weightings or (None,))]


def check_method_params(method_params) -> dict[str, dict]:
    """Validate parameters given per method (``--param`` options, a sweep's
    ``[params.METHOD]`` tables) before any work, through :func:`check_params`.

    Parameters
    ----------
    method_params : dict
        ``{method: {name: value}}``; values may be command-line strings.

    Returns
    -------
    dict
        The same mapping with every value converted (``"0.5"`` -> ``0.5``); only the given
        parameters, not the defaults.

    Raises
    ------
    ParameterError
        For an unknown method or parameter, or an invalid value (the message names them).

    Examples
    --------
    >>> check_method_params({"taubin": {"lam": "0.5"}})
    {'taubin': {'lam': 0.5}}
    """
    out = {}
    for method, params in dict(method_params or {}).items():
        if not isinstance(params, dict):
            raise ParameterError(f"{method}: parameters must be a table of name = value, "
                                 f"got {params!r}")
        resolved = check_params(method, params)
        out[method] = {k: resolved[k] for k in params}
    return out


def parse_param_options(items) -> dict[str, dict]:
    """``--param METHOD.NAME=VALUE`` options (repeatable) as validated ``{method: {name:
    value}}`` (see :func:`check_method_params`).

    Examples
    --------
    >>> parse_param_options(["taubin.lam=0.5", "mcf.preserve_volume=true"])
    {'taubin': {'lam': 0.5}, 'mcf': {'preserve_volume': True}}
    """
    given: dict[str, dict] = {}
    for item in items or ():
        key, eq, value = item.partition("=")
        method, dot, name = key.strip().partition(".")
        if not (eq and dot and method and name.strip()):
            raise ParameterError(f"--param expects METHOD.NAME=VALUE, got {item!r}")
        given.setdefault(method, {})[name.strip()] = value.strip()
    return check_method_params(given)


def __getattr__(name: str):
    if name == "METHODS":  # the former name -> class table
        return methods()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
