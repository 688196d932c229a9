"""The configuration of a sweep (a TOML file) and its expansion into tasks.

A task is one method's curve on one noisy mesh, as in ``meshsmooth compare``. Its key is a
stable hash of its full description (mesh content hash, noise, seed, method, parameters,
maximum iterations, meshsmooth version), so that a rerun recognizes finished work.

Format
------
.. code-block:: toml

    max_iterations = 150
    meshes = ["cad-part", "meshes/"]     # built-in names, files, or folders of mesh files
    pairs = ["$MESHES/pairs/Fandisk0.3"] # noisy/clean pairs: folders holding original.* and
                                         # noisy.*, or tables {reference = ..., noisy = ...}

    [noise]
    sigma = [0.2, 0.3]                   # in mean edge lengths
    direction = "normal"                 # or "random", or both: ["normal", "random"]
    fraction = 1.0
    kind = "gaussian"                    # or "impulsive"
    seeds = [0, 1, 2]

    [[methods]]                          # or: methods = "all"
    name = "taubin"
    weights = ["uniform", "cotangent"]   # default: the method's default weighting
    params = { lam = [0.5, 0.6307] }     # a grid: every combination is a task

    [params.mcf]                         # fixed parameters of every task of a method,
    preserve_volume = true               # as --param mcf.preserve_volume=true elsewhere

A pair's noise is given, so it makes one task per method variant (its noise fields read
``sigma = 0``, ``direction = kind = "given"``, ``seed = 0``). Environment variables in paths
(``$NAME`` or ``${NAME}``) are expanded. Relative paths are taken relative to the folder of
the configuration file and stored as absolute paths, so that worker processes load the meshes themselves wherever they run (the
task key uses only the file name and the content hash, so it does not depend on the folder).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..errors import MeshsmoothError

__all__ = ["SweepConfigError", "Task", "SweepConfig", "load_config", "MESH_SUFFIXES",
           "NOISE_REGIONS"]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off")
_TOP_KEYS = {"max_iterations", "meshes", "pairs", "noise", "methods", "params"}
_NOISE_KEYS = {"sigma", "direction", "fraction", "kind", "seeds"}
_METHOD_KEYS = {"name", "weights", "params"}
_OPTIONAL_FIELDS = ("region", "min_iterations", "extend_to", "noisy", "noisy_hash")
_PAIR_KEYS = {"reference", "noisy"}
#: The file stems of a pair folder: the clean reference and the noisy mesh.
PAIR_STEMS = ("original", "noisy")

#: Named noise regions of a task: name -> function of the (n, 3) positions giving the mask
#: of the vertices that may be corrupted.
NOISE_REGIONS = {"upper-half": lambda V: V[:, 2] > 0.0}


class SweepConfigError(MeshsmoothError):
    """A sweep configuration that cannot be used."""


@dataclass(frozen=True)
class Task:
    """One method's curve on one noisy mesh.

    Attributes
    ----------
    mesh : str
        A mesh file path or a built-in model name.
    mesh_hash : str
        SHA-256 of the mesh's vertex and face arrays.
    sigma, direction, fraction, kind, seed
        The noise (see :func:`meshsmooth.add_noise`).
    method, weights : str
    params : tuple of (name, value)
        Method parameters, sorted by name.
    max_iterations : int
    region : str, optional
        A named noise region (:data:`NOISE_REGIONS`; None: the whole mesh).
    min_iterations, extend_to : int, optional
        Passed to :func:`~meshsmooth.study.protocol.run_curve` (None: its defaults).
    noisy, noisy_hash : str, optional
        A given noisy mesh file (a pair: ``mesh`` is then its clean reference, and the noise
        fields are not used) and the SHA-256 of its arrays.
    keep_shown : bool
        Keep the meshes at the iterations a figure shows (τ and 5τ,
        :func:`~meshsmooth.study.protocol.shown_iterations`) in the task's row, so that the
        figures need no rerun. It does not change the result: it is not part of
        :meth:`description` or the key.

    The optional fields enter :meth:`description` (and the key) only when set, so the keys
    of tasks without them do not change.
    """

    mesh: str
    mesh_hash: str
    sigma: float
    direction: str
    fraction: float
    kind: str
    seed: int
    method: str
    weights: str | None
    params: tuple
    max_iterations: int
    region: str | None = None
    min_iterations: int | None = None
    extend_to: int | None = None
    noisy: str | None = None
    noisy_hash: str | None = None
    keep_shown: bool = False

    @property
    def label(self) -> str:
        """As :func:`meshsmooth.study.protocol.variant_label`: ``taubin (cotangent) [lam=0.5]``."""
        from .protocol import variant_label

        return variant_label(self.method, self.weights, dict(self.params))

    def description(self) -> dict:
        """Everything that determines the task's result, as plain JSON types."""
        from .. import __version__

        d = {k: v for k, v in asdict(self).items()
             if (v is not None or k not in _OPTIONAL_FIELDS) and k != "keep_shown"}
        d["params"] = dict(self.params)
        d["mesh"] = Path(self.mesh).name if Path(self.mesh).suffix else self.mesh
        if self.noisy is not None:  # a pair is named by its folder and files
            d["mesh"] = f"{Path(self.mesh).parent.name}/{Path(self.mesh).name}"
            d["noisy"] = f"{Path(self.noisy).parent.name}/{Path(self.noisy).name}"
        d["meshsmooth_version"] = __version__
        return d

    @property
    def key(self) -> str:
        """Stable hash of :meth:`description` (hex, 32 characters)."""
        text = json.dumps(self.description(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass
class SweepConfig:
    """A parsed sweep configuration; :attr:`tasks` is the full expansion."""

    path: Path | None
    meshes: list
    tasks: list
    pairs: list = None

    @property
    def inputs(self) -> list[str]:
        """Every file the sweep reads: meshes, and both files of every pair."""
        return [*self.meshes, *(f for pair in self.pairs or () for f in pair)]


def mesh_hash(mesh) -> str:
    """SHA-256 of a mesh's vertex and face arrays (little-endian float64 / int64)."""
    h = hashlib.sha256()
    h.update(mesh.V.astype("<f8").tobytes())
    h.update(mesh.F.astype("<i8").tobytes())
    return h.hexdigest()


def _number(value, what, *, low=None, high=None) -> float:
    """A finite number >= low (and <= high, given with low), or SweepConfigError naming the
    key."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and (low is None or value >= low) and (high is None or value <= high):
        return float(value)
    if high is not None:
        bounds = f" in [{low:g}, {high:g}]"
    else:
        bounds = "" if low is None else f" >= {low:g}"
    raise SweepConfigError(f"{what} must be a number{bounds}, got {value!r}")


def _whole(value, what, *, low=None) -> int:
    """A whole number (an integer, or a float with no fraction) >= low, or SweepConfigError."""
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and float(value).is_integer())
    if ok and (low is None or value >= low):
        return int(value)
    bound = "" if low is None else f" >= {low}"
    raise SweepConfigError(f"{what} must be a whole number{bound}, got {value!r}")


def _as_list(value, what):
    if isinstance(value, list):
        if not value:
            raise SweepConfigError(f"{what} is an empty list")
        return value
    return [value]


def _path(entry: str, base: Path) -> Path:
    """``entry`` with its environment variables expanded, relative to ``base``, resolved."""
    p = Path(os.path.expandvars(entry))
    return (p if p.is_absolute() else base / p).resolve()


def _pair_file(folder: Path, stem: str, where: str) -> str:
    found = sorted(f for f in folder.iterdir()
                   if f.stem == stem and f.suffix.lower() in MESH_SUFFIXES)
    if not found:
        raise SweepConfigError(f"{where}: folder {folder.name!r} holds no {stem} mesh "
                               f"({stem}.obj, .ply, .stl or .off)")
    return str(found[0])


def _resolve_pairs(entries, base: Path) -> list[tuple[str, str]]:
    """(reference, noisy) file paths of the ``pairs`` entries."""
    out = []
    for i, entry in enumerate(_as_list(entries, "pairs")):
        where = f"pairs[{i}]"
        if isinstance(entry, str):
            p = _path(entry, base)
            if not p.is_dir():
                raise SweepConfigError(f"{where}: {entry!r} is not a folder")
            out.append(tuple(_pair_file(p, stem, where) for stem in PAIR_STEMS))
            continue
        if not isinstance(entry, dict) or set(entry) != _PAIR_KEYS:
            raise SweepConfigError(f"{where} must be a folder or a table with 'reference' "
                                   f"and 'noisy', got {entry!r}")
        files = []
        for key in ("reference", "noisy"):
            p = _path(str(entry[key]), base)
            if not p.is_file():
                raise SweepConfigError(f"{where}.{key}: {entry[key]!r} is not a file")
            files.append(str(p))
        out.append(tuple(files))
    return out


def _resolve_meshes(entries, base: Path) -> list[str]:
    from .. import models

    out = []
    for entry in _as_list(entries, "meshes"):
        if not isinstance(entry, str):
            raise SweepConfigError(f"meshes: {entry!r} is not a string")
        p = _path(entry, base)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in MESH_SUFFIXES)
            if not files:
                raise SweepConfigError(f"meshes: folder {entry!r} holds no mesh files")
            out.extend(str(f) for f in files)
        elif p.is_file():
            out.append(str(p))
        elif entry in models.names():
            out.append(entry)
        else:
            raise SweepConfigError(
                f"meshes: {entry!r} is neither a file, a folder nor a built-in model "
                f"({', '.join(models.names())})"
            )
    return out


def _fixed_params(table) -> dict[str, dict]:
    """The ``[params.METHOD]`` tables, validated by the methods' parameter definitions."""
    from ..methods.base import ParameterError
    from ..methods.registry import check_method_params

    if not isinstance(table, dict):
        raise SweepConfigError(f"params must be a table of [params.METHOD] tables, got {table!r}")
    try:
        return check_method_params(table)
    except ParameterError as exc:
        raise SweepConfigError(f"params: {exc}") from None


def _with_fixed(variants, fixed: dict) -> list[tuple[str, str | None, tuple]]:
    """Each variant's grid parameters completed by its method's fixed ones."""
    out = []
    for name, w, params in variants:
        given = dict(params)
        both = sorted(set(given) & set(fixed.get(name, {})))
        if both:
            raise SweepConfigError(f"{name}: parameter {both[0]!r} is both in [params.{name}] "
                                   "and in a methods entry")
        out.append((name, w, tuple(sorted({**fixed.get(name, {}), **given}.items()))))
    return out


def _method_variants(methods) -> list[tuple[str, str | None, tuple]]:
    from ..methods import registry
    from ..methods.base import ParameterError

    if methods == "all" or methods is None:
        return [(m, w, ()) for m, w in registry.default_variants()]
    out = []
    for i, spec in enumerate(_as_list(methods, "methods")):
        if not isinstance(spec, dict):
            where = f"methods[{i}]" if isinstance(methods, list) else "methods"
            raise SweepConfigError(f"{where} must be a table with a 'name' (or methods = "
                                   f"\"all\"), got {spec!r}")
        if "name" not in spec:
            raise SweepConfigError(f"methods[{i}] needs a 'name'")
        extra = set(spec) - _METHOD_KEYS
        if extra:
            raise SweepConfigError(f"methods[{i}]: unknown keys {', '.join(sorted(extra))}")
        name = spec["name"]
        try:
            info = registry.get(name)
        except ParameterError as exc:
            raise SweepConfigError(f"methods[{i}]: {exc}") from None
        weights = _as_list(spec.get("weights", info.default_weights), f"methods[{i}].weights")
        grid = spec.get("params", {})
        if not isinstance(grid, dict):
            raise SweepConfigError(f"methods[{i}].params must be a table")
        names = sorted(grid)
        values = [_as_list(grid[n], f"methods[{i}].params.{n}") for n in names]
        for combo in itertools.product(*values):
            params = tuple(zip(names, combo))
            for w in weights:
                try:  # every value through the method's own Param, before any task runs
                    registry.check_params(info, dict(params), weights=w)
                except ParameterError as exc:
                    raise SweepConfigError(f"methods[{i}]: {exc}") from None
                out.append((name, w, params))
    return out


def load_config(path) -> SweepConfig:
    """Read a sweep configuration file and expand it into tasks.

    Raises
    ------
    SweepConfigError
        For a file that is not valid TOML, an unknown key, method, weighting, parameter or
        mesh, or an empty list; the message names the file and the offending entry.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise SweepConfigError(f"{path}: is a folder, not a configuration file") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepConfigError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SweepConfigError(f"{path}: not UTF-8 text") from None
    try:
        return config_from_dict(doc, base=path.parent, path=path)
    except SweepConfigError as exc:
        raise SweepConfigError(f"{path}: {exc}") from None


def config_from_dict(doc: dict, *, base=Path("."), path=None) -> SweepConfig:
    """Expand a configuration given as a dictionary (the parsed TOML)."""
    from ..models import resolve

    extra = set(doc) - _TOP_KEYS
    if extra:
        raise SweepConfigError(f"unknown keys {', '.join(sorted(extra))}")
    if "meshes" not in doc and "pairs" not in doc:
        raise SweepConfigError("'meshes' is missing")
    if not isinstance(doc.get("noise", {}), dict):
        raise SweepConfigError(f"noise must be a table, got {doc['noise']!r}")
    noise = dict(doc.get("noise", {}))
    extra = set(noise) - _NOISE_KEYS
    if extra:
        raise SweepConfigError(f"noise: unknown keys {', '.join(sorted(extra))}")
    sigmas = [_number(s, "noise.sigma", low=0.0)
              for s in _as_list(noise.get("sigma", 0.3), "noise.sigma")]
    seeds = [_whole(s, "noise.seeds", low=0) for s in _as_list(noise.get("seeds", 0), "noise.seeds")]
    directions = _as_list(noise.get("direction", "normal"), "noise.direction")
    kind = noise.get("kind", "gaussian")
    fraction = _number(noise.get("fraction", 1.0), "noise.fraction", low=0.0, high=1.0)
    for direction in directions:
        if direction not in ("normal", "random"):
            raise SweepConfigError(f"noise.direction must be 'normal' or 'random', "
                                   f"got {direction!r}")
    if kind not in ("gaussian", "impulsive"):
        raise SweepConfigError(f"noise.kind must be 'gaussian' or 'impulsive', got {kind!r}")
    max_iterations = _whole(doc.get("max_iterations", 200), "max_iterations", low=1)

    meshes = _resolve_meshes(doc["meshes"], Path(base)) if "meshes" in doc else []
    pairs = _resolve_pairs(doc["pairs"], Path(base)) if "pairs" in doc else []
    fixed = _fixed_params(doc.get("params", {}))
    variants = _with_fixed(_method_variants(doc.get("methods", "all")), fixed)
    hashes = {m: mesh_hash(resolve(m)) for m in {*meshes, *(f for p in pairs for f in p)}}
    tasks = [
        Task(ref, hashes[ref], 0.0, "given", 1.0, "given", 0, method, w, params,
             max_iterations, noisy=noisy, noisy_hash=hashes[noisy])
        for ref, noisy in pairs for method, w, params in variants
    ] + [
        Task(m, hashes[m], s, direction, fraction, kind, seed, method, w, params, max_iterations)
        for seed in seeds for m in meshes for s in sigmas for direction in directions
        for method, w, params in variants
    ]  # seeds outermost: a sweep stopped early has covered every mesh and noise level
    keys = {}
    for t in tasks:
        keys.setdefault(t.key, t)
    return SweepConfig(Path(path) if path else None, meshes, list(keys.values()), pairs)
