"""``meshsmooth info MESH [--json]``: counts, defects and sizes of a mesh."""

from __future__ import annotations

import json

from .common import add_mesh_argument, load_mesh


def register(sub) -> None:
    p = sub.add_parser("info", help="describe a mesh: counts, boundaries, defects, sizes")
    add_mesh_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    import math
    import warnings

    import numpy as np

    mesh = load_mesh(args.mesh)
    with np.errstate(over="ignore", invalid="ignore"):
        summary = mesh.summary()
    if not all(math.isfinite(v) for v in summary.values() if isinstance(v, float)):
        warnings.warn(f"{args.mesh}: coordinates up to {np.abs(mesh.V).max():.3g} overflow "
                      "float64 in the edge lengths and sizes", stacklevel=1)
    if args.json:  # strict JSON: an overflowed size is null
        print(json.dumps({k: None if isinstance(v, float) and not math.isfinite(v) else v
                          for k, v in summary.items()}, allow_nan=False))
    else:
        width = max(map(len, summary))
        for key, value in summary.items():
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key.replace('_', ' '):<{width}}  {text}")
    return 0
