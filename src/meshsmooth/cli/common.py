"""Helpers shared by the sub-commands."""

from __future__ import annotations

import os


def add_mesh_argument(parser, name: str = "mesh", help: str = "mesh file or built-in model name"):
    parser.add_argument(name, metavar=name.upper(), help=help)


def load_mesh(spec: str):
    """Load a mesh from a path, or build the built-in model of that name.

    A path that exists wins over a model name; an unknown name that is not a file raises
    a one-line error listing the built-in models.
    """
    from .. import models
    from ..errors import MeshFormatError

    if not os.path.exists(spec) and spec in models.names():
        return models.get(spec)
    from ..io import load

    try:
        return load(spec)
    except MeshFormatError as exc:
        if exc.reason != "no such file":
            raise
        raise MeshFormatError(
            spec, f"no such file (built-in models: {', '.join(models.names())})"
        ) from None


def print_table(rows: list[dict], columns: list[str], file=None) -> None:
    """Print dictionaries as an aligned plain-text table."""
    import sys

    file = file or sys.stdout
    cells = [[_fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
              for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths)), file=file)
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)), file=file)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def up_axis(spec: str, given: str | None = None) -> str:
    """The up axis of the renders: ``given``, else ``z`` for built-in models and ``y`` for
    files (the usual convention of scanned and modelled OBJ/PLY meshes)."""
    from .. import models

    if given:
        return given
    return "z" if spec in models.names() and not os.path.exists(spec) else "y"
