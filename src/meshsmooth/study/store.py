"""The results store of a sweep: one SQLite file that survives crashes.

Only the driver process writes. Each finished task is one transaction (WAL journal), so a
sweep killed at any moment leaves a store that opens cleanly and holds only complete rows.
The table ``results`` has one row per task, keyed by the unique ``task_key``; its columns
are plain SQL types (curves and parameters as JSON text), so any SQLite client or pandas
can read a store without meshsmooth.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from ..errors import MeshsmoothError

__all__ = ["COLUMNS", "ResultStore", "pack_states", "unpack_states"]

#: Column name -> SQL type of the ``results`` table.
COLUMNS = {
    "task_key": "TEXT PRIMARY KEY",
    "status": "TEXT NOT NULL CHECK (status IN ('done', 'failed'))",
    "mesh": "TEXT",
    "mesh_hash": "TEXT",
    "sigma": "REAL",
    "direction": "TEXT",
    "fraction": "REAL",
    "kind": "TEXT",
    "seed": "INTEGER",
    "method": "TEXT",
    "weights": "TEXT",
    "label": "TEXT",
    "params": "TEXT",
    "max_iterations": "INTEGER",
    "tau": "REAL",
    "argmin_E_v": "INTEGER",
    "argmin_E_n": "INTEGER",
    "E_v_0": "REAL",
    "E_n_0": "REAL",
    "E_v_at_tau": "REAL",
    "E_n_at_tau": "REAL",
    "E_v_at_5tau": "REAL",
    "E_n_at_5tau": "REAL",
    "iterations": "INTEGER",
    "minimum_reached": "INTEGER",
    "seconds_per_iteration": "REAL",
    "cpu_seconds_per_iteration": "REAL",
    "ended": "TEXT",
    "ended_at": "INTEGER",
    "steady_state": "INTEGER",
    "auto_iterations": "INTEGER",
    "auto_criterion": "TEXT",
    "E_v_at_auto": "REAL",
    "E_n_at_auto": "REAL",
    "auto_noise": "REAL",
    "seconds": "REAL",
    "cpu_seconds": "REAL",
    "curve_E_v": "TEXT",
    "curve_E_n": "TEXT",
    "curve_D": "TEXT",
    "curve_dN": "TEXT",
    "shown_states": "BLOB",
    "worker": "TEXT",
    "attempts": "INTEGER",
    "error": "TEXT",
    "finished_at": "TEXT",
    "meshsmooth_version": "TEXT",
    "task": "TEXT",
}


def pack_states(states: dict) -> bytes:
    """Meshes ``{iteration: (n, 3) float64 array}`` as the bytes of a ``shown_states`` cell
    (an uncompressed ``.npz``: the arrays exactly)."""
    import io

    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **{f"t{t}": np.asarray(V, dtype=np.float64) for t, V in states.items()})
    return buf.getvalue()


def unpack_states(data: bytes | None) -> dict:
    """The meshes of a ``shown_states`` cell, ``{iteration: array}`` (empty for None)."""
    import io

    import numpy as np

    if not data:
        return {}
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {int(name[1:]): z[name] for name in z.files}


class ResultStore:
    """A sweep's SQLite results store.

    Parameters
    ----------
    path : str or Path
        The database file; created with the ``results`` table when it does not exist.

    Examples
    --------
    >>> import tempfile, os
    >>> with ResultStore(os.path.join(tempfile.mkdtemp(), "r.sqlite")) as s:
    ...     s.put({"task_key": "k1", "status": "done", "tau": 3.5})
    ...     s.done_keys()
    {'k1'}
    """

    def __init__(self, path):
        self.path = Path(path)
        try:
            self.conn = sqlite3.connect(str(self.path), timeout=30)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            cols = ", ".join(f"{name} {kind}" for name, kind in COLUMNS.items())
            with self.conn:
                self.conn.execute(f"CREATE TABLE IF NOT EXISTS results ({cols})")
                have = {row[1] for row in self.conn.execute("PRAGMA table_info(results)")}
                for name in COLUMNS:  # a store written before a column was added gains it
                    if name not in have:
                        self.conn.execute(f"ALTER TABLE results ADD COLUMN {name} {COLUMNS[name]}")
        except sqlite3.DatabaseError as exc:
            raise MeshsmoothError(f"{self.path}: not a usable results store ({exc})") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        self.conn.close()

    def put(self, row: dict) -> None:
        """Insert or replace one task's row, in its own transaction.

        Lists and dicts are stored as JSON text; unknown keys raise ``KeyError``.
        """
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise KeyError(f"unknown result columns: {', '.join(sorted(unknown))}")
        names = list(row)
        values = [json.dumps(v) if isinstance(v, (list, dict)) else v for v in row.values()]
        sql = (f"INSERT OR REPLACE INTO results ({', '.join(names)}) "
               f"VALUES ({', '.join('?' * len(names))})")
        with self.conn:
            self.conn.execute(sql, values)

    def done_keys(self) -> set[str]:
        """Keys of the tasks finished successfully."""
        return {k for (k,) in self.conn.execute("SELECT task_key FROM results WHERE status='done'")}

    def rows(self, status: str | None = "done") -> list[dict]:
        """All rows (of one status, or all with ``status=None``) as dictionaries."""
        cur = self.conn.execute(
            "SELECT * FROM results" + (" WHERE status=?" if status else "") + " ORDER BY task_key",
            (status,) if status else (),
        )
        names = [d[0] for d in cur.description]
        out = []
        for values in cur:
            row = dict(zip(names, values))
            for k in ("params", "curve_E_v", "curve_E_n", "curve_D", "curve_dN", "task"):
                if isinstance(row.get(k), str):
                    row[k] = json.loads(row[k])
            out.append(row)
        return out

    def counts(self) -> dict:
        """Number of rows per status."""
        return dict(self.conn.execute("SELECT status, COUNT(*) FROM results GROUP BY status"))
