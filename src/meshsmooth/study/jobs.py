"""Independent jobs of a study (curves of a comparison, figures, reruns of shown meshes) on
an executor, or one after the other in this process.

A job is ``(key, fn, args, kwargs)`` with ``fn`` a module-level function, so that it can be
sent to a worker process. :func:`run_jobs` submits every job at once (the executor's
workers take them as they become free) and returns the results by key; without an executor
the jobs run here, in order. The results do not depend on where a job ran: every job is
deterministic.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, wait

__all__ = ["run_jobs", "pool_for"]


def run_jobs(jobs, executor=None, *, done=None) -> dict:
    """Run ``jobs`` and return ``{key: result}``.

    Parameters
    ----------
    jobs : iterable of (key, fn, args, kwargs)
    executor : concurrent.futures executor, optional
        Where the jobs run (all submitted at once); None: in this process, in order.
    done : callable, optional
        Called as ``done(key, result)`` as each job finishes (in the order they finish).

    Returns
    -------
    dict

    Raises
    ------
    Exception
        The first exception a job raised (the other jobs are cancelled or waited for).
    """
    jobs = list(jobs)
    out = {}
    if executor is None:
        for key, fn, args, kwargs in jobs:
            out[key] = fn(*args, **kwargs)
            if done is not None:
                done(key, out[key])
        return out
    pending = {executor.submit(fn, *args, **kwargs): key for key, fn, args, kwargs in jobs}
    try:
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in finished:
                key = pending.pop(fut)
                out[key] = fut.result()
                if done is not None:
                    done(key, out[key])
    except BaseException:
        for fut in pending:
            fut.cancel()
        raise
    return out


def pool_for(processes: int | None, jobs: int, *, start: bool = False):
    """A pool running ``jobs`` jobs (one at a time per core, at most one per job,
    ``processes`` if given) on worker processes and this process (a
    :class:`~meshsmooth.study.driver_pool.DriverPool`: one worker process fewer to start),
    or None when one at a time is enough (run them here).

    With ``start``, the worker processes start now and import the modules a curve job needs
    (the methods, numba, the metrics and libigl) while this process still prepares the jobs;
    a pool starts a process only when a job is submitted otherwise.
    """
    import os

    from .driver_pool import DriverPool

    n = min(processes or os.cpu_count() or 1, jobs)
    if n <= 1:
        return None
    pool = DriverPool(n)
    if start:  # the queue hands these to the worker processes, which are free
        for _ in range(n - 1):
            pool.submit(_import_job_modules)
    return pool


def _import_job_modules() -> None:
    """A worker's first job under ``pool_for(start=True)``: import what curve jobs use."""
    from importlib import import_module

    from ..methods import registry

    for name in ("..metrics", ".compare"):
        import_module(name, __package__)
    registry.methods()
