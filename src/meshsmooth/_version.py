"""The version of meshsmooth, from one source: the ``version`` of ``pyproject.toml``.

An installed meshsmooth (also an editable install) reads it from its distribution's
metadata (:func:`importlib.metadata.version`), which the build copies from
``pyproject.toml``. A source tree used without an install (``PYTHONPATH=src``) with no
metadata at all reads ``pyproject.toml`` itself, two folders above the package.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["version"]

#: The version when neither the metadata nor ``pyproject.toml`` can be found.
UNKNOWN = "0+unknown"


def version() -> str:
    """The version string of meshsmooth (e.g. ``"0.1.0"``)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as metadata_version

    try:
        return metadata_version("meshsmooth")
    except PackageNotFoundError:
        return _from_pyproject(Path(__file__).resolve().parents[2] / "pyproject.toml")


def _from_pyproject(path: Path) -> str:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    try:
        with open(path, "rb") as fh:
            project = tomllib.load(fh).get("project", {})
    except (OSError, ValueError):
        return UNKNOWN
    return str(project.get("version", UNKNOWN)) if project.get("name") == "meshsmooth" else UNKNOWN
