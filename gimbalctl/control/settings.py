"""How the control cycle runs, built once from the config and handed down.

Owns :class:`LoopSettings`. Imports nothing of the project: the config's reader
(:mod:`gimbalctl.settings`) fills it, the cycle and its motion sources read it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LoopSettings"]


@dataclass(frozen=True)
class LoopSettings:
    """The control cycle's settings.

    Attributes: ``rate_hz`` (control rate, Hz); ``status_rate_hz`` (health reads, Hz);
    ``tolerance`` (arrival tolerance of a move or target, rad); ``settle_timeout_s`` (how long
    a planned move waits for its final pose after its last sample, s); ``max_camera_speed``
    (cap on the camera's angular speed in every mode, rad/s, or None for no cap).
    """

    rate_hz: float = 100.0
    status_rate_hz: float = 5.0
    tolerance: float = 0.5 * 3.141592653589793 / 180.0
    settle_timeout_s: float = 2.0
    max_camera_speed: float | None = None

    @property
    def period(self) -> float:
        """The control period, s."""
        return 1.0 / self.rate_hz

    @property
    def status_every(self) -> int:
        """Cycles between two health reads (at least 1)."""
        return max(1, round(self.rate_hz / self.status_rate_hz))
