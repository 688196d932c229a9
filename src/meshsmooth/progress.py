"""Progress over the items of a long run (the methods of a comparison, the tasks of a sweep).

A :class:`Progress` counts items actually finished, never a cap: a comparison's bar counts
the methods done and shows the iterations its current curve has computed so far (a curve
stops at about 5τ, well before ``max_iterations``); a sweep's bar counts the tasks done.

On a terminal it draws a tqdm bar that redraws in place. Anywhere else (a pipe, a log file,
a CI job) it draws nothing and prints one line per finished item instead, without carriage
returns, e.g. ``meshsmooth: compare 2/9: taubin (cotangent): 41 iterations, 0.8 s``.

Examples
--------
>>> import io
>>> log = io.StringIO()  # not a terminal: one line per finished item
>>> with Progress(2, desc="compare", unit="method", file=log) as p:
...     p.working("t=1")
...     p.finished("laplacian", "12 iterations")
...     p.finished("taubin", "30 iterations")
>>> print(log.getvalue(), end="")
meshsmooth: compare 1/2: laplacian: 12 iterations
meshsmooth: compare 2/2: taubin: 30 iterations
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]

#: Seconds between two redraws of the current item's text on a terminal.
REFRESH_SECONDS = 0.1


def _is_terminal(file) -> bool:
    try:
        return bool(file.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


class Progress:
    """A count of finished items out of ``total``, as a bar or as lines (see the module).

    Parameters
    ----------
    total : int
        Items to finish, those already done (``initial``) included.
    desc : str
        What runs (``"compare"``, ``"sweep"``), the start of the bar and of every line.
    unit : str
        What an item is (``"method"``, ``"task"``).
    initial : int
        Items already finished before this run (a resumed sweep's skipped tasks).
    file : file object, optional
        Default: standard error.
    lines_on_terminal : bool
        Also print the line of each finished item above the bar on a terminal (for runs of
        a few items, such as the methods of a comparison).
    """

    def __init__(self, total: int, *, desc: str, unit: str, initial: int = 0, file=None,
                 lines_on_terminal: bool = False):
        self.file = file if file is not None else sys.stderr
        self.total, self.done, self.desc = int(total), int(initial), desc
        self.terminal = _is_terminal(self.file)
        self._lines = lines_on_terminal or not self.terminal
        self._bar = None
        self._shown = 0.0
        if self.terminal:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.total, initial=self.done, desc=desc, unit=unit,
                             file=self.file, dynamic_ncols=True)

    def working(self, text: str) -> None:
        """The state of the item under way (``"taubin: t=37"``); shown on a terminal only,
        at most every :data:`REFRESH_SECONDS`."""
        if self._bar is None:
            return
        now = time.monotonic()
        if now - self._shown >= REFRESH_SECONDS:
            self._shown = now
            self._bar.set_postfix_str(text)

    def finished(self, label: str, detail: str = "", *, postfix: dict | None = None) -> None:
        """One more item finished: ``label`` (what it was) and ``detail`` (how it went).

        ``postfix`` (e.g. done/failed/remaining counts) is shown beside the bar on a
        terminal.
        """
        self.done += 1
        line = f"meshsmooth: {self.desc} {self.done}/{self.total}: {label}" + (
            f": {detail}" if detail else "")
        if self._bar is None:
            print(line, file=self.file, flush=True)
            return
        if self._lines:
            self._bar.write(line, file=self.file)
        self._bar.update(1)
        if postfix:
            self._bar.set_postfix(**postfix)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
