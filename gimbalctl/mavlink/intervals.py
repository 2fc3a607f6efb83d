"""The device's periodic messages: their intervals, MAV_CMD_SET/GET_MESSAGE_INTERVAL, and
what is due when.

Each message id has a default interval (s, None: not sent unless asked) that a
SET_MESSAGE_INTERVAL may change (interval µs; -1 disables, 0 restores the default; faster
than :data:`MIN_INTERVAL_US` is denied). Due times sit on a fixed grid from the last send,
restarted from now after a stall (no burst).

Owns :class:`Schedule` and :data:`MIN_INTERVAL_US`. Imports pymavlink's constants and the
clock protocol.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from pymavlink.dialects.v20 import common as mav

from gimbalctl.clock import Clock

__all__ = ["MIN_INTERVAL_US", "Schedule"]

MIN_INTERVAL_US = 5_000  # SET_MESSAGE_INTERVAL faster than 200 Hz is denied


class Schedule:
    """Intervals and due times of the periodic messages ``defaults`` (id -> s or None)."""

    def __init__(self, clock: Clock, defaults: Mapping[int, float | None]) -> None:
        self.clock = clock
        self.defaults = dict(defaults)
        self.intervals: dict[int, float | None] = dict(defaults)
        now = clock.now()
        self._next = dict.fromkeys(defaults, now)

    def set(self, message_id: int, interval_us: float) -> int:
        """Obey MAV_CMD_SET_MESSAGE_INTERVAL; returns the MAV_RESULT."""
        if message_id not in self.defaults or not math.isfinite(interval_us):
            return mav.MAV_RESULT_DENIED
        if interval_us == -1:
            interval: float | None = None
        elif interval_us == 0:
            interval = self.defaults[message_id]
        elif interval_us >= MIN_INTERVAL_US:
            interval = interval_us / 1e6
        else:
            return mav.MAV_RESULT_DENIED
        self.intervals[message_id], self._next[message_id] = interval, self.clock.now()
        return mav.MAV_RESULT_ACCEPTED

    def get(self, message_id: int) -> int | None:
        """The interval of ``message_id`` in µs (-1: disabled), or None for a message that is
        not periodic here."""
        if message_id not in self.intervals:
            return None
        value = self.intervals[message_id]
        return -1 if value is None else round(value * 1e6)

    def kick(self, message_id: int) -> None:
        """Make ``message_id`` due now (a change to report)."""
        if self.intervals.get(message_id) is not None:
            self._next[message_id] = min(self._next[message_id], self.clock.now())

    def due(self) -> list[int]:
        """The ids due now, each moved to its next due time."""
        now = self.clock.now()
        out = []
        for message_id, interval in self.intervals.items():
            if interval is not None and now >= self._next[message_id]:
                out.append(message_id)
                self._next[message_id] = _next(self._next[message_id], interval, now)
        return out

    def next_due(self) -> float:
        """Clock time when the next message is due (inf when none is periodic)."""
        times = [self._next[m] for m, i in self.intervals.items() if i is not None]
        return min(times, default=math.inf)


def _next(previous: float, interval: float, now: float) -> float:
    """The next due time after ``previous`` on a fixed grid; restarts from ``now`` when more
    than one interval behind (no burst after a stall)."""
    due = previous + interval
    return due if due > now else now + interval if due + interval <= now else due + interval
