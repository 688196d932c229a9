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
    summary = load_mesh(args.mesh).summary()
    if args.json:
        print(json.dumps(summary))
    else:
        width = max(map(len, summary))
        for key, value in summary.items():
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key.replace('_', ' '):<{width}}  {text}")
    return 0
