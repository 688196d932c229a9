"""Progress that counts the work done: a bar on a terminal, one line per finished item
through a pipe (no carriage returns), in ``compare`` and ``sweep`` run as a user runs them."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

from meshsmooth.progress import Progress

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC), "MESHSMOOTH_COMPILE_NOTICES": "0"}


class Terminal(io.StringIO):
    def isatty(self):
        return True


def piped(*args, cwd) -> subprocess.CompletedProcess:
    """``meshsmooth`` with stdout and stderr both pipes (not terminals)."""
    return subprocess.run([sys.executable, "-m", "meshsmooth", *map(str, args)], env=ENV,
                          cwd=cwd, capture_output=True, text=True, timeout=300)


def test_off_a_terminal_each_finished_item_is_one_line():
    log = io.StringIO()
    with Progress(3, desc="sweep", unit="task", initial=1, file=log) as p:
        for k in range(40):
            p.working(f"t={k}")  # the item under way: not printed off a terminal
        p.finished("a", "done")
        p.finished("b")
    assert "\r" not in log.getvalue()
    assert log.getvalue().splitlines() == ["meshsmooth: sweep 2/3: a: done",
                                           "meshsmooth: sweep 3/3: b"]


def test_on_a_terminal_the_bar_counts_the_finished_items():
    term = Terminal()
    with Progress(4, desc="compare", unit="method", file=term) as p:
        p.finished("a")
        p.working("b: t=7")
        p.finished("b")
    text = term.getvalue()
    assert "\r" in text  # drawn in place
    assert re.search(r"compare:\s+50%.*\| 2/4 ", text)
    assert "meshsmooth: compare" not in text  # no lines unless asked for


def test_compare_through_a_pipe_prints_the_iterations_each_curve_computed(tmp_path):
    cap = 300
    run = piped("compare", "sphere", "--methods", "laplacian,taubin", "--no-figures",
                "--max-iterations", cap, "--out", tmp_path / "out", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "\r" not in run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("meshsmooth: compare")]
    results = json.loads((tmp_path / "out" / "results.json").read_text())["results"]
    assert len(lines) == len(results) == 2
    for k, (line, r) in enumerate(zip(lines, results), 1):
        m = re.fullmatch(r"meshsmooth: compare (\d)/2: (.+): (\d+) iterations, tau = ([\d.]+), "
                         r"[\d.]+ s(, minimum not reached)?", line)
        assert m, line
        assert (int(m[1]), m[2], int(m[3])) == (k, r["label"], len(r["E_v"]) - 1)
        assert float(m[4]) == r["tau"]
    # the Laplacian's curve stops at about 5 tau, far before the cap: the count is real work
    assert len(results[0]["E_v"]) - 1 < cap / 2


def test_sweep_through_a_pipe_prints_one_line_per_finished_task(tmp_path):
    (tmp_path / "s.toml").write_text(
        'max_iterations = 30\nmeshes = ["small-sphere"]\n[noise]\nsigma = [0.3]\n'
        'seeds = [0, 1]\n[[methods]]\nname = "laplacian"\n[[methods]]\nname = "taubin"\n')
    run = piped("sweep", "s.toml", "--processes", "1", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "\r" not in run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("meshsmooth: sweep")]
    assert [line.split(":")[1] for line in lines] == [f" sweep {k}/4" for k in range(1, 5)]
    assert sorted(re.search(r"seed (\d) (\w+)", line).groups() for line in lines) == [
        ("0", "laplacian"), ("0", "taubin"), ("1", "laplacian"), ("1", "taubin")]
    assert all(re.search(r": done, \d+ iterations, tau = ", line) for line in lines)
    again = piped("sweep", "s.toml", "--processes", "1", cwd=tmp_path)  # all done: no lines
    assert again.returncode == 0
    assert not [line for line in again.stderr.splitlines() if "meshsmooth: sweep" in line]
