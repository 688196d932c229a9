"""``meshsmooth methods [--json]``: the smoothing methods, their weightings and parameters."""

from __future__ import annotations

import json

from .common import add_command


def register(sub) -> None:
    p = add_command(sub, "methods", func=run,
                    help="list the smoothing methods and their parameters",
                    example="meshsmooth methods --json")
    p.add_argument("--json", action="store_true", help="print the registry as JSON")


def run(args) -> int:
    from ..methods import registry

    entries = registry.describe()
    if args.json:
        print(json.dumps({"methods": entries, "default_variants": registry.default_variants()},
                         indent=2))
        return 0
    width = max(len(p["name"]) + len(repr(p["default"])) for e in entries for p in e["parameters"])
    for entry in entries:
        print(f"{entry['name']}: {entry['summary']}")
        if entry["weightings"]:
            weights = ", ".join(entry["weightings"])
            print(f"  weights: {weights} (default {entry['default_weights']})")
        for p in entry["parameters"]:
            setting = f"{p['name']}={p['default']!r}"
            stable = f" [stable: {p['stable']}]" if "stable" in p else ""
            print(f"  {setting:<{width + 1}}  {p['doc']}{stable}")
        if entry.get("stability"):
            print(f"  stable: {entry['stability']}")
        if entry.get("auto_parameter"):
            spec = entry["auto_parameter"]
            print(f"  --iterations auto chooses {spec['name']} among "
                  f"{', '.join(f'{v:g}' for v in spec['candidates'])} (unless given)")
    return 0
