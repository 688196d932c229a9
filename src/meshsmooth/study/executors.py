"""Where sweep tasks run: local processes, or a Dask cluster, behind the
``concurrent.futures`` interface.

Local worker processes die with their driver: each one watches its parent process (a daemon
thread polls the parent's pid every :data:`PARENT_POLL_SECONDS`, which changes when the
parent dies and the worker is adopted; on Linux the kernel is also asked for ``SIGKILL`` on
the parent's death, ``prctl(PR_SET_PDEATHSIG)``), so a driver killed with ``SIGKILL`` leaves
no worker blocked forever on its task queue.

Dask is optional (``pip install 'meshsmooth[dask]'``) and imported only here, only when a
Dask executor is asked for.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from ..errors import MeshsmoothError, MissingDependencyError

__all__ = ["local_executor", "ReusablePool", "dask_executor", "single_threaded_worker",
           "one_numba_thread", "local_worker_init", "watch_parent", "PARENT_POLL_SECONDS",
           "ExecutorLostError", "CONNECT_TIMEOUT", "WORKER_TIMEOUT"]

#: Seconds to wait for a Dask scheduler to answer (``--connect-timeout``).
CONNECT_TIMEOUT = 10.0

#: Seconds a Dask sweep may go without any worker before it is an error (``--worker-timeout``).
WORKER_TIMEOUT = 60.0


class ExecutorLostError(MeshsmoothError):
    """The executor can no longer run tasks: its scheduler is gone, or it has had no worker
    for too long. Tasks not finished are left unrecorded, so that a rerun does them."""

#: How often a local worker checks that its driver is alive.
PARENT_POLL_SECONDS = 0.5


def single_threaded_worker() -> None:
    """Process initializer: one compute thread per worker process (no oversubscription)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"


def one_numba_thread() -> None:
    """Run this thread's numba kernels on one thread.

    ``NUMBA_NUM_THREADS`` is read when numba is imported, and a spawned worker has imported
    it before its initializer runs (unpickling the initializer imports meshsmooth): numba's
    count is set here instead. It is per thread, so it also serves a thread that runs jobs
    beside a caller's (:class:`~meshsmooth.study.driver_pool.DriverPool`). Small launches
    then keep numba's count as it is (:func:`meshsmooth.kernels.jit.launch` changes and
    restores it otherwise: ~15 us a launch, 6-15 % of a curve on a mesh of a few thousand
    vertices).
    """
    import numba

    numba.set_num_threads(1)


def watch_parent(parent_pid: int, *, interval: float = PARENT_POLL_SECONDS) -> None:
    """End this process as soon as ``parent_pid`` is no longer its parent (see the notes)."""
    if sys.platform.startswith("linux"):
        _parent_death_signal()
    if os.getppid() != parent_pid:  # the parent died before we got here
        os._exit(1)

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(interval)
        os._exit(1)  # no cleanup: the driver that would receive results is gone

    threading.Thread(target=watch, name="meshsmooth-parent-watch", daemon=True).start()


def _parent_death_signal() -> None:
    """Linux: have the kernel send SIGKILL to this process when its parent thread exits."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1  # noqa: N806 - the name of <sys/prctl.h>
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl: the thread suffices
        pass


def local_worker_init(parent_pid: int) -> None:
    """Initializer of the local worker processes: one compute thread, and death with the
    driver ``parent_pid``."""
    single_threaded_worker()
    one_numba_thread()
    watch_parent(parent_pid)


def local_executor(workers: int | None = None) -> ProcessPoolExecutor:
    """A pool of ``workers`` local processes (default: one per core).

    Worker processes are started with the ``spawn`` method, so that they do not inherit
    locks or thread pools of the driver, and die with the driver (see the module notes).
    """
    import multiprocessing

    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=local_worker_init, initargs=(os.getpid(),))


class ReusablePool:
    """A pool of local worker processes (:func:`local_executor`) that outlives the run it is
    lent to: a factory of executors for :func:`~meshsmooth.study.sweep.run_sweep` whose
    ``shutdown`` keeps the workers (already started, their meshes and indices cached) for
    the next jobs, such as the figures after a sweep. A shutdown that cancels (a broken
    pool, an interrupt) ends them, and the next call starts a new pool.

    Parameters
    ----------
    workers : int, optional
        Processes (default: one per core).
    """

    def __init__(self, workers: int | None = None):
        self.workers = workers
        self._pool = None

    def __call__(self) -> "ReusablePool":
        """The executor (this object), with a live pool."""
        if self._pool is None:
            self._pool = local_executor(self.workers)
        return self

    def submit(self, fn, *args, **kwargs):
        return self()._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Keep the workers, unless ``cancel_futures`` (then end them, as :meth:`close`)."""
        if cancel_futures:
            self.close(wait=wait, cancel_futures=True)

    def close(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """End the workers."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=wait, cancel_futures=cancel_futures)

    def __enter__(self) -> "ReusablePool":
        return self

    def __exit__(self, *exc) -> None:
        self.close(cancel_futures=exc[0] is not None)


class DaskExecutor:
    """A ``concurrent.futures`` executor on a Dask ``distributed.Client``.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:port``).
    workers : int, optional
        Without a scheduler: start a ``LocalCluster`` of this many single-threaded worker
        processes.
    connect_timeout : float
        Seconds to wait for the scheduler; an address that does not answer as a Dask
        scheduler in time (a wrong protocol, a port of another server or of none) is a
        one-line :class:`~meshsmooth.errors.MeshsmoothError`.
    worker_timeout : float
        Seconds without any worker after which :meth:`check` raises.

    Notes
    -----
    When the scheduler is lost, Dask cancels every unfinished future; the sweep driver
    (:func:`~meshsmooth.study.sweep.run_sweep`) asks :meth:`lost` why and stops without
    recording those tasks. Dask's own log records of the lost connection are kept off the
    terminal (loggers ``distributed.*`` of the driver at ``CRITICAL``).
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None, *,
                 connect_timeout: float = CONNECT_TIMEOUT,
                 worker_timeout: float = WORKER_TIMEOUT):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise MissingDependencyError("distributed", "dask", "Dask sweeps") from None
        self.cluster = None
        self.address = scheduler or "the local Dask cluster"
        self.worker_timeout = float(worker_timeout)
        self._no_worker_since = None
        _quiet_dask_logs()
        if scheduler:
            self.client = _connect(Client, scheduler, connect_timeout)
        else:
            single_threaded_worker()  # inherited by the worker processes
            self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                        threads_per_worker=1, processes=True,
                                        dashboard_address=None)
            self.client = Client(self.cluster)
        self._executor = self.client.get_executor(pure=False)

    def submit(self, fn, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def lost(self) -> str | None:
        """Why the executor cannot run tasks any more, or ``None`` while it can."""
        if self.client.status != "running":
            return f"lost the connection to the Dask scheduler {self.address}"
        return None

    def check(self) -> None:
        """Raise :class:`ExecutorLostError` when the scheduler is lost or no worker has been
        connected for ``worker_timeout`` seconds."""
        reason = self.lost()
        if reason:
            raise ExecutorLostError(reason)
        workers = self.client.scheduler_info().get("workers", {})
        if workers:
            self._no_worker_since = None
            return
        now = time.monotonic()
        if self._no_worker_since is None:
            self._no_worker_since = now
        elif now - self._no_worker_since > self.worker_timeout:
            raise ExecutorLostError(
                f"no Dask worker connected to {self.address} for {self.worker_timeout:g} s "
                "(--worker-timeout)"
            )

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        try:
            if self.lost() is None:
                self._executor.shutdown(wait=wait and not cancel_futures)
        finally:
            self.client.close(timeout=5)
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown(cancel_futures=exc[0] is not None)


def _connect(Client, scheduler: str, timeout: float):  # noqa: N803 - the class
    """A client of ``scheduler``, or a one-line error within ``timeout`` seconds.

    A ``tcp://`` address is probed first: a Dask scheduler greets a new connection with its
    handshake at once, while another server (HTTP, SSH ...) waits for the client to speak,
    which Dask's client would do forever.
    """
    if scheduler.startswith("tcp://"):
        _probe(scheduler, timeout)
    try:
        return Client(scheduler, timeout=timeout)
    except Exception as exc:  # noqa: BLE001 - any failure to connect is the user's address
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise MeshsmoothError(
            f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s "
            f"({text[:200]})"
        ) from None


def _probe(scheduler: str, timeout: float) -> None:
    """Connect to a ``tcp://host:port`` and wait for the first bytes of a handshake."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(scheduler)
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise MeshsmoothError(f"--scheduler {scheduler}: not a tcp://HOST:PORT address ({exc})"
                              ) from None
    if not host or port is None:
        raise MeshsmoothError(f"--scheduler {scheduler}: not a tcp://HOST:PORT address")
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            greeting = sock.recv(1)
    except socket.timeout:
        raise MeshsmoothError(
            f"--scheduler {scheduler}: the server there did not greet as a Dask scheduler "
            f"within {timeout:g} s (another service on that port?)"
        ) from None
    except OSError as exc:
        raise MeshsmoothError(
            f"--scheduler {scheduler}: cannot connect ({exc.strerror or exc})"
        ) from None
    if not greeting:
        raise MeshsmoothError(f"--scheduler {scheduler}: the server closed the connection "
                              "without a Dask handshake")


def _quiet_dask_logs() -> None:
    import logging

    for name in ("distributed", "distributed.client", "distributed.core", "distributed.comm",
                 "distributed.batched", "distributed.worker"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def dask_executor(scheduler: str | None = None, workers: int | None = None, *,
                  connect_timeout: float = CONNECT_TIMEOUT,
                  worker_timeout: float = WORKER_TIMEOUT) -> DaskExecutor:
    """A :class:`DaskExecutor` on ``scheduler``, or on a new local cluster of ``workers``."""
    return DaskExecutor(scheduler, workers, connect_timeout=connect_timeout,
                        worker_timeout=worker_timeout)
