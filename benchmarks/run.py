"""Run the benchmarks and write BENCHMARKS.md: ``python -m benchmarks.run [--size tiny|full]``.

``full`` builds the shared Stanford bunny subdivided once (139k vertices), twice (556k) and
three times (2.2M) and needs ``MESHSMOOTH_SHARED_MESHES``; ``tiny`` runs every section on
small built-in meshes in a few seconds, to show the runner works (CI runs it; no time is
asserted anywhere). Peers (the ``bench`` extra) that are missing are reported, not fatal.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import sys
import time
from pathlib import Path

from . import autostop, denoisers, endtoend, peer_filters, process, smoothing
from .meshes import SIZES, base_mesh
from .report import render
from .timing import copy_bandwidth, load_average, machine

__all__ = ["main", "run", "SECTIONS"]

SECTIONS = ("explicit", "weighted", "mcf", "normal-mean", "windowed-sinc", "two-step",
            "peer-filters", "denoisers", "metrics", "memory", "cold-start", "reproduce",
            "setup", "one-shot", "io", "cli", "busy", "autostop")

NOTES = [
    "Open3D's wheel needs the system library libusb-1.0 to import; on this machine it was "
    "installed with `apt-get install libusb-1.0-0` (Open3D is only a benchmark peer). Where "
    "it does not import, its rows say so.",
    "trimesh's `filter_taubin` counts single passes as iterations: it is run with "
    "`iterations=2k` for k lambda|mu iterations. PyMeshLab's and Open3D's Taubin filters do "
    "one lambda and one mu pass per iteration. PyMeshLab's Laplacian uses its own fixed step "
    "(plain neighbour averaging) and Open3D's inverse-distance weights.",
    "meshsmooth keeps boundary vertices fixed (its default); the peers move them. "
    "`meshsmooth kernels` rows time the kernels alone on positions kept in the internal "
    "(renumbered) vertex order; `Smoother.run` is the public API with its validation, the "
    "mapping back to the input order and a new array per result. In the uniform-weight "
    "section a timed run of meshsmooth, of trimesh and of the scipy mat-vec is 50 "
    "iterations (one `Smoother.run(V, 50)` call: the fixed cost of checking, renumbering and "
    "mapping back is shared by the 50, as the peers' per-call costs are), of PyMeshLab and "
    "Open3D 3 (fewer iterations only flatter them); every case there has 15 timed runs.",
    "The memory-traffic floor is the bytes a pass must move at least (the 32-bit adjacency "
    "and row pointers, the per-vertex inverse degrees, the positions read once and written "
    "once) divided by the measured copy bandwidth. `kernels (input order)` against `kernels "
    "(RCM)` is what renumbering the vertices buys.",
    "Cold start: the compiled kernels are cached beside the package (`__pycache__`); where "
    "that folder is read-only (checked with a read-only bind mount of a `pip install "
    "--target` copy), numba caches them in `~/.cache/numba` instead and a second process "
    "again starts in about 0.5 s. Compiling everything from nothing takes about 12 s once.",
    "Each kernel launch runs on the CPUs no other task is running on (one thread when the "
    "cores are busy; `meshsmooth.kernels.jit`); the `Busy machine` section compares that rule "
    "with one thread and with numba's threads. Compare the load averages above when reading "
    "the times.",
]


def _metrics_section(size: str, repeats: int) -> dict | None:
    try:
        bench = importlib.import_module("benchmarks.bench_metrics")
    except ImportError:
        return None
    rows = bench.run(size, repeats=repeats)
    curve_rows, targets = bench.run_curve_point(size, repeats=repeats)
    return {"title": "Error metrics (E_v, E_n)", "rows": rows + curve_rows, "targets": targets,
            "notes": ["From `benchmarks/bench_metrics.py`. A curve point is E_v and E_n after "
                      "one Taubin iteration, its queries started from the previous iteration's "
                      "answers and certified by the clearances of the reference (else searched "
                      "in a grid of its faces, or, far from it, by the tree): the values are the "
                      "tree's to rounding. The local search's build row includes the grid."]}


def run(size: str = "full", output: str | Path = "BENCHMARKS.md", *, repeats: int = 5,
        sections: tuple[str, ...] | None = None) -> Path:
    """Run the benchmark sections and write the markdown report atomically.

    Parameters
    ----------
    size : {"tiny", "full"}
    output : path
    repeats : int
        Timed runs per case (at least 5).
    sections : tuple of str, optional
        Subset of :data:`SECTIONS` (default: all).

    Returns
    -------
    Path
        The report written.
    """
    from meshsmooth.atomic import atomic_write_text

    if size not in SIZES:
        raise ValueError(f"size must be one of {', '.join(SIZES)}, got {size!r}")
    chosen = list(SECTIONS) if sections is None else list(sections)
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        raise ValueError(f"unknown section {unknown[0]!r}; valid: {', '.join(SECTIONS)}")
    t0 = time.perf_counter()
    started = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    load_start = load_average()
    name, base = base_mesh(size)
    bw = copy_bandwidth(512 * 2**20 if size == "full" else 64 * 2**20)
    jobs = {
        "explicit": lambda: smoothing.taubin_uniform(size, bw, repeats),
        "weighted": lambda: smoothing.weighted(size, repeats),
        "mcf": lambda: smoothing.mcf(size, repeats),
        "normal-mean": lambda: smoothing.normal_mean(size, repeats),
        "windowed-sinc": lambda: smoothing.windowed_sinc(size, repeats),
        "two-step": lambda: smoothing.two_step(size, repeats),
        "peer-filters": lambda: peer_filters.filters(size, repeats),
        "denoisers": lambda: denoisers.denoisers(size, repeats),
        "metrics": lambda: _metrics_section(size, repeats),
        "memory": lambda: process.memory(size),
        "cold-start": process.cold_start,
        "reproduce": lambda: process.reproduce(size),
        "setup": lambda: endtoend.setup(size, repeats),
        "one-shot": lambda: endtoend.one_shot(size, repeats),
        "io": lambda: endtoend.io(size, repeats),
        "cli": lambda: endtoend.cli(size, repeats),
        "busy": lambda: endtoend.busy(size, repeats),
        "autostop": lambda: autostop.autostop(size, repeats),
    }
    results = []
    for key in chosen:
        print(f"benchmark: {key} ...", file=sys.stderr, flush=True)
        section = jobs[key]()
        if section is not None:
            results.append(section)
    cmd = f"python -m benchmarks.run --size {size}" + (
        f" --sections {' '.join(chosen)}" if sections is not None else "")
    text = render(command=cmd, started=started, seconds=time.perf_counter() - t0,
                  machine=machine(), bandwidth=bw, loads=(load_start, load_average()),
                  sections=results,
                  notes=[f"Base mesh: {name} ({base.n_vertices} vertices, {base.n_faces} "
                         "faces after dropping unreferenced vertices), subdivided at the "
                         "midpoints of its edges.", *NOTES])
    output = Path(output)
    atomic_write_text(output, text)
    return output


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    parser.add_argument("--size", choices=SIZES, default="full")
    parser.add_argument("--output", default="BENCHMARKS.md", metavar="PATH")
    parser.add_argument("--repeats", type=int, default=5, metavar="N",
                        help="timed runs per case (at least 5)")
    parser.add_argument("--sections", nargs="+", metavar="NAME", choices=SECTIONS,
                        help="run only these sections: " + ", ".join(SECTIONS))
    args = parser.parse_args(argv)
    path = run(args.size, args.output, repeats=args.repeats,
               sections=tuple(args.sections) if args.sections else None)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
