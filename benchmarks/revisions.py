"""Two revisions of meshsmooth timed in one process: is this one slower than an earlier one?

On a shared machine two processes started a minute apart can differ by 5 to 10 % for the
same code (load, memory placement), which is as much as the regressions worth finding. This
command therefore imports an earlier revision beside the working tree, in the same process
(its package extracted with ``git archive`` into a temporary folder under another name,
``meshsmooth_<rev>``: its modules import each other by relative imports, and the absolute
module paths of its lazy top-level names are rewritten to the copy, which is checked), and times
the same calls of both interleaved, run after run, which of the two goes first alternating.

    python -m benchmarks.revisions 8c471cd [--size full] [--repeats 21]

Timed per revision, at the benchmark's main size (556k vertices for ``full``): the
explicit filters' ``Smoother.run(V, n)`` (per iteration, the call's set-up, checks and
mapping back shared by the ``n``; :data:`CASES`) and a one-shot
``smooth(V, F, method, iterations=10)`` (the whole call, smoother built). The table is printed in Markdown with the load averages.
The earlier revision compiles its kernels in the temporary folder first (10 to 40 s).
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from .meshes import SIZES, levels, subdivided
from .report import publish

__all__ = ["load_revision", "cases", "main"]

_TAUBIN = {"lam": 0.5, "mu": -0.53}

#: (label, method, weights, parameters, iterations, one_shot) of the timed calls
CASES = (
    ("uniform laplacian run(V, 50)", "laplacian", "uniform", {"lam": 0.5}, 50, False),
    ("uniform taubin run(V, 50)", "taubin", "uniform", _TAUBIN, 50, False),
    ("cotangent taubin run(V, 25)", "taubin", "cotangent", _TAUBIN, 25, False),
    ("uniform bilaplacian run(V, 50)", "bilaplacian", "uniform", {}, 50, False),
    ("uniform taubin smooth(10), one-shot", "taubin", "uniform", _TAUBIN, 10, True),
)


def load_revision(rev: str, folder: Path):
    """Import the package ``src/meshsmooth`` of git revision ``rev`` as ``meshsmooth_<rev>``
    from a copy extracted into ``folder``; returns the module."""
    root = Path(__file__).resolve().parent.parent
    name = "meshsmooth_" + "".join(c if c.isalnum() else "_" for c in rev)
    archive = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", rev,
                              "src/meshsmooth"], check=True, capture_output=True).stdout
    target = folder / "src"
    with tempfile.TemporaryFile() as f:
        f.write(archive)
        f.seek(0)
        with tarfile.open(fileobj=f) as tar:
            tar.extractall(target, filter="data")
    (target / "src" / "meshsmooth").rename(folder / name)
    sys.path.insert(0, str(folder))
    package = importlib.import_module(name)
    # the package's lazy top-level names are absolute module paths ("meshsmooth.methods"):
    # point them at the copy, or its smoother would be the current one
    lazy = getattr(package, "_LAZY", {})
    for key, (module, attribute) in list(lazy.items()):
        if module == "meshsmooth" or module.startswith("meshsmooth."):
            lazy[key] = (name + module[len("meshsmooth"):], attribute)
    for attribute in ("Mesh", "smoother", "smooth"):
        owner = getattr(package, attribute).__module__
        if not owner.startswith(name):
            raise SystemExit(f"revision {rev}: {name}.{attribute} comes from {owner}, not from "
                             "the extracted copy; cannot time it apart from the working tree")
    return package


def cases(package, mesh_V, mesh_F) -> dict:
    """label -> (callable, units) of :data:`CASES` for one imported meshsmooth package."""
    mesh = package.Mesh(mesh_V, mesh_F)
    out = {}
    for label, method, weights, params, n, one_shot in CASES:
        if one_shot:
            out[label] = ((lambda method=method, weights=weights, params=params, n=n:
                           package.smooth(mesh_V, mesh_F, method=method, weights=weights,
                                          iterations=n, **params)), 1)
        else:
            sm = package.smoother(mesh, method, weights=weights, **params)
            out[label] = (lambda sm=sm, n=n: sm.run(mesh_V, n), n)
    return out


def _describe(rev: str, *, working_tree: bool = False) -> str:
    """``<short hash> <date>`` of ``rev``; of the working tree: that of HEAD, and whether the
    package has uncommitted changes."""
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run(["git", "-C", str(root), "log", "-1", "--format=%h %cs", rev],
                         capture_output=True, text=True).stdout.strip()
    if working_tree and subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                        "src"], capture_output=True, text=True).stdout.strip():
        out += " with uncommitted changes"
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.revisions",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("revision", help="the earlier git revision (commit, tag, branch)")
    parser.add_argument("--size", choices=SIZES, default="full")
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--output", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)

    import meshsmooth

    mesh = subdivided(args.size, levels(args.size)["main"])
    V, F = np.ascontiguousarray(mesh.V), np.ascontiguousarray(mesh.F)
    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        old = load_revision(args.revision, Path(folder))
        timed = {"earlier": cases(old, V, F), "current": cases(meshsmooth, V, F)}
        for revision in timed.values():  # warm-up: compiles, plans the numberings
            for f, _ in revision.values():
                f()
        times = {(r, label): [] for r in timed for label in timed[r]}
        for k in range(max(5, args.repeats)):
            for label in timed["current"]:
                # interleaved: the two revisions of a case back to back, which one goes
                # first alternating from run to run
                for r in (("earlier", "current") if k % 2 == 0 else ("current", "earlier")):
                    f, units = timed[r][label]
                    t = time.perf_counter()
                    f()
                    times[r, label].append((time.perf_counter() - t) / units)
    load_end = os.getloadavg()
    current = _describe("HEAD", working_tree=True)
    lines = [f"Revision {_describe(args.revision)} against the working tree ({current}), "
             f"{mesh.n_vertices} vertices, {max(5, args.repeats)} "
             f"interleaved runs each; load average {load_start[0]:.2f} -> {load_end[0]:.2f}.",
             "", "| call | earlier median ms | current median ms | current / earlier | "
             "pairs: median ratio [quartiles] | earlier min ms | current min ms |",
             "|---|---|---|---|---|---|---|"]
    for label in timed["current"]:
        a, b = (np.asarray(times[r, label]) * 1e3 for r in ("earlier", "current"))
        q1, q2, q3 = np.quantile(b / a, [0.25, 0.5, 0.75])  # each run's back-to-back pair
        lines.append(f"| {label} | {np.median(a):.3f} | {np.median(b):.3f} | "
                     f"{np.median(b) / np.median(a):.3f} | {q2:.3f} [{q1:.3f}, {q3:.3f}] | "
                     f"{a.min():.3f} | {b.min():.3f} |")
    lines += ["", "Per iteration for the run(V, n) rows; the whole call for the one-shot row. "
              "The pairs column: the ratio current / earlier of each run's two calls, made "
              "back to back, its median and quartiles over the runs (a regression shows as "
              "a lower quartile above 1). "
              f"Made by `python -m benchmarks.revisions {args.revision} --size {args.size} "
              f"--repeats {args.repeats}`."]
    text = "\n".join(lines) + "\n"
    publish(text, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
