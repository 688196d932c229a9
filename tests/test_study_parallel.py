"""The study's jobs on worker processes: curves, reruns and figures give what a run in one
process gives, bit for bit, and a pool lent to a sweep keeps its workers for the figures."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from meshsmooth import add_noise, models
from meshsmooth.methods import registry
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


def _slow_pid(seconds):
    time.sleep(seconds)
    return os.getpid()


def _appended(items):
    items.append("job")
    return items


def test_a_driver_pool_runs_each_job_once_here_and_on_its_worker():
    with DriverPool(2) as pool:
        jobs = [(k, _slow_pid, (0.02,), {}) for k in range(12)]
        pids = run_jobs(jobs, pool)
        assert sorted(pids) == list(range(12))
        here = [k for k, pid in pids.items() if pid == os.getpid()]
        # the first job goes to the (free) worker process, the thread here takes the next
        assert 0 not in here and 1 in here and len(set(pids.values())) == 2
        # a job gets copies of its arguments wherever it runs
        items = ["mine"]
        results = run_jobs([(k, _appended, (items,), {}) for k in range(4)], pool)
        assert items == ["mine"] and all(r == ["mine", "job"] for r in results.values())


def test_a_driver_pool_passes_on_errors_and_cancels_what_waits():
    pool = DriverPool(2)
    try:
        failed = [pool.submit(_fail, k) for k in range(2)]  # one on each side
        for k, f in enumerate(failed):
            with pytest.raises(ValueError, match=f"job {k} failed"):
                f.result()
        running = [pool.submit(_slow_pid, 0.5) for _ in range(2)]
        time.sleep(0.2)  # both sides busy
        waiting = [pool.submit(_slow_pid, 0.0) for _ in range(3)]
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    assert all(f.cancelled() for f in waiting)
    assert sorted(f.result() == os.getpid() for f in running) == [False, True]
    with pytest.raises(RuntimeError, match="shut down"):
        pool.submit(_pid, 0)


def test_curves_and_figures_on_a_driver_pool_equal_those_of_one_process(meshes, tmp_path):
    ref, noisy = meshes
    here = compare(ref, noisy, variants=VARIANTS, max_iterations=40)
    with DriverPool(2) as pool:
        there = compare(ref, noisy, variants=VARIANTS, max_iterations=40, executor=pool)
        for a, b in zip(here.results, there.results):
            assert a.E_v == b.E_v and a.E_n == b.E_n, (a.label, _first_difference(a, b))
        paths_here = write_comparison(here, tmp_path / "here")
        paths_there = write_comparison(there, tmp_path / "there", executor=pool)
    for name in ("curves_t", "renders", "error_E_n"):
        assert paths_here[name].read_bytes() == paths_there[name].read_bytes(), name
