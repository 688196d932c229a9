"""``meshsmooth sweep CONFIG.toml``: run a study over many meshes, noise levels, seeds and
methods, locally or on Dask, into a SQLite store that survives crashes."""

from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a sweep of comparisons (local processes or Dask)")
    p.add_argument("config", metavar="CONFIG.toml", help="sweep configuration")
    p.add_argument("--store", default=None,
                   help="SQLite results store (default: CONFIG with suffix .sqlite)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on this Dask scheduler (needs meshsmooth[dask])")
    where.add_argument("--workers", type=int, metavar="N",
                       help="start a local Dask cluster of N worker processes")
    p.add_argument("--processes", type=int, metavar="N",
                   help="local worker processes without Dask (default: one per core)")
    p.add_argument("--resume", dest="resume", action="store_true", default=True,
                   help="skip the tasks already done in the store (default)")
    p.add_argument("--restart", dest="resume", action="store_false",
                   help="rerun every task, replacing stored rows")
    p.add_argument("--connect-timeout", type=float, default=None, metavar="S",
                   help="seconds to wait for the Dask scheduler to answer (default 10)")
    p.add_argument("--worker-timeout", type=float, default=None, metavar="S",
                   help="seconds a Dask sweep may have no worker before it stops (default 60)")
    p.add_argument("--take-over", action="store_true",
                   help="take the store from a sweep on another host that died")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..study.executors import CONNECT_TIMEOUT, WORKER_TIMEOUT, dask_executor, local_executor
    from ..study.store import ResultStore
    from ..study.sweep import run_sweep
    from ..study.sweep_config import load_config

    from ..paths import check_output_file

    config = load_config(args.config)
    store_path = Path(args.store) if args.store else Path(args.config).with_suffix(".sqlite")
    check_output_file(store_path, label="--store", inputs=[args.config, *config.inputs])
    if args.scheduler or args.workers:
        timeouts = {"connect_timeout": _seconds(args.connect_timeout, CONNECT_TIMEOUT,
                                                "--connect-timeout"),
                    "worker_timeout": _seconds(args.worker_timeout, WORKER_TIMEOUT,
                                               "--worker-timeout")}
        make = lambda: dask_executor(args.scheduler, args.workers, **timeouts)  # noqa: E731
        where = args.scheduler or f"local Dask cluster of {args.workers} workers"
    else:
        make = lambda: local_executor(args.processes)  # noqa: E731
        where = f"{args.processes or 'one per core'} local processes"
    if not args.quiet:
        print(f"{len(config.tasks)} tasks over {len(config.meshes) + len(config.pairs)} meshes on {where}; "
              f"store {store_path}", file=sys.stderr)
    with ResultStore(store_path) as store:
        summary = run_sweep(config.tasks, store, make, resume=args.resume,
                            progress=not args.quiet, take_over=args.take_over)
        counts = store.counts()
    print(f"done {summary['done']} (skipped {summary['skipped']} already done), "
          f"failed {summary['failed']}; store holds {counts.get('done', 0)} done, "
          f"{counts.get('failed', 0)} failed")
    if summary["interrupted"]:
        print("meshsmooth: interrupted; finished tasks are kept, rerun to resume",
              file=sys.stderr)
        return 130
    return 1 if summary["failed"] else 0


def _seconds(value, default: float, option: str) -> float:
    from ..errors import MeshsmoothError

    if value is None:
        return default
    if not value > 0:
        raise MeshsmoothError(f"{option} must be a positive number of seconds, got {value:g}")
    return value
