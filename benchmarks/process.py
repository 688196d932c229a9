"""Benchmark sections that run in fresh processes: memory, cold start, ``--help``, reproduce."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .meshes import levels, subdivided

__all__ = ["memory", "cold_start", "reproduce", "child_env"]

ROOT = Path(__file__).resolve().parent.parent


def child_env() -> dict:
    """Environment of a child process that imports the same meshsmooth and benchmarks."""
    import meshsmooth

    src = str(Path(meshsmooth.__file__).resolve().parent.parent)
    paths = [str(ROOT), src] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}


def _probe(*args, timeout=1800) -> dict:
    out = subprocess.run([sys.executable, "-m", "benchmarks.probes", *args], env=child_env(),
                         capture_output=True, text=True, timeout=timeout, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"probe {args[0]} failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def memory(size: str) -> dict:
    """Peak RSS of 100 Taubin iterations on the largest mesh, in a fresh process."""
    mesh = subdivided(size, levels(size)["large"])
    iterations = 100 if size == "full" else 5
    with tempfile.TemporaryDirectory() as tmp:
        r = _probe("memory", str(_saved(mesh, tmp)), str(iterations))
    gb = r["peak_rss_bytes"] / 1e9
    row = {"task": f"{iterations} Taubin iterations ({r['how']})", "implementation": "meshsmooth",
           "n_vertices": r["n_vertices"], "n_faces": r["n_faces"], "peak_rss_GB": gb,
           "rss_after_numpy_load_GB": r["rss_after_load_bytes"] / 1e9,
           "getrusage_peak_GB": r["rusage_peak_bytes"] / 1e9,
           "setup_s": r["setup_s"], "iterations_s": r["iterations_s"]}
    target = {"target": f"memory: {iterations} Taubin iterations on a "
                        f"{r['n_vertices']:,}-vertex mesh with peak RSS under 2 GB",
              "measured": f"{gb:.2f} GB", "met": gb < 2.0 and r["finite"]}
    rows, targets = [row], [target]
    rows_1, target_1 = _oneshot_memory(mesh, iterations=10 if size == "full" else 2)
    return {"title": "Memory", "rows": rows + rows_1, "targets": targets + target_1, "notes": [
        "Peak RSS is the high-water mark of the child process's own address space (VmHWM); "
        "getrusage's ru_maxrss, also shown, carries over the parent's peak across execve "
        "on Linux and so overstates a child started by a large parent.",
        "One-shot rows: a fresh process per library loads the arrays and makes one call "
        "(`meshsmooth.smooth` from arrays; trimesh's `Trimesh` and `filter_taubin` with its "
        "Laplacian built inside)."]}


def _saved(mesh, tmp) -> Path:
    path = Path(tmp) / "mesh.npz"
    np.savez(path, V=np.asarray(mesh.V), F=np.asarray(mesh.F))
    return path


def _oneshot_memory(mesh, *, iterations: int) -> tuple[list, list]:
    """Peak RSS of a one-shot uniform Taubin call, meshsmooth and trimesh, fresh processes."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = _saved(mesh, tmp)
        for library in ("meshsmooth", "trimesh"):
            try:
                out[library] = _probe("oneshot-memory", library, str(path), str(iterations))
            except RuntimeError as exc:
                out[library] = {"error": str(exc)}
    rows = []
    for library, r in out.items():
        if "error" in r:
            rows.append({"task": f"one-shot Taubin, {iterations} iterations",
                         "implementation": library, "note": r["error"]})
            continue
        rows.append({"task": f"one-shot Taubin, {iterations} iterations",
                     "implementation": library, "n_vertices": r["n_vertices"],
                     "n_faces": r["n_faces"], "peak_rss_GB": r["peak_rss_bytes"] / 1e9,
                     "rss_after_numpy_load_GB": r["rss_after_load_bytes"] / 1e9,
                     "note": f"the call took {r['seconds']:.3g} s"})
    ours, theirs = out["meshsmooth"], out["trimesh"]
    met = None
    measured = "n/a"
    if "error" not in ours and "error" not in theirs:
        met = ours["peak_rss_bytes"] <= theirs["peak_rss_bytes"] and ours["finite"]
        measured = (f"{ours['peak_rss_bytes'] / 1e9:.2f} GB vs "
                    f"{theirs['peak_rss_bytes'] / 1e9:.2f} GB")
    n = f"{ours['n_vertices']:,}" if "error" not in ours else "the large"
    return rows, [{"target": f"memory: a one-shot Taubin call on {n} vertices peaks no "
                             "higher than trimesh's",
                   "measured": measured, "met": met}]


def _help_time(repeats: int = 5) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "meshsmooth", "--help"]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, env=child_env(), capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    check = ("import sys\nfrom meshsmooth.cli import main\ntry:\n    main(['--help'])\n"
             "except SystemExit:\n    pass\nimport json\nprint(json.dumps({m: m in sys.modules "
             "for m in ('numba', 'scipy', 'matplotlib', 'igl')}))")
    out = subprocess.run([sys.executable, "-c", check], env=child_env(), capture_output=True,
                         text=True, check=True)
    return statistics.median(times), json.loads(out.stdout.strip().splitlines()[-1])


def cold_start() -> dict:
    """First kernel calls in a new process (compiled code cached on disk) and ``--help``."""
    _probe("coldstart")  # fills the on-disk cache if it is empty
    runs = [_probe("coldstart") for _ in range(3)]
    first = statistics.median(r["first_s"] for r in runs)
    second = statistics.median(r["second_s"] for r in runs)
    imports = statistics.median(r["imports_s"] for r in runs)
    rows = [{"task": "first calls of the averaging kernels in a new process",
             "implementation": "meshsmooth", "first_s": first, "repeat_s": second,
             "added_s": first - second, "imports_s": imports}]
    targets = [{"target": "cold start: the first kernel calls add under 2 s (cached on disk)",
                "measured": f"{first - second:.2f} s", "met": first - second < 2.0}]
    if "methods_first_s" in runs[0]:
        mf = statistics.median(r["methods_first_s"] for r in runs)
        ms = statistics.median(r["methods_second_s"] for r in runs)
        rows.append({"task": "first step of every method in a new process",
                     "implementation": "meshsmooth", "first_s": mf, "repeat_s": ms,
                     "added_s": mf - ms, "imports_s": None})
        targets.append({"target": "cold start: the first step of every method adds under 2 s",
                        "measured": f"{mf - ms:.2f} s", "met": mf - ms < 2.0})
    help_s, loaded = _help_time()
    heavy = [m for m, present in loaded.items() if present]
    rows.append({"task": "meshsmooth --help", "implementation": "meshsmooth", "first_s": help_s,
                 "repeat_s": None, "added_s": None, "imports_s": None,
                 "note": "imports " + (", ".join(heavy) if heavy else "none of numba, scipy, "
                                       "matplotlib, igl")})
    targets.append({"target": "meshsmooth --help answers in under 1 s",
                    "measured": f"{help_s:.2f} s", "met": help_s < 1.0})
    return {"title": "Cold start", "rows": rows, "targets": targets, "notes": []}


def _timed_cli(*args) -> dict:
    """One ``meshsmooth`` command in a fresh process: wall time, CPU time of it and its
    worker processes (user + system, ``RUSAGE_CHILDREN``), exit code, load averages."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "meshsmooth", *args], env=child_env(),
                          capture_output=True, text=True, check=False, timeout=7200)
    seconds = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"seconds": seconds, "cpu_s": cpu, "exit_code": done.returncode,
            "load": " ".join(f"{x:.2f}" for x in load) + " / "
                    + " ".join(f"{x:.2f}" for x in os.getloadavg())}


#: Timed runs of ``compare`` (a few seconds each): the row is the median one.
COMPARE_RUNS = 5


def reproduce(size: str) -> dict:
    """``meshsmooth reproduce`` and ``compare`` on the built-in models, timed (full size
    only): the full default reproduce (5 seeds, 3 noise levels), ``--quick`` (one seed) and
    the default compare, warm (after a first compare has loaded the compiled kernels)."""
    title = "meshsmooth reproduce and compare"
    # each command once, with the targets its run is held to
    goals = [("reproduce", (), [("a full default meshsmooth reproduce on the built-in models "
                                 "in under 5 minutes", 300.0),
                                ("a full default meshsmooth reproduce on the built-in models "
                                 "in under 60 s", 60.0)]),
             ("reproduce", ("--quick",), [("meshsmooth reproduce --quick in under 60 s", 60.0)]),
             ("compare", (), [("meshsmooth compare on the built-in default in under 10 s, "
                               "warm", 10.0)])]
    texts = [text for _, _, held in goals for text, _ in held]
    if size != "full":
        return {"title": title, "rows": [], "targets": [
            {"target": text, "measured": "not run at this size", "met": None}
            for text in texts], "notes": []}
    probe = subprocess.run([sys.executable, "-m", "meshsmooth", "reproduce", "--help"],
                           env=child_env(), capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        return {"title": title, "rows": [], "targets": [
            {"target": text, "measured": "n/a (no reproduce command)", "met": None}
            for text in texts], "notes": []}
    rows, targets = [], []
    for command, extra, held in goals:
        with tempfile.TemporaryDirectory() as tmp:
            if command == "compare":  # warm: the kernels loaded once before
                _timed_cli(command, "--out", str(Path(tmp) / "warm"), "--quiet")
            runs = [_timed_cli(command, "--out", str(Path(tmp) / f"out{i}"), "--quiet", *extra)
                    for i in range(COMPARE_RUNS if command == "compare" else 1)]
        run = sorted(runs, key=lambda r: r["seconds"])[len(runs) // 2]  # the median run
        ok = all(r["exit_code"] == 0 for r in runs)
        rows.append({"task": f"meshsmooth {command} {' '.join(extra)}".strip()
                     + " (built-in models, figures)", "implementation": "meshsmooth",
                     "seconds": run["seconds"], "cpu_s": run["cpu_s"],
                     "runs": " ".join(f"{r['seconds']:.1f}" for r in runs),
                     "load (start / end)": run["load"],
                     "exit_code": next((r["exit_code"] for r in runs if r["exit_code"]), 0)})
        targets += [{"target": text, "measured": f"{run['seconds']:.3g} s"
                     + ("" if ok else " (failed)"), "met": ok and run["seconds"] < limit}
                    for text, limit in held]
    notes = ["`cpu_s` is the CPU time (user + system) of the command and its worker processes; "
             "on 2 cores the wall time is at least half of it.",
             f"compare is run {COMPARE_RUNS} times after the warm-up run: its row is the median "
             "run, `runs` lists every wall time in seconds."]
    return {"title": title, "rows": rows, "targets": targets, "notes": notes}
