"""``-`` for standard input and output (``smooth``, ``noise``, ``metrics``, ``info``), run
through real pipes, against the route through files."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from meshsmooth import add_noise, load, models
from meshsmooth.io import dumps, loads

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
NOISE = ["--sigma", "0.3", "--seed", "4"]
SMOOTH = ["--method", "taubin", "--iterations", "4"]


def cli(*args, stdin: bytes | None = None, cwd=None) -> subprocess.CompletedProcess:
    """Run ``meshsmooth`` with bytes on standard input; stdout as bytes, stderr as text."""
    proc = subprocess.run([sys.executable, "-m", "meshsmooth", *map(str, args)], env=ENV,
                          input=stdin if stdin is not None else b"", capture_output=True,
                          cwd=cwd, timeout=180)
    proc.stderr = proc.stderr.decode("utf-8", "replace")
    return proc


def obj_arrays(text: str):
    """Vertices and 0-based faces of an OBJ of triangles, parsed here with plain Python."""
    rows = [line.split() for line in text.splitlines()]
    V = np.array([[float(x) for x in w[1:4]] for w in rows if w[:1] == ["v"]])
    F = np.array([[int(c.split("/")[0]) - 1 for c in w[1:4]] for w in rows if w[:1] == ["f"]])
    return V, F


def test_noise_to_stdout_is_the_obj_of_the_seeded_noise():
    proc = cli("noise", "cad-part", "-", "--format", "obj", *NOISE)
    assert proc.returncode == 0, proc.stderr
    V, F = obj_arrays(proc.stdout.decode("utf-8"))
    mesh = models.get("cad-part")
    expected = add_noise(mesh, sigma=0.3, seed=4)
    assert np.array_equal(V, expected.V)  # %.17g text: the doubles exactly
    assert np.array_equal(F, mesh.F)
    assert "wrote standard output" in proc.stderr  # the messages leave stdout to the mesh


@pytest.mark.filterwarnings("ignore:.*STL stores separate triangles")
@pytest.mark.parametrize("fmt", ["ply", "stl", "obj"])
def test_noise_stdin_to_stdout_equals_the_file_route(tmp_path, fmt):
    src = tmp_path / f"in.{fmt}"
    assert cli("models", "blob", src).returncode == 0
    by_file = cli("noise", src, tmp_path / f"out.{fmt}", *NOISE)
    assert by_file.returncode == 0, by_file.stderr
    piped = cli("noise", "-", "-", "--format", fmt, *NOISE, stdin=src.read_bytes())
    assert piped.returncode == 0, piped.stderr
    a, b = load(tmp_path / f"out.{fmt}"), loads(piped.stdout, format=fmt)
    if fmt == "ply":  # binary formats reach stdout as bytes, not text
        assert piped.stdout.startswith(b"ply\nformat binary_little_endian 1.0\n")
    if fmt == "stl":  # 80-byte header, a count, 50 bytes a triangle
        assert len(piped.stdout) == 84 + 50 * b.n_faces
    assert np.array_equal(a.V, b.V) and np.array_equal(a.F, b.F)
    assert piped.stdout == (tmp_path / f"out.{fmt}").read_bytes()


def test_a_pipe_noise_then_smooth_equals_the_file_route(tmp_path):
    noise = subprocess.Popen([sys.executable, "-m", "meshsmooth", "noise", "cad-part", "-",
                              "--format", "ply", *NOISE], env=ENV, stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL)
    smooth = subprocess.run([sys.executable, "-m", "meshsmooth", "smooth", "-", "-",
                             "--format", "ply", *SMOOTH], env=ENV, stdin=noise.stdout,
                            capture_output=True, timeout=180)
    noise.stdout.close()
    assert noise.wait(timeout=60) == 0 and smooth.returncode == 0, smooth.stderr
    assert cli("noise", "cad-part", tmp_path / "noisy.ply", *NOISE).returncode == 0
    assert cli("smooth", tmp_path / "noisy.ply", tmp_path / "smooth.ply", *SMOOTH).returncode == 0
    by_file = load(tmp_path / "smooth.ply")
    piped = loads(smooth.stdout, format="ply")
    assert np.array_equal(piped.V, by_file.V) and np.array_equal(piped.F, by_file.F)
    assert not np.array_equal(piped.V, load(tmp_path / "noisy.ply").V)  # it did smooth


def test_metrics_of_a_mesh_on_stdin_equal_those_of_its_file(tmp_path):
    noisy = tmp_path / "noisy.obj"
    assert cli("noise", "sphere", noisy, *NOISE).returncode == 0
    by_file = cli("metrics", "sphere", noisy, "--json")
    as_test = cli("metrics", "sphere", "-", "--format", "obj", "--json", stdin=noisy.read_bytes())
    as_ref = cli("metrics", "-", "sphere", "--format", "obj", "--json", stdin=noisy.read_bytes())
    assert by_file.returncode == as_test.returncode == as_ref.returncode == 0, as_test.stderr
    assert json.loads(as_test.stdout) == json.loads(by_file.stdout)
    swapped = json.loads(cli("metrics", noisy, "sphere", "--json").stdout)
    assert json.loads(as_ref.stdout) == swapped


def test_info_reads_stdin():
    data = dumps(models.get("sphere"), format="off")
    proc = cli("info", "-", "--format", "off", "--json", stdin=data)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert (info["vertices"], info["faces"]) == (models.get("sphere").n_vertices,
                                                 models.get("sphere").n_faces)


@pytest.mark.parametrize("args, stdin, message", [
    (["noise", "sphere", "-", *NOISE], None, "OUT is '-': give --format"),
    (["smooth", "-", "x.obj", *SMOOTH], b"v 0 0 0\n", "IN is '-': give --format"),
    (["noise", "sphere", "x.obj", "--format", "obj", *NOISE], None,
     "--format is the format of '-'"),
    (["metrics", "-", "-", "--format", "obj"], b"v 0 0 0\n", "REF and TEST are both '-'"),
    (["smooth", "-", "-", "--format", "obj", *SMOOTH], b"v 0 0\n",
     "<stdin>:1: vertex needs 3 coordinates"),
    (["noise", "-", "-", "--format", "ply", *NOISE], b"", "<stdin>: no data"),
    (["noise", "-", "-", "--format", "gltf", *NOISE], b"x", "invalid choice: 'gltf'"),
])
def test_stream_errors_are_one_line_exit_2_and_write_nothing(tmp_path, args, stdin, message):
    proc = cli(*args, stdin=stdin, cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
    assert proc.stdout == b""
    assert list(tmp_path.iterdir()) == []


def test_a_binary_mesh_is_not_written_to_a_terminal():
    pty = pytest.importorskip("pty", reason="needs a pseudo-terminal (POSIX)")
    leader, follower = pty.openpty()
    try:
        proc = subprocess.run([sys.executable, "-m", "meshsmooth", "noise", "sphere", "-",
                               "--format", "ply", *NOISE], env=ENV, stdout=follower,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(follower)
        os.close(leader)
    assert proc.returncode == 2
    assert "refusing to write binary ply to a terminal" in proc.stderr
