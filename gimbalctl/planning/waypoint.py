"""The :class:`Waypoint` of a plan: an orientation and how to reach it (input type, data only).

Owns :class:`Waypoint`. Imports only the error tree and the rotation maths; must not import the
other planning modules (the planner and its helpers import this one) nor anything outside
``rotation/`` and ``planning/``. Public as ``gimbalctl.Waypoint`` (and from
:mod:`gimbalctl.planning.planner`, whose :func:`~gimbalctl.planning.planner.plan` takes it).
"""

from __future__ import annotations

from dataclasses import dataclass

from gimbalctl.errors import InputError
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["Waypoint"]


@dataclass(frozen=True)
class Waypoint:
    """One waypoint of a plan.

    Parameters
    ----------
    orientation : Quaternion
        The camera orientation (a single :class:`Quaternion`; xyzw components are accepted
        and converted).
    hold : float
        Time to stay at the waypoint after reaching it, s (>= 0).
    duration : float or None
        Time for the move to this waypoint, s (> 0), with minimum-jerk scaling; None for the
        fastest move the limits allow.
    speed : float or None
        Cap on the camera's angular speed during the move to this waypoint, rad/s (> 0).
    label : str or None
        How the user gave the orientation, for messages, e.g. ``"--ypr 0,120,0"`` or
        ``"tour.toml: waypoint[2].ypr_deg = [0, 120, 0]"``; None names it by its quaternion.
    """

    orientation: Quaternion
    hold: float = 0.0
    duration: float | None = None
    speed: float | None = None
    label: str | None = None

    def __post_init__(self) -> None:
        q = self.orientation
        if not isinstance(q, Quaternion):
            q = Quaternion.from_xyzw(q)
        if not q.single:
            raise InputError(f"Waypoint.orientation: expected one quaternion, got {len(q)}")
        object.__setattr__(self, "orientation", q)
