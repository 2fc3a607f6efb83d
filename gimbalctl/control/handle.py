"""The handle of a move started with ``Gimbal.move_to(..., wait=False)``.

Owns :class:`MoveHandle`. Imports the live loop only.
"""

from __future__ import annotations

from gimbalctl.control.live import LiveControl

__all__ = ["MoveHandle"]


class MoveHandle:
    """A move running in the background on a live loop.

    A newer target (another ``move_to(..., wait=False)``, ``set_target``) replaces it: the
    motion turns toward the newer one without stopping, and this handle is ``superseded``.

    Parameters
    ----------
    live : LiveControl
        The loop the move runs on.
    generation : int
        ``live.generation`` right after its target was posted.
    """

    def __init__(self, live: LiveControl, generation: int) -> None:
        self.live = live
        self.generation = generation

    @property
    def superseded(self) -> bool:
        """A newer target replaced this move."""
        return self.live.generation != self.generation

    def wait(self, timeout: float | None = None) -> bool:
        """Wait (on the gimbal's clock) until the move arrived within the position tolerance;
        False after ``timeout`` s or when a newer target replaced it. Raises the loop's fault."""
        if self.superseded:
            return False
        arrived = self.live.wait(timeout)
        return arrived and not self.superseded

    def cancel(self) -> None:
        """Brake to rest (jerk-limited) and hold, unless a newer target replaced this move."""
        if not self.superseded and not self.live.closed:
            self.live.stop()

    @property
    def done(self) -> bool:
        """The move arrived (within the tolerance, at rest), was cancelled or superseded."""
        return self.superseded or self.live.wait(0.0)
