"""Clocks for the simulated bus: a virtual clock for tests, the wall clock for a server process.

Both have ``now() -> float`` (seconds, monotonic) and ``sleep(seconds)``, the same protocol as
``gimbalctl.clock.Clock``, so one clock object can drive both the controller and the bus.

Owns: :class:`VirtualClock`, :class:`WallClock`. Imports nothing of the simulator.
"""

from __future__ import annotations

import time

__all__ = ["VirtualClock", "WallClock"]


class VirtualClock:
    """Deterministic simulated time; nothing ever waits on the wall clock.

    Parameters
    ----------
    start : float
        Initial time, seconds.

    Attributes
    ----------
    t : float
        The virtual time, s. The in-process port reads and moves it directly on its hot path
        (a method call per byte costs more than the rest of the read); others call ``now()``.
    """

    __slots__ = ("t",)

    def __init__(self, start: float = 0.0) -> None:
        self.t = float(start)

    def now(self) -> float:
        """Current virtual time, seconds."""
        return self.t

    def sleep(self, seconds: float) -> None:
        """Advance virtual time by ``seconds`` (s); a non-positive value does nothing."""
        if seconds > 0:
            self.t += seconds

    def advance(self, seconds: float) -> None:
        """Advance virtual time by ``seconds`` (s); same as :meth:`sleep`."""
        if seconds > 0:
            self.t += seconds

    def advance_to(self, t: float) -> None:
        """Move virtual time forward to ``t`` (s); never moves it backwards."""
        if t > self.t:
            self.t = t

    def __repr__(self) -> str:
        return f"VirtualClock(now={self.t!r})"


class WallClock:
    """The host's monotonic clock (``time.monotonic``); ``sleep`` really sleeps."""

    __slots__ = ()

    def now(self) -> float:
        """Current time, seconds since an arbitrary origin."""
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` (s); returns at once when ``seconds <= 0``."""
        if seconds > 0:
            time.sleep(seconds)

    def advance(self, seconds: float) -> None:
        """Wall time cannot be advanced: same as :meth:`sleep`."""
        self.sleep(seconds)

    def advance_to(self, t: float) -> None:
        """Sleep until ``time.monotonic() >= t`` (s)."""
        self.sleep(t - time.monotonic())

    def __repr__(self) -> str:
        return "WallClock()"
