"""The study's jobs on worker processes: curves, reruns and figures give what a run in one
process gives, bit for bit, and a pool lent to a sweep keeps its workers for the figures."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from meshsmooth import add_noise, models
from meshsmooth.methods import registry
from meshsmooth.study import compare as _compare_module
from meshsmooth.study.compare import compare, submission_order
from meshsmooth.study.driver_pool import DriverPool
from meshsmooth.study.executors import ReusablePool, local_executor
from meshsmooth.study.jobs import pool_for, run_jobs
from meshsmooth.study.report import write_comparison

VARIANTS = [("laplacian", "uniform"), ("taubin", "cotangent"), ("normal-mean", None),
            ("mcf", "cotangent", {"preserve_volume": True})]


@pytest.fixture(scope="module")
def meshes():
    ref = models.icosphere(3)
    return ref, add_noise(ref, sigma=0.4, seed=5)


@pytest.fixture(scope="module")
def pool():
    with ReusablePool(2) as p:
        yield p()


def test_curves_on_worker_processes_equal_those_of_one_process(meshes, pool):
    ref, noisy = meshes
    here = compare(ref, noisy, variants=VARIANTS, max_iterations=40)
    there = compare(ref, noisy, variants=VARIANTS, max_iterations=40, executor=pool)
    assert [r.label for r in there.results] == [r.label for r in here.results]
    for a, b, sa, sb in zip(here.results, there.results, here.states, there.states):
        # bit for bit (the message names the first iteration that differs)
        assert a.E_v == b.E_v and a.E_n == b.E_n, (a.label, _first_difference(a, b))
        assert (a.tau, a.E_n_at_5tau, a.discrepancy) == (b.tau, b.E_n_at_5tau, b.discrepancy)
        assert sorted(sa) == sorted(sb)
        for t in sa:
            assert np.array_equal(sa[t], sb[t])


def _first_difference(a, b):
    """The first iteration where two results' curves differ, with both values."""
    for name in ("E_v", "E_n"):
        x, y = getattr(a, name), getattr(b, name)
        t = next((t for t, (u, v) in enumerate(zip(x, y)) if u != v), min(len(x), len(y)))
        if t < max(len(x), len(y)):
            return name, t, x[t:t + 1], y[t:t + 1], len(x), len(y)
    return None


def test_figures_drawn_on_worker_processes_are_the_same_files(meshes, pool, tmp_path):
    ref, noisy = meshes
    comp = compare(ref, noisy, variants=VARIANTS[:2], max_iterations=20)
    comp.states = [{} for _ in comp.results]  # the meshes at τ and 5τ are rerun
    here = write_comparison(comp, tmp_path / "here")
    there = write_comparison(comp, tmp_path / "there", executor=pool)
    assert set(here) == set(there)
    for name in ("curves_t", "curves_tau", "renders", "error_E_v", "error_E_n", "csv"):
        assert here[name].read_bytes() == there[name].read_bytes(), name


def _pid(_):
    return os.getpid()


def test_a_lent_pool_keeps_its_workers_until_closed_or_cancelled():
    with ReusablePool(1) as lent:
        first = lent().submit(_pid, 0).result()
        lent.shutdown(wait=True)  # what run_sweep does at its end
        assert lent().submit(_pid, 0).result() == first
        lent.shutdown(wait=False, cancel_futures=True)  # a broken pool, an interrupt
        assert lent().submit(_pid, 0).result() != first
    assert lent._pool is None


def _fail(x):
    raise ValueError(f"job {x} failed")


def test_run_jobs_returns_results_by_key_and_raises_the_jobs_error():
    jobs = [(k, divmod, (k, 3), {}) for k in range(7)]
    assert run_jobs(jobs) == {k: divmod(k, 3) for k in range(7)}
    seen = []
    with local_executor(2) as ex:
        assert run_jobs(jobs, ex, done=lambda k, r: seen.append(k)) == run_jobs(jobs)
        assert sorted(seen) == list(range(7))
        with pytest.raises(ValueError, match="job 2 failed"):
            run_jobs([(2, _fail, (2,), {})], ex)


def test_the_denoisers_curves_are_submitted_first_the_rest_in_their_order():
    names = ["laplacian", "bilateral-normal", "taubin", "l0", "simple", "guided-normal"]
    order = submission_order([registry.get(n) for n in names])
    assert [names[i] for i in order] == ["bilateral-normal", "l0", "guided-normal",
                                         "laplacian", "taubin", "simple"]


def test_a_started_pool_has_its_worker_processes_running_before_any_job():
    import multiprocessing

    before = set(multiprocessing.active_children())
    pool = pool_for(3, 5, start=True)
    try:
        assert isinstance(pool, DriverPool) and pool.workers == 3
        # three jobs at a time: two worker processes and this process
        assert len(set(multiprocessing.active_children()) - before) == 2
    finally:
        pool.shutdown()
    assert pool_for(3, 1, start=True) is None  # one job: run here


def _marked(directory, key, seconds):
    """Record this run of job ``key`` (a second run of the same key fails), then wait."""
    os.close(os.open(os.path.join(directory, f"{key}.ran"), os.O_CREAT | os.O_EXCL))
    time.sleep(seconds)
    return os.getpid()


def _fail_in(x):
    raise ValueError(f"job {x} failed in {os.getpid()}")


def _held(directory, key, items=None, fail=False):
    """Say this job started, wait until ``release`` exists (at most a minute), then append
    to ``items`` or fail; returns where it ran and on how many numba threads."""
    import numba

    open(os.path.join(directory, f"{key}.started"), "w").close()
    deadline = time.monotonic() + 60
    while not os.path.exists(os.path.join(directory, "release")) and time.monotonic() < deadline:
        time.sleep(0.01)
    if fail:
        _fail_in(key)
    if items is not None:
        items.append("job")
    return os.getpid(), numba.get_num_threads(), items


def _die_unless_in(pid):
    if os.getpid() != pid:  # the worker process ends; run here, the job only returns
        os._exit(3)
    return pid


def _hold_both(pool, directory, **kwargs):
    """Two held jobs, started: one on the worker process, one here (each side holds one)."""
    held = [pool.submit(_held, str(directory), k, **kwargs) for k in range(2)]
    deadline = time.monotonic() + 60
    while not all((directory / f"{k}.started").exists() for k in range(2)):
        assert time.monotonic() < deadline, "the two held jobs never both started"
        time.sleep(0.01)
    return held


def _release(directory):
    (directory / "release").touch()


def test_a_driver_pool_runs_each_job_once_here_and_on_its_worker(tmp_path):
    here = os.getpid()
    with DriverPool(2) as pool:
        # the first job goes to the worker process (free, nothing queued before it)
        worker = pool.submit(_pid, 0).result()
        assert worker != here
        runs = tmp_path / "runs"
        runs.mkdir()
        pids = run_jobs([(k, _marked, (str(runs), k, 0.05), {}) for k in range(16)], pool)
        # one job held on each side: both get copies of the arguments, both run numba's
        # kernels on one thread (numba's count is per thread: this one's is kept)
        items = ["mine"]
        held = _hold_both(pool, tmp_path, items=items)
        _release(tmp_path)
        done = [f.result(timeout=60) for f in held]
    assert sorted(pids) == list(range(16))
    assert sorted(p.name for p in runs.iterdir()) == sorted(f"{k}.ran" for k in range(16))
    # both took jobs, and the worker was handed more than its first
    assert set(pids.values()) == {here, worker}
    assert sum(pid == worker for pid in pids.values()) >= 2
    assert sorted(pid for pid, _, _ in done) == sorted([here, worker])
    assert items == ["mine"] and all(got == ["mine", "job"] for _, _, got in done)
    assert [n for _, n, _ in done] == [1, 1]
    import numba

    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS


def test_a_driver_pool_passes_on_errors_and_cancels_what_waits(tmp_path):
    here = os.getpid()
    pool = DriverPool(2)
    try:
        worker = pool.submit(_pid, 0).result()
        fails = tmp_path / "fail"
        fails.mkdir()
        failing = _hold_both(pool, fails, fail=True)  # one failure on each side
        _release(fails)
        messages = [str(f.exception(timeout=60)) for f in failing]
        assert sorted(m.split(" in ")[0] for m in messages) == ["job 0 failed", "job 1 failed"]
        assert sorted(int(m.rsplit(" ", 1)[1]) for m in messages) == sorted([worker, here])
        held = _hold_both(pool, tmp_path)  # both sides busy
        waiting = [pool.submit(_pid, 0) for _ in range(3)]
        pool.shutdown(wait=False, cancel_futures=True)
        _release(tmp_path)
        assert sorted(f.result(timeout=60)[0] for f in held) == sorted([worker, here])
        assert all(f.cancelled() for f in waiting)
        with pytest.raises(RuntimeError, match="shut down"):
            pool.submit(_pid, 0)
    finally:
        pool.shutdown()


def test_a_driver_pool_whose_worker_dies_fails_its_jobs_instead_of_hanging():
    from concurrent.futures import wait
    from concurrent.futures.process import BrokenProcessPool

    with DriverPool(2) as pool:
        pool.submit(_pid, 0).result()
        dying = pool.submit(_die_unless_in, os.getpid())  # the free worker takes it
        rest = [pool.submit(time.sleep, 0.05) for _ in range(6)]
        done, not_done = wait([dying, *rest], timeout=60)
    assert not not_done
    assert isinstance(dying.exception(), BrokenProcessPool)
    # each of the others ran here or failed with the pool
    assert all(f.exception() is None or isinstance(f.exception(), BrokenProcessPool)
               for f in rest)


def test_curves_and_figures_on_a_driver_pool_equal_those_of_one_process(meshes, tmp_path):
    ref, noisy = meshes
    here = compare(ref, noisy, variants=VARIANTS, max_iterations=40)
    with DriverPool(2) as pool:
        there = compare(ref, noisy, variants=VARIANTS, max_iterations=40, executor=pool)
        paths_here = write_comparison(here, tmp_path / "here")
        paths_there = write_comparison(there, tmp_path / "there", executor=pool)
    for a, b, sa, sb in zip(here.results, there.results, here.states, there.states):
        assert a.E_v == b.E_v and a.E_n == b.E_n, (a.label, _first_difference(a, b))
        assert (a.tau, a.E_n_at_5tau, a.discrepancy) == (b.tau, b.E_n_at_5tau, b.discrepancy)
        assert sorted(sa) == sorted(sb) and all(np.array_equal(sa[t], sb[t]) for t in sa)
    for name in ("curves_t", "curves_tau", "renders", "error_E_v", "error_E_n"):
        assert paths_here[name].read_bytes() == paths_there[name].read_bytes(), name
    assert not _compare_module._REFERENCES  # the index built here is dropped with the run


def test_curves_on_a_driver_pool_above_the_serial_size_equal_those_of_one_process():
    # above SERIAL_BELOW vertices the kernels here run on two threads, on one while the
    # worker computes. To rounding, not bit for bit: one run of this comparison gave a
    # normal-mean E_v 1 ulp apart (0.002186439559505795 against 0.0021864395595057955, its
    # curve run in a new worker process) while the kernels were being recompiled; it was
    # not reproduced in 30 runs after, nor with one thread against two in separate processes
    ref = models.icosphere(6)
    noisy = add_noise(ref, sigma=0.4, seed=5)
    variants = VARIANTS[:3]  # uniform and cotangent weights, a normal filter (MCF: ~15 s more)
    here = compare(ref, noisy, variants=variants, max_iterations=4)
    with DriverPool(2) as pool:
        there = compare(ref, noisy, variants=variants, max_iterations=4, executor=pool)
    for a, b in zip(here.results, there.results):
        np.testing.assert_allclose(b.E_v, a.E_v, rtol=1e-13, err_msg=a.label)
        np.testing.assert_allclose(b.E_n, a.E_n, rtol=1e-13, err_msg=a.label)
        assert (a.tau, a.iterations) == (b.tau, b.iterations)
