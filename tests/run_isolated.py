"""Run the test suite with each test file in a process of its own: ``python tests/run_isolated.py``.

This is the suite's command (README, CI). One pytest process over every file lets the
native libraries of the test extra (Open3D, PyMeshLab, VTK, libigl) and the compiled
kernels share one heap for ~1,700 tests, and such a run has aborted with glibc heap
corruption after ~1,200 of them while every file passes on its own; a process per file
keeps each file's result its own. The doctests of the package run as one more process.

Usage
-----
``python tests/run_isolated.py [--jobs N] [pytest options]``: files run ``N`` at a time
(default: 2, or the CPUs if fewer); a file's whole output is shown when it fails, else its
summary line. The exit code is 0 when every process passed (or collected nothing).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: pytest's exit codes that are not failures: all passed, nothing collected.
PASSED = (0, 5)


def targets() -> list[str]:
    """The test files, then the package (its doctests), as paths relative to the root."""
    files = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").glob("test_*.py"))
    return files + ["src/meshsmooth"]


def run_one(target: str, extra: list[str]) -> tuple[str, int, str, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", target, *extra], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          errors="replace")
    return target, proc.returncode, proc.stdout, time.perf_counter() - t0


def summary_line(output: str) -> str:
    lines = [line for line in output.strip().splitlines() if line.strip()]
    return lines[-1].strip("= ") if lines else "(no output)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python tests/run_isolated.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="test files run at a time (default: %(default)s)")
    args, extra = parser.parse_known_args(argv)
    extra = extra or ["-q"]
    t0 = time.perf_counter()
    todo, failed = targets(), []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for target, code, output, seconds in pool.map(lambda t: run_one(t, extra), todo):
            ok = code in PASSED
            print(f"{'ok  ' if ok else 'FAIL'} {target} ({seconds:.0f} s): {summary_line(output)}",
                  flush=True)
            if not ok:
                failed.append(target)
                print(output, flush=True)
    print(f"{len(todo) - len(failed)} of {len(todo)} test processes passed in "
          f"{time.perf_counter() - t0:.0f} s" + (f"; failed: {' '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
