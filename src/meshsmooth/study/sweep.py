"""Running a sweep: every task of a configuration, on an executor, into a results store.

The driver submits tasks to a ``concurrent.futures`` executor (local processes or Dask),
and writes each finished task to the :class:`~meshsmooth.study.store.ResultStore` in its own
transaction as soon as it finishes. Tasks already done in the store are skipped, so a
killed sweep resumes where it stopped. A task that raises is stored as ``failed`` with its
error text and the sweep goes on; a worker process that dies has its tasks resubmitted up
to ``max_attempts`` times.

One sweep at a time runs on a store (:mod:`~meshsmooth.study.lease`). When the executor
itself is lost (a Dask scheduler gone: its futures are cancelled; no worker for too long),
the sweep stops with :class:`~meshsmooth.study.executors.ExecutorLostError` and records
nothing for the unfinished tasks, so that a rerun does them.
"""

from __future__ import annotations

import datetime as _dt
import os
import socket
import time
from concurrent.futures import FIRST_COMPLETED, CancelledError, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

from ..progress import Progress
from .executors import ExecutorLostError
from .lease import hold_lease
from .store import ResultStore, pack_states
from .sweep_config import Task

__all__ = ["execute_task", "run_sweep", "SweepSummary"]


@lru_cache(maxsize=8)
def _mesh(spec: str):
    from ..models import resolve

    return resolve(spec)


@lru_cache(maxsize=8)
def _reference(spec: str):
    from ..metrics import Reference

    return Reference(_mesh(spec))


@lru_cache(maxsize=32)
def _noisy(spec: str, sigma, direction, fraction, kind, seed, region=None):
    from ..noise import add_noise
    from .sweep_config import NOISE_REGIONS

    return add_noise(_mesh(spec), sigma=sigma, direction=direction, fraction=fraction,
                     kind=kind, seed=seed, region=NOISE_REGIONS[region] if region else None)


@lru_cache(maxsize=8)
def _given(reference: str, noisy: str):
    """The noisy mesh of a pair, checked against its reference's connectivity."""
    import numpy as np

    from ..errors import MeshValidationError

    mesh = _mesh(noisy)
    if mesh.F.shape != _mesh(reference).F.shape or not np.array_equal(mesh.F, _mesh(reference).F):
        raise MeshValidationError(f"{noisy}: not the same connectivity as {reference}")
    return mesh


def execute_task(task: Task, method=None) -> dict:
    """Run one task in the current process and return its row for the store.

    Meshes, references and noisy meshes are cached per process, so a worker that runs many
    tasks on one mesh loads it and builds its spatial index once. ``method`` is the task's
    method class, given by the driver: unpickling it in a worker imports the module that
    defines it, so a method defined outside the package (a plug-in, a script, a test) runs
    in the workers as it does in the driver.
    """
    from .protocol import run_curve

    start, start_cpu = time.perf_counter(), time.process_time()
    if task.noisy is not None:
        noisy = _given(task.mesh, task.noisy)
    else:
        noisy = _noisy(task.mesh, task.sigma, task.direction, task.fraction, task.kind,
                       task.seed, task.region)
    extra = {} if task.min_iterations is None else {"min_iterations": task.min_iterations}
    states = {} if task.keep_shown else None
    r = run_curve(_reference(task.mesh), noisy, method or task.method, weights=task.weights,
                  params=dict(task.params), max_iterations=task.max_iterations, label=task.label,
                  extend_to=task.extend_to, states=states, **extra)
    return {
        "status": "done",
        "tau": r.tau, "argmin_E_v": r.argmin_E_v, "argmin_E_n": r.argmin_E_n,
        "E_v_0": r.E_v[0], "E_n_0": r.E_n[0],
        "E_v_at_tau": r.E_v_at_tau, "E_n_at_tau": r.E_n_at_tau,
        "E_v_at_5tau": r.E_v_at_5tau, "E_n_at_5tau": r.E_n_at_5tau,
        "iterations": r.iterations, "minimum_reached": int(r.minimum_reached),
        "seconds_per_iteration": r.seconds_per_iteration,
        "cpu_seconds_per_iteration": r.cpu_seconds_per_iteration,
        "ended": r.ended, "ended_at": r.ended_at, "steady_state": r.steady_state,
        "auto_iterations": r.auto_iterations, "auto_criterion": r.auto_criterion,
        "E_v_at_auto": r.E_v_at_auto, "E_n_at_auto": r.E_n_at_auto,
        "auto_noise": r.auto_noise,
        "curve_E_v": r.E_v, "curve_E_n": r.E_n, "curve_D": r.discrepancy,
        "curve_dN": r.normal_change,
        "shown_states": pack_states(states) if states else None,
        "seconds": time.perf_counter() - start,
        "cpu_seconds": time.process_time() - start_cpu,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _describe(task: Task) -> dict:
    d = task.description()
    return {
        "task_key": task.key, "mesh": d["mesh"], "mesh_hash": task.mesh_hash,
        "sigma": task.sigma, "direction": task.direction, "fraction": task.fraction,
        "kind": task.kind, "seed": task.seed, "method": task.method, "weights": task.weights,
        "label": task.label, "params": dict(task.params), "max_iterations": task.max_iterations,
        "meshsmooth_version": d["meshsmooth_version"], "task": asdict(task),
    }


class SweepSummary(dict):
    """Counts of a sweep run: ``done``, ``failed``, ``skipped``, ``total``, ``interrupted``."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


#: Seconds between the driver's checks of its executor while no task finishes.
POLL_SECONDS = 1.0


def run_sweep(tasks, store: ResultStore, make_executor, *, resume: bool = True,
              max_attempts: int = 3, max_in_flight: int | None = None,
              progress: bool = False, take_over: bool = False) -> SweepSummary:
    """Run ``tasks`` on executors made by ``make_executor()`` and store every result.

    Parameters
    ----------
    tasks : list of Task
    store : ResultStore
        Written by this (driver) process only, one transaction per finished task.
    make_executor : callable
        Returns a new ``concurrent.futures`` executor; called again after a local worker
        process died (a broken pool cannot be reused).
    resume : bool
        Skip the tasks already ``done`` in the store.
    max_attempts : int
        Attempts per task when worker processes die; a task that raises is not retried.
    max_in_flight : int, optional
        Bound on submitted but unfinished tasks (default: 4 per core), so that a very large
        sweep does not queue everything at once.
    progress : bool
        Report the tasks finished on stderr: a bar (done / failed / remaining, ETA) on a
        terminal, else one line per finished task (:mod:`meshsmooth.progress`).
    take_over : bool
        Take the store's lease even from a holder on another host (one that died).

    Returns
    -------
    SweepSummary
        ``interrupted`` is True after Ctrl-C; everything finished before it is kept.

    Raises
    ------
    StoreBusyError
        When another live sweep holds the store.
    ExecutorLostError
        When the executor was lost; the finished tasks are kept, the others unrecorded.
    """
    with hold_lease(store.conn, where=f"store {store.path}", force=take_over):
        return _run_sweep(tasks, store, make_executor, resume=resume,
                          max_attempts=max_attempts, max_in_flight=max_in_flight,
                          progress=progress)


def _run_sweep(tasks, store, make_executor, *, resume, max_attempts, max_in_flight,
               progress) -> SweepSummary:
    from ..methods import registry

    classes = {t.method: registry.get(t.method) for t in tasks}
    done_keys = store.done_keys() if resume else set()
    pending = [t for t in tasks if t.key not in done_keys]
    summary = SweepSummary(total=len(tasks), skipped=len(tasks) - len(pending), done=0,
                           failed=0, interrupted=False)
    attempts = {t.key: 0 for t in pending}
    bound = max_in_flight or 4 * (os.cpu_count() or 1)
    bar = Progress(len(tasks), desc="sweep", unit="task",
                   initial=summary["skipped"]) if progress else None
    queue = list(reversed(pending))
    executor = make_executor()
    in_flight = {}
    try:
        while queue or in_flight:
            while queue and len(in_flight) < bound:
                task = queue.pop()
                attempts[task.key] += 1
                in_flight[executor.submit(execute_task, task, classes[task.method])] = task
            finished, _ = wait(list(in_flight), timeout=POLL_SECONDS,
                               return_when=FIRST_COMPLETED)
            _check(executor)
            broken = False
            for fut in finished:
                task = in_flight.pop(fut)
                row = _describe(task)
                row["attempts"] = attempts[task.key]
                try:
                    row.update(fut.result())
                except CancelledError:  # only the executor cancels: it is lost
                    _check(executor)
                    raise ExecutorLostError("the executor cancelled the tasks") from None
                except BrokenProcessPool:
                    broken = True
                    if attempts[task.key] < max_attempts:
                        queue.append(task)
                        continue
                    row.update(status="failed", error="worker process died")
                except Exception as exc:  # noqa: BLE001 - a task's failure is data
                    row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
                row["finished_at"] = _now()
                store.put(row)
                summary[row["status"]] += 1
                if bar is not None:
                    _advance(bar, summary, task, row)
            if broken:
                for fut, task in in_flight.items():
                    queue.append(task)  # the broken pool lost them too
                in_flight.clear()
                executor.shutdown(wait=False, cancel_futures=True)
                executor = make_executor()
    except KeyboardInterrupt:
        summary["interrupted"] = True
        executor.shutdown(wait=False, cancel_futures=True)
        executor = None
    except ExecutorLostError as exc:
        unfinished = len(in_flight) + len(queue)
        executor.shutdown(wait=False, cancel_futures=True)
        executor = None
        raise ExecutorLostError(
            f"{exc}; {summary['done'] + summary['failed']} tasks were recorded, the "
            f"{unfinished} unfinished ones were not: rerun the sweep to do them"
        ) from None
    finally:
        if executor is not None:
            executor.shutdown(wait=True)
        if bar is not None:
            bar.close()
    return summary


def _check(executor) -> None:
    """Raise :class:`ExecutorLostError` if the executor says it cannot run tasks."""
    check = getattr(executor, "check", None)
    if check is not None:
        check()


def _advance(bar, summary, task, row) -> None:
    """One more task finished: its line (or the bar's counts on a terminal)."""
    remaining = summary["total"] - summary["skipped"] - summary["done"] - summary["failed"]
    where = f"{Path(str(task.mesh)).name} sigma {task.sigma:g} seed {task.seed}"
    if row["status"] == "done":
        detail = f"done, {row.get('iterations')} iterations, tau = {row.get('tau'):g}" + (
            "" if row.get("minimum_reached", 1) else ", minimum not reached")
    else:
        detail = f"failed: {row.get('error')}"
    bar.finished(f"{where} {task.label}", detail,
                 postfix={"done": summary["done"] + summary["skipped"],
                          "failed": summary["failed"], "remaining": remaining})
