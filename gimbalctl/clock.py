"""Clocks the controller paces on: the wall's monotonic clock, or any injected one.

A clock is any object with ``now() -> float`` (seconds, monotonic) and ``sleep(seconds)``.
Tests inject the simulator's virtual clock, whose ``sleep`` advances virtual time, so a
10-second move runs in a fraction of a second and no test waits on the wall clock.

Owns :class:`Clock` (the protocol) and :class:`MonotonicClock`; imports only the standard
library (the driver, the controller and the CLI all use it, so it must import none of them).
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "MonotonicClock"]


@runtime_checkable
class Clock(Protocol):
    """What the controller needs of a clock."""

    def now(self) -> float:
        """Current time, seconds, monotonic (never goes backwards)."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` (s) pass; a non-positive value returns at once."""
        ...


class MonotonicClock:
    """The host's monotonic clock (``time.monotonic``); ``sleep`` really sleeps."""

    def now(self) -> float:
        """Current time, seconds since an arbitrary origin."""
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` (s) on the wall clock; returns at once when ``seconds <= 0``."""
        if seconds > 0:
            time.sleep(seconds)
