"""The automatic stop measured at a sample of the vertices against the stop measured at every
vertex: the count each chooses, and E_n at it, per method and noise.

Above :data:`meshsmooth.autostop.SAMPLED_ABOVE` vertices the stop estimates the noise and
D(t) at :data:`~meshsmooth.autostop.SAMPLE_SIZE` vertices. This command runs
``Smoother.run(V, "auto")`` on the benchmark bunny noised at σ ∈ {0.2, 0.3} mean edge
lengths (along the normals and in random directions, one seed) both ways, and prints one row
per case: iterations (and the fraction of a partial first step), the parameter chosen, E_n
against the clean bunny, and E_n(sampled) / E_n(every vertex).

    MESHSMOOTH_SHARED_MESHES=path/to/meshes python -m benchmarks.sampled_stop \\
        [--level 1] [--methods all] [--output FILE]

At ``--level 0`` (the bunny itself, 34,834 vertices, below the threshold) the threshold and
the sample are lowered to 10,000 and 4,096 vertices, so that every method, the slow
denoisers too, is checked in minutes; the sample's errors are then twice those of the
default sample (4,096 against 16,384 vertices).
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path

import numpy as np

from .meshes import subdivided
from .report import publish

__all__ = ["compare", "sampling", "EVERY_VERTEX", "main"]

#: (sigma, direction) of the noisy meshes
NOISE = ((0.2, "normal"), (0.2, "random"), (0.3, "normal"), (0.3, "random"))


@contextlib.contextmanager
def sampling(above: int, size: int | None = None):
    """The automatic stop's sampling threshold (:data:`meshsmooth.autostop.SAMPLED_ABOVE`)
    and sample size set to ``above`` and ``size`` (unchanged where None) for the block, then
    restored: ``sampling(EVERY_VERTEX)`` measures every vertex whatever the mesh."""
    from meshsmooth import autostop

    before = autostop.SAMPLED_ABOVE, autostop.SAMPLE_SIZE
    autostop.SAMPLED_ABOVE = above
    autostop.SAMPLE_SIZE = before[1] if size is None else size
    try:
        yield
    finally:
        autostop.SAMPLED_ABOVE, autostop.SAMPLE_SIZE = before


#: A threshold no mesh reaches: :func:`sampling` then measures every vertex.
EVERY_VERTEX = 2**62


def compare(level: int, methods, *, seed: int = 1) -> list[dict]:
    """One row per (noise, method): the stop at every vertex against the sampled one."""
    import meshsmooth as ms
    from meshsmooth import autostop
    from meshsmooth.metrics import Reference

    clean = subdivided("full", level)
    reference = Reference(clean)
    lowered = clean.n_vertices <= autostop.SAMPLED_ABOVE
    sampled = (10_000, 4096) if lowered else (autostop.SAMPLED_ABOVE, autostop.SAMPLE_SIZE)
    rows = []
    for sigma, direction in NOISE:
        noisy = ms.add_noise(clean, sigma=sigma, seed=seed, direction=direction)
        for method in methods:
            row = {"n_vertices": clean.n_vertices, "sigma": sigma,
                   "direction": direction, "method": method}
            for mode, setting in (("every", (EVERY_VERTEX,)), ("sampled", sampled)):
                with sampling(*setting):
                    sm = ms.smoother(noisy, method)
                    X = sm.run(noisy.V, "auto")
                stop = sm.auto_stop
                row[mode] = {"iterations": stop.iterations, "fraction": stop.fraction,
                             "parameters": dict(stop.parameters),
                             "E_n": reference.metrics(noisy.with_vertices(X))["E_n"]}
            rows.append(row)
    return rows


def _count(stop: dict) -> str:
    text = str(stop["iterations"]) if stop["fraction"] == 1.0 else \
        f"{stop['fraction']:.3g} of {stop['iterations']}"
    chosen = ", ".join(f"{k}={v:g}" for k, v in stop["parameters"].items())
    return f"{text} ({chosen})" if chosen else text


def table(rows: list[dict], command: str) -> str:
    ratios = np.array([r["sampled"]["E_n"] / r["every"]["E_n"] for r in rows])
    same = sum(r["sampled"]["iterations"] == r["every"]["iterations"] for r in rows)
    lines = ["| vertices | σ | direction | method | every vertex: iterations | E_n | "
             "sampled: iterations | E_n | E_n sampled / every |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a, b = r["every"], r["sampled"]
        lines.append(f"| {r['n_vertices']} | {r['sigma']} | {r['direction']} | {r['method']} | "
                     f"{_count(a)} | {a['E_n']:.5g} | {_count(b)} | {b['E_n']:.5g} | "
                     f"{b['E_n'] / a['E_n']:.4f} |")
    lines += ["", f"{len(rows)} cases: the same count in {same}; E_n(sampled) / E_n(every "
              f"vertex) median {np.median(ratios):.4f}, from {ratios.min():.4f} to "
              f"{ratios.max():.4f}, 90th percentile {np.percentile(ratios, 90):.4f}. "
              f"Load average at the end {os.getloadavg()[0]:.2f}. Made by `{command}`."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.sampled_stop",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--level", type=int, default=1,
                        help="subdivisions of the bunny (0: 35k, 1: 139k, 2: 556k vertices)")
    parser.add_argument("--methods", default="all", help="comma-separated, or all")
    parser.add_argument("--output", type=Path)
    args = parser.parse_args(argv)
    import meshsmooth as ms

    methods = (ms.methods.registry.names() if args.methods == "all"
               else args.methods.split(","))
    text = table(compare(args.level, methods),
                 f"python -m benchmarks.sampled_stop --level {args.level} "
                 f"--methods {args.methods}")
    publish(text, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
