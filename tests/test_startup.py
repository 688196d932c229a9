"""What a new process imports on its way to a smoothed file: the explicit filters run on the
kernels, so ``meshsmooth smooth`` never imports scipy.sparse, and the registry describes every
method without it. (numba itself imports ``scipy.linalg`` for its BLAS bindings when it loads
its first kernel.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from meshsmooth import load, models, save, smooth

SRC = Path(__file__).resolve().parents[1] / "src"


def run_python(code: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, timeout=300)
    return out.stdout.strip().splitlines()[-1]


def test_the_smooth_command_imports_no_scipy_sparse_and_writes_the_api_result(tmp_path):
    mesh = models.icosphere(3)
    V = mesh.V + 0.01 * np.random.default_rng(0).standard_normal(mesh.V.shape)
    noisy = mesh.with_vertices(V)
    src, out = tmp_path / "in.ply", tmp_path / "out.ply"
    save(noisy, src)
    code = (
        "import sys\n"
        "from meshsmooth.cli import main\n"
        f"code = main(['smooth', {str(src)!r}, {str(out)!r}, '--method', 'taubin', "
        "'--iterations', '3'])\n"
        "print(code, sorted(m for m in sys.modules if m.startswith('scipy.sparse')))\n"
    )
    assert run_python(code) == "0 []"
    expected = smooth(noisy, method="taubin", iterations=3)
    assert np.array_equal(load(out).V, expected.V)


def test_the_registry_describes_every_method_without_scipy_sparse():
    code = (
        "import json, sys\n"
        "from meshsmooth.methods import registry\n"
        "d = registry.describe()\n"
        "print(json.dumps([[m['name'], bool(m['summary']), [p['name'] for p in m['parameters']]]"
        " for m in d] + ['scipy.sparse' in sys.modules]))\n"
    )
    *methods, sparse_loaded = json.loads(run_python(code))
    from meshsmooth.methods import registry

    assert methods == [[cls.name, True, cls.parameter_names()]
                       for cls in registry.methods().values()]
    assert sparse_loaded is False
