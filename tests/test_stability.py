"""Stable ranges and the divergence check (:mod:`meshsmooth.methods.stability`).

Every method and weighting runs on the robustness meshes at the largest step its documented
stable range allows (finite, and its bounding box bounded), and at ten times that step
(refused when the smoother is built; with ``allow_unstable=True``, stopped by the divergence
check with an error naming method, iteration and range). Methods without an upper bound
(implicit MCF, the normal filter's fit) run at a thousand times their default step, methods
without a step size (windowed sinc, two-step) with their defaults.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_methods_robustness import CASES, bumpy_grid

import meshsmooth
from meshsmooth import Mesh
from meshsmooth.methods import ParameterError, SmoothingError, registry
from meshsmooth.methods.stability import (CHECK_STRIDE, GROWTH_LIMIT,
                                          DivergenceGuard, StableRange)
from meshsmooth.methods.taubin import PEAK_GAIN, stability_problem, transfer_extremes

from conftest import grid_mesh

SRC = Path(__file__).resolve().parents[1] / "src"
VARIANTS = registry.all_variants()
IDS = [m if w is None else f"{m}-{w}" for m, w in VARIANTS]
T = 20  # iterations of each run
TAUBIN_LAM = 0.6307


def mu_limit(lam: float) -> float:
    """Most negative mu that keeps Taubin's f(k) = (1 - lam k)(1 - mu k) within
    [-1, PEAK_GAIN] on 0 <= k <= 2, found on a fine grid of k and by bisection on mu (not
    with the module's closed-form extremes)."""
    k = np.linspace(0, 2, 200001)

    def ok(mu):
        f = (1 - lam * k) * (1 - mu * k)
        return f.min() >= -1 and f.max() <= PEAK_GAIN

    lo, hi = -50.0, -lam  # ok(hi), not ok(lo)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def largest_stable(method: str) -> dict:
    """The largest step size of the method's documented stable range."""
    if method == "taubin":
        return {"lam": TAUBIN_LAM, "mu": -1.175}  # the module notes' limit
    cls = registry.get(method)
    return {p.name: p.stable.high for p in cls.parameters
            if p.stable is not None and np.isfinite(p.stable.high)}


def box_ratio(V: np.ndarray, V0: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(V, axis=0)) / np.linalg.norm(np.ptp(V0, axis=0)))


def test_taubin_mu_limit_of_the_docs():
    """The module notes state mu >= -1.175 for lam = 0.6307."""
    assert mu_limit(TAUBIN_LAM) == pytest.approx(-1.175, abs=5e-4)


@pytest.mark.parametrize(("lam", "mu"), [(0.6307, -0.6732), (0.5, -0.53), (0.9, -3.0),
                                         (0.33, -0.34), (0.01, -1.0), (1.2, -1.3)])
def test_taubin_extremes_agree_with_sampling(lam, mu):
    k = np.linspace(0, 2, 400001)
    f = (1 - lam * k) * (1 - mu * k)
    lo, hi = transfer_extremes(lam, mu)
    assert lo == pytest.approx(f.min(), abs=1e-9)
    assert hi == pytest.approx(f.max(), abs=1e-9)
    unstable = f.min() < -1 or f.max() > PEAK_GAIN
    assert (stability_problem({"lam": lam, "mu": mu}) is not None) == unstable


def test_stable_range_membership_and_text():
    r = StableRange(0.0, 1.0)
    assert 1.0 in r and 0.5 in r and 0.0 not in r and 1.0 + 1e-12 not in r
    assert r.text("lam") == "0 < lam <= 1"
    assert StableRange(high=2.0, high_open=True).text("x") == "x < 2"


def test_guard_bound_is_the_documented_factor():
    mesh = bumpy_grid()
    sm = meshsmooth.smoother(mesh, "laplacian")
    c = mesh.V.mean(axis=0)
    guard = DivergenceGuard(sm, mesh.V)
    guard.check(c + 0.999 * GROWTH_LIMIT * (mesh.V - c))  # within the bound
    with pytest.raises(SmoothingError, match=r"diverged at iteration 2: the bounding box "
                       r"diagonal grew to 1001 times the start's \(limit 1000\)"):
        guard.check(c + 1.001 * GROWTH_LIMIT * (mesh.V - c))


def test_guard_refuses_non_finite():
    mesh = bumpy_grid()
    guard = DivergenceGuard(meshsmooth.smoother(mesh, "taubin"), mesh.V)
    V = mesh.V.copy()
    V[3, 1] = np.nan
    with pytest.raises(SmoothingError, match=r"taubin \(uniform\): diverged at iteration 1: a "
                       r"coordinate became non-finite; stable range: f\(2\) >= -1"):
        guard.check(V)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize(("method", "weights"), VARIANTS, ids=IDS)
def test_largest_stable_step_is_finite_and_bounded(case, method, weights):
    mesh = CASES[case]()
    params = largest_stable(method)
    if not params:  # no upper bound: a thousand times the default step (no step: defaults)
        params = {"mcf": {"dt": 125.0}, "normal-mean": {"max_step": 500.0}}.get(method, {})
    V = meshsmooth.smooth(mesh, method=method, weights=weights, iterations=T, **params).V
    assert np.isfinite(V).all()
    growth = PEAK_GAIN**T if method == "taubin" else 1.0 + 1e-9  # the largest gain per step
    assert box_ratio(V, mesh.V) <= growth


@pytest.mark.parametrize(("method", "weights"),
                         [v for v in VARIANTS if largest_stable(v[0])],
                         ids=[i for v, i in zip(VARIANTS, IDS) if largest_stable(v[0])])
def test_ten_times_the_largest_stable_step_is_a_clean_error(method, weights):
    mesh = bumpy_grid()
    params = {k: 10 * v for k, v in largest_stable(method).items()}
    if method == "taubin":
        params["lam"] = TAUBIN_LAM
    with pytest.raises(ParameterError, match=rf"^{method}: .*(outside the stable range|"
                       r"amplify).*allow_unstable=True"):
        meshsmooth.smoother(mesh, method, weights=weights, **params)
    sm = meshsmooth.smoother(mesh, method, weights=weights, allow_unstable=True, **params)
    if method == "laplacian-scale-dependent":
        # a step moves a vertex by at most D over its mean edge length: beyond the range the
        # mesh roughens at the scale sqrt(delta) h and does not blow up (nothing to stop)
        V = sm.run(mesh.V, 300)
        assert np.isfinite(V).all() and 1.05 < box_ratio(V, mesh.V) < 10 ** 0.5 * 1.5
        return
    with pytest.raises(SmoothingError, match=rf"^{method} \({weights or 'no weights'}\): "
                       r"diverged (at|by) iteration \d+.*: .*; stable range: "):
        sm.run(mesh.V, 300)


def collinear_grid() -> Mesh:
    """A jittered grid whose faces 46, 64 and 119 have a corner moved onto the segment of the
    other two (collinear corners: zero area, a cotangent of -inf floored)."""
    g = grid_mesh(8, 8, jitter=0.3, seed=11)
    V = g.V.copy()
    V[:, 2] = np.random.default_rng(11).normal(0, 0.03, len(V))
    for f, t in ((46, 0.389), (64, 0.648), (119, 0.224)):
        a, b, c = g.F[f]
        V[c] = (1 - t) * V[a] + t * V[b]
    return Mesh(V, g.F)


def test_mcf_on_collinear_faces_is_stopped():
    """Unchecked, implicit steps throw a vertex mean edge lengths out of the mesh, which
    backward Euler with non-negative weights never does."""
    mesh = collinear_grid()
    with pytest.raises(SmoothingError, match=r"^mcf \(cotangent\): diverged at iteration \d: a "
                       r"vertex left the previous bounding box by [\d.]+ mean edge lengths"):
        meshsmooth.smooth(mesh, method="mcf", iterations=3)


def test_mcf_keeps_its_box_on_a_sound_mesh():
    mesh = bumpy_grid()
    V0 = mesh.V
    for V in meshsmooth.smoother(mesh, "mcf", dt=5.0).iterate(V0, 10):
        assert (V.min(axis=0) >= V0.min(axis=0) - 1e-12).all()
        assert (V.max(axis=0) <= V0.max(axis=0) + 1e-12).all()
        V0 = V


def test_solver_warnings_do_not_reach_the_terminal():
    """CHOLMOD prints 'not positive definite' with C printf on stdout; it is captured."""
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "from test_methods_robustness import with_zero_area_faces\n"
        "import meshsmooth\n"
        "m = with_zero_area_faces()\n"
        "V = meshsmooth.smooth(m, method='mcf', iterations=2).V\n"
        "print('finite', bool(abs(V).max() < 1e9))\n"
    ) % str(Path(__file__).parent)
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout == "finite True\n"
    assert "CHOLMOD" not in run.stderr


def cli(tmp_path, *args):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run([sys.executable, "-m", "meshsmooth", *args], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=120)


@pytest.mark.parametrize("args", [
    ["--method", "laplacian", "--lambda", "10"],
    ["--method", "taubin", "--mu", "-100"],
])
def test_cli_unstable_steps_exit_2_and_write_nothing(tmp_path, args):
    """The two reproductions of the issue: refused, or (allowed) stopped when they diverge."""
    run = cli(tmp_path, "smooth", "sphere", "o.obj", "--iterations", "20", *args)
    assert run.returncode == 2
    (line,) = run.stderr.strip().splitlines()
    assert "outside the stable range" in line or "amplify" in line
    run = cli(tmp_path, "smooth", "sphere", "o.obj", "--iterations", "20", "--allow-unstable",
              *args)
    assert run.returncode == 2
    (line,) = run.stderr.strip().splitlines()
    assert re.search(r"diverged (at|by) iteration \d+", line) and "stable range:" in line
    assert list(tmp_path.iterdir()) == []


# -- the HC Laplacian's stable beta --------------------------------------------------------
def test_hc_gain_is_the_iteration_on_an_eigenvector():
    """One HC iteration (scipy reference, original positions at zero) multiplies an
    eigenvector of the uniform averaging ``W`` by ``hc_transfer`` of its eigenvalue."""
    from meshsmooth.methods.hc_laplacian import hc_step, hc_transfer
    from meshsmooth.operators import averaging_laplacian

    mesh = meshsmooth.models.icosphere(1)
    L = averaging_laplacian(mesh.V, mesh.topology, "uniform")
    W = L.toarray() + np.eye(mesh.n_vertices)
    values, vectors = np.linalg.eig(W)
    for k in (0, int(np.argmin(values.real)), 7, 20):
        w, v = values[k].real, vectors[:, k].real
        V = np.column_stack([v, 2 * v, -v])
        for alpha, beta, meshlab in ((0.1, 0.5, False), (0.3, 0.2, False), (0.0, 0.5, True),
                                     (0.2, 0.1, True)):
            got = hc_step(V, np.zeros_like(V), L, alpha, beta, meshlab=meshlab)
            want = hc_transfer(w, alpha, beta, meshlab=meshlab) * V
            assert np.abs(got - want).max() <= 1e-12


def test_hc_is_stable_exactly_from_beta_one_half():
    """Sampled on w in [-1, 1] (the eigenvalues of an averaging matrix): the article's gain
    stays within [-1, 1] iff beta >= 1/2, MeshLab's sign iff beta >= 1/2 or alpha = 0."""
    from meshsmooth.methods.hc_laplacian import BETA_STABLE, hc_transfer

    w = np.linspace(-1.0, 1.0, 4001)
    for alpha in np.linspace(0.0, 1.0, 11):
        for beta in np.linspace(0.0, 1.0, 21):
            gain = np.abs(hc_transfer(w, alpha, beta)).max()
            assert (gain <= 1 + 1e-12) == (beta >= BETA_STABLE), (alpha, beta, gain)
            gain = np.abs(hc_transfer(w, alpha, beta, meshlab=True)).max()
            assert (gain <= 1 + 1e-12) == (beta >= BETA_STABLE or alpha == 0), (alpha, beta)


def test_hc_small_beta_is_refused_and_a_run_names_the_range():
    mesh = bumpy_grid()
    with pytest.raises(ParameterError, match=r"^hc-laplacian: beta=0\.0 amplifies .*stable: "
                       r"beta >= 1/2 \(any beta with variant=meshlab and alpha=0\)"):
        meshsmooth.smoother(mesh, "hc-laplacian", beta=0.0)
    meshsmooth.smoother(mesh, "hc-laplacian", alpha=0.0, beta=0.0, variant="meshlab")
    with pytest.raises(ParameterError, match="amplifies the mean"):
        meshsmooth.smoother(mesh, "hc-laplacian", alpha=0.1, beta=0.0, variant="meshlab")
    sm = meshsmooth.smoother(mesh, "hc-laplacian", beta=0.0, allow_unstable=True)
    with pytest.raises(SmoothingError, match=r"^hc-laplacian \(no weights\): diverged (at|by) "
                       r"iteration \d+.*: .*; stable range: beta >= 1/2"):
        sm.run(mesh.V, 300)


def test_strided_guard_schedule_and_message():
    """A run's guard checks every 32nd iteration and the run's last; a breach between checks
    is named "by iteration N" with the last one checked sound."""
    mesh = bumpy_grid()
    sm = meshsmooth.smoother(mesh, "laplacian")
    guard = DivergenceGuard(sm, mesh.V, strided=True)
    checked = []
    for t in range(1, 110):
        if guard.due(last=t == 41):
            checked.append(t)
        guard.check(mesh.V, last=t == 41)
    assert CHECK_STRIDE == 32
    assert checked == [32, 41, 64, 96] and guard.sound == 96
    guard = DivergenceGuard(sm, mesh.V, strided=True)
    for _ in range(68):  # sound through 64; 65..68 are not checked
        guard.check(mesh.V)
    c = mesh.V.mean(axis=0)
    X = c + 2.0 * GROWTH_LIMIT * (mesh.V - c)
    for _ in range(69, 96):
        guard.check(X)  # not due: passes unseen
    with pytest.raises(SmoothingError, match=r"diverged by iteration 96 \(checked sound at "
                       r"iteration 64; a run is checked every 32 iterations and at its last\): "
                       r"the bounding box diagonal grew to 2000 times"):
        guard.check(X)
    guard = DivergenceGuard(sm, mesh.V, strided=True)
    for _ in range(4):
        guard.check(X)  # before the first check: named from the start
    with pytest.raises(SmoothingError, match=r"diverged by iteration 5 \(checked sound at the "
                                             r"start; "):
        guard.check(X, last=True)
    # a flow held to a never-growing box is checked every iteration even when strided
    assert DivergenceGuard(meshsmooth.smoother(mesh, "mcf"), mesh.V, strided=True).strided is False


def test_a_guard_checks_a_box_given_by_another_pass():
    """verify() checks the iteration counted last against a box computed elsewhere (the pass
    mapping positions back): the same verdicts as check() on the positions."""
    from meshsmooth.kernels.bounds import box

    mesh = bumpy_grid()
    sm = meshsmooth.smoother(mesh, "laplacian")
    c = mesh.V.mean(axis=0)
    far = c + 2.0 * GROWTH_LIMIT * (mesh.V - c)
    guard = DivergenceGuard(sm, start=box(mesh.V), strided=True)
    guard.advance()
    assert guard.pending
    guard.verify(box(mesh.V))
    assert not guard.pending and guard.sound == 1
    guard.advance()
    with pytest.raises(SmoothingError, match=r"diverged at iteration 2: the bounding box "
                                             r"diagonal grew to 2000 times"):
        guard.verify(box(far))
    V = mesh.V.copy()
    V[7, 2] = np.inf
    guard = DivergenceGuard(sm, mesh.V)
    guard.advance()
    with pytest.raises(SmoothingError, match="iteration 1: a coordinate became non-finite"):
        guard.verify(box(V))


def test_run_checks_its_last_iteration_and_catches_a_late_divergence():
    """On the kernel path a run checks its final state whatever the stride: an unstable
    Laplacian (lam = 1.5: the highest frequencies grow by up to 2x an iteration) is caught
    however many iterations the run takes, and the error names an iteration within the
    stride of the first breach (found by :meth:`iterate`, which checks every iteration)."""
    mesh = bumpy_grid()
    sm = meshsmooth.smoother(mesh, "laplacian", lam=1.5, allow_unstable=True)

    def breach(run) -> int:
        with pytest.raises(SmoothingError, match=r"diverged (at|by) iteration \d+") as err:
            run()
        return int(re.search(r"iteration (\d+)", str(err.value)).group(1))

    first = breach(lambda: list(sm.iterate(mesh.V, 500)))
    assert first % CHECK_STRIDE  # a breach the stride can miss
    for n in (first, first + 3, first + CHECK_STRIDE + 5):
        caught = breach(lambda: sm.run(mesh.V, n))
        assert first <= caught <= min(n, first + CHECK_STRIDE - 1)
    assert np.isfinite(sm.run(mesh.V, first - 1)).all()  # sound until then


def test_box_of_many_blocks_is_numpys():
    """The bounding box runs in parallel blocks: equal to numpy's min/max, and a non-finite
    value in any block (here the last, partial one) is seen."""
    from meshsmooth.kernels.bounds import box

    X = np.random.default_rng(3).normal(size=(200_003, 3))
    lo, hi, finite = box(X)
    assert finite and np.array_equal(lo, X.min(axis=0)) and np.array_equal(hi, X.max(axis=0))
    for bad in (np.nan, np.inf, -np.inf):
        Y = X.copy()
        Y[-2, 1] = bad
        assert not box(Y)[2]


def test_an_automatic_run_checks_every_iteration_with_the_box_of_its_discrepancy_pass():
    """The automatic stop's D pass gives the guard its box: a step that throws the mesh out
    at the first iteration is refused there (not taken as a crossing of the target)."""
    mesh = bumpy_grid()
    sm = meshsmooth.smoother(mesh, "laplacian", lam=1e308, allow_unstable=True)
    with pytest.raises(SmoothingError, match=r"^laplacian \(uniform\): diverged at iteration 1: "
                                             r"the bounding box diagonal grew"):
        sm.run(mesh.V, "auto")
