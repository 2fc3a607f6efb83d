"""A progress display for a plan that takes more than a second: planning 1,000 waypoints
takes tens of seconds before the first byte goes out, and the person should see why.

:class:`PlanProgress` is the ``progress(done, total)`` callback of
:meth:`gimbalctl.Gimbal.plan`. It shows nothing for the first :data:`DELAY_S` s (most plans
are done by then); after that a ``rich`` progress bar on stderr when stderr is a terminal
(removed when planning ends), else one plain line every :data:`LINE_EVERY_S` s. stdout is
never touched, so ``--json`` and ``--csv -`` stay clean.

Owns :class:`PlanProgress`; imports ``rich`` only when a bar is shown.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["DELAY_S", "LINE_EVERY_S", "PlanProgress"]

DELAY_S = 1.0  # a plan shorter than this shows nothing, s
LINE_EVERY_S = 5.0  # without a terminal: one line this often, s


class PlanProgress:
    """``progress(done, total)`` for :meth:`~gimbalctl.Gimbal.plan`; a context manager that
    removes the bar at the end. ``stream`` (default stderr) and ``clock`` (default
    ``time.perf_counter``, s) are for tests."""

    def __init__(self, stream: TextIO | None = None, clock: Any = time.perf_counter) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.started = clock()
        self.shown = False
        self._bar: Any = None
        self._task: Any = None
        self._next_line = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        elapsed = now - self.started
        if elapsed < DELAY_S:
            return
        if self._bar is None and self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

            self._bar = Progress(
                "planning",
                BarColumn(),
                MofNCompleteColumn(),
                "waypoints",
                TimeElapsedColumn(),
                console=Console(file=self.stream),
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task("planning", total=total)
        self.shown = True
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=total)
        elif now >= self._next_line:
            print(
                f"planning: {done} of {total} waypoints, {elapsed:.0f} s",
                file=self.stream,
                flush=True,
            )
            self._next_line = now + LINE_EVERY_S

    def close(self) -> None:
        """Remove the bar (if one was shown)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> PlanProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
