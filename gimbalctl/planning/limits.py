"""The joint limits as the planning modules apply them: one definition of each check.

Owns :data:`ANGLE_TOL` (the slack on the joint angle ranges), the range checks
(:func:`outside_range`, :func:`first_outside`, :func:`range_text`), the camera speed cap
(:func:`speed_cap`, :func:`speed_cap_bound`) and :func:`at_waypoint`, which names the waypoint
in a :class:`~gimbalctl.errors.LimitError` raised while planning the move to it.

Imports only the error tree, the array aliases and :mod:`.geometry`; must not import the other
planning modules (they all import this one) nor anything outside ``rotation/`` and
``planning/``.

Units: rad, rad/s.
"""

from __future__ import annotations

import math

import numpy as np

from gimbalctl.errors import LimitError
from gimbalctl.planning.geometry import GimbalGeometry, Joint
from gimbalctl.rotation.arrays import BoolArray, FloatArray

__all__ = [
    "ANGLE_TOL",
    "at_waypoint",
    "first_outside",
    "outside_range",
    "range_text",
    "speed_cap",
    "speed_cap_bound",
]

#: Slack (rad) on the joint angle ranges: an angle this far past a limit still counts as inside
#: it (the rounding of a waypoint placed exactly on a limit).
ANGLE_TOL = 1e-10


def outside_range(geom: GimbalGeometry, joints: FloatArray) -> BoolArray:
    """Mask (..., 3) of the joint angles (..., 3), rad, outside their range by more than
    :data:`ANGLE_TOL` (never for a continuous joint)."""
    return (joints < geom.lower - ANGLE_TOL) | (joints > geom.upper + ANGLE_TOL)


def first_outside(geom: GimbalGeometry, joints: FloatArray) -> tuple[int, int] | None:
    """(row, joint index) of the first angle of a stack (N, 3), rad, outside its joint range
    (:func:`outside_range`, row by row), or None when every angle is inside."""
    bad = outside_range(geom, joints)
    if not bad.any():
        return None
    row, j = np.argwhere(bad)[0]
    return int(row), int(j)


def range_text(joint: Joint, digits: int = 3) -> str:
    """A joint's angle range for messages, e.g. ``"[-170.000, 170.000] deg"``.

    Parameters
    ----------
    joint : the joint (its ``min_angle`` and ``max_angle``, rad).
    digits : decimals of the degrees shown.
    """
    lo, hi = math.degrees(joint.min_angle), math.degrees(joint.max_angle)
    return f"[{lo:.{digits}f}, {hi:.{digits}f}] deg"


def speed_cap(global_cap: float | None, waypoint_speed: float | None) -> float | None:
    """The camera speed cap (rad/s) on the move to a waypoint: the lesser of the plan's
    ``max_camera_speed`` and the waypoint's ``speed``, or None when neither is given."""
    caps = [c for c in (global_cap, waypoint_speed) if c is not None]
    return min(caps) if caps else None


def speed_cap_bound(rate: FloatArray, cap: float | FloatArray) -> FloatArray:
    """The bound on x = ṡ² at each grid point that keeps the camera speed rate · ṡ under a cap.

    Parameters
    ----------
    rate : (M,) camera rate dθ/ds along the path, rad per unit s.
    cap : the cap, rad/s: one value or one per grid point (M,), inf for none.

    Returns
    -------
    (M,) the largest x = ṡ², (unit s / s)²; inf where the camera does not turn (rate 0).
    """
    moving = rate > 0
    bound = np.full(rate.shape, np.inf)
    bound[moving] = (np.broadcast_to(cap, rate.shape)[moving] / rate[moving]) ** 2
    return bound


def at_waypoint(exc: LimitError, index: int) -> LimitError:
    """The same LimitError (message and joint) attributed to waypoint ``index``: raised while
    planning the move to that waypoint, before the waypoint was known."""
    text = str(exc)
    prefix = f"joint {exc.joint!r}: "
    text = text.removeprefix(prefix)
    return LimitError(text, joint=exc.joint, waypoint=index)
