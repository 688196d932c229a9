"""A pool whose workers are local processes and this process: ``n`` jobs at a time on
``n - 1`` worker processes and one thread here.

Every worker process pays its start before its first job: the interpreter, the imports
(numpy, scipy, numba, the methods), numba's set-up of its compiler target and the loading of
each compiled kernel from the cache, about a second of CPU time, and matplotlib's import on
its first figure. :class:`DriverPool` runs one job stream here, in a thread, instead of
starting one more process: this process has started already (``meshsmooth compare`` has
imported the methods, and set numba up if it added the noise); what its first jobs still
load here (the metrics, libigl, matplotlib, each method's kernels) a worker would load too.
On 2 cores ``meshsmooth compare`` runs on one worker process and this one.

How it works
------------
Jobs wait in one queue, in the order they were submitted, and go to whichever side is free:
the worker processes are given a job only when one of them has finished its previous one (at
most ``n - 1`` in flight, none queued ahead of time), and the thread here takes the next job
whenever it is free. A pool ending on short jobs (:func:`~meshsmooth.study.compare.
submission_order`) thus balances as a pool of ``n`` processes does.

A job run here gets copies of itself and its arguments (a pickle round trip, what sending
them to a process does), so it cannot change the caller's objects; its result is not copied.
The study's jobs are deterministic, and give the same results here and in a worker (tested
bit for bit on a small mesh, and to 1e-13 on one above ``SERIAL_BELOW`` vertices, where one
run once differed by 1 ulp: see the tests). Kernels launched by the thread here run on one
thread, as the workers' do (:func:`~meshsmooth.study.executors.one_numba_thread`: numba's
count is per thread, the caller's own is left alone), and their launches are serialized with
this process's others (``LAUNCH_LOCK``); BLAS and CHOLMOD keep this process's thread counts
(the workers run with one thread each). What a job run here writes to the standard output
from compiled code is captured as in a worker (:func:`meshsmooth.numerics.sparse.
native_output`; standard error is left to the main thread), and its warnings go through this
process's warning display.

An interruption (Ctrl-C) reaches the main thread only: the job running here goes on to its
end or to the end of the process (the thread is a daemon), the queued jobs are cancelled by
``shutdown(cancel_futures=True)``. A worker process that dies fails its job with the pool's
``BrokenProcessPool`` (and the next job handed to it); the jobs still queued then run here,
unless the caller cancels them (:func:`~meshsmooth.study.jobs.run_jobs` does, on the first
error).
"""

from __future__ import annotations

import pickle
import threading
from collections import deque
from concurrent.futures import CancelledError, Future

__all__ = ["DriverPool"]


class DriverPool:
    """``workers`` jobs at a time: ``workers - 1`` local worker processes
    (:func:`~meshsmooth.study.executors.local_executor`) and a thread of this process.

    A ``concurrent.futures``-style executor (``submit``, ``shutdown``, context manager).

    Parameters
    ----------
    workers : int
        Jobs run at the same time, at least 2 (one process: run the jobs here instead).
    """

    def __init__(self, workers: int):
        from .executors import local_executor

        if workers < 2:
            raise ValueError(f"a DriverPool runs at least 2 jobs at a time, got {workers}")
        self.workers = workers
        self._processes = local_executor(workers - 1)
        self._queue: deque = deque()
        self._changed = threading.Condition()
        self._in_processes = 0
        self._closed = False  # no new jobs
        self._processes_open = True  # the worker processes still take jobs
        self._thread = threading.Thread(target=self._run_here, name="meshsmooth-driver-job",
                                        daemon=True)
        self._thread.start()

    def submit(self, fn, *args, **kwargs) -> Future:
        """Queue ``fn(*args, **kwargs)``; it runs on the first side that is free."""
        future: Future = Future()
        with self._changed:
            if self._closed:
                raise RuntimeError("cannot submit a job to a pool that was shut down")
            self._queue.append((future, fn, args, kwargs))
            started = self._feed_processes()
            self._changed.notify()
        self._watch(started)
        return future

    def _feed_processes(self) -> list:
        """Give the worker processes queued jobs while one of them is free (lock held);
        returns the ``(future, the processes' future)`` pairs of the jobs given, for
        :meth:`_watch`."""
        started = []
        while self._processes_open and self._in_processes < self.workers - 1 and self._queue:
            future, fn, args, kwargs = self._queue.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            try:
                inner = self._processes.submit(fn, *args, **kwargs)
            except BaseException as error:  # a broken pool (a worker died): no more there
                self._processes_open = False
                future.set_exception(error)
                self._changed.notify_all()
                if not isinstance(error, Exception):  # an interrupt goes on, the jobs
                    self._watch(started)  # given before it watched (the lock is an RLock)
                    raise
                break
            self._in_processes += 1
            started.append((future, inner))
        return started

    def _watch(self, started) -> None:
        """Pass on the outcomes of the jobs just given to the processes (attached with the
        lock released: a job already done runs its relay at once, in this thread)."""
        for future, inner in started:
            inner.add_done_callback(lambda done, future=future: self._relay(future, done))

    def _relay(self, future: Future, done: Future) -> None:
        """A worker process finished ``done``: pass its outcome on, then feed the next job."""
        try:
            if done.cancelled():
                future.set_exception(CancelledError())
            elif done.exception() is not None:
                future.set_exception(done.exception())
            else:
                future.set_result(done.result())
        finally:
            with self._changed:
                self._in_processes -= 1
                started = self._feed_processes()
            self._watch(started)

    def _run_here(self) -> None:
        """The thread here: the next queued job, until the pool is shut down and empty."""
        from .executors import one_numba_thread

        one_numba_thread()  # as in the worker processes (numba's count is per thread)
        while True:
            with self._changed:
                while not self._queue and not self._closed:
                    self._changed.wait()
                if not self._queue:
                    return
                future, fn, args, kwargs = self._queue.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            try:  # what a worker process receives: copies of the job and its arguments
                fn, args, kwargs = pickle.loads(pickle.dumps((fn, args, kwargs)))
                result = fn(*args, **kwargs)
            except BaseException as error:  # the job's outcome, as a process would pass it
                future.set_exception(error)
            else:
                future.set_result(result)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """No new jobs. With ``cancel_futures`` the queued ones are cancelled; with ``wait``
        this returns when every job has finished, else the queued ones still run here (the
        thread is a daemon: it ends with this process)."""
        with self._changed:
            self._closed = True
            if cancel_futures:
                while self._queue:
                    self._queue.popleft()[0].cancel()
            self._changed.notify_all()
        if wait:  # the thread returns when the queue is empty
            self._thread.join()
        with self._changed:
            self._processes_open = False
        self._processes.shutdown(wait=wait, cancel_futures=cancel_futures)

    def __enter__(self) -> "DriverPool":
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown(cancel_futures=exc[0] is not None)
