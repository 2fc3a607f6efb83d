"""A :class:`Piece` of a planned move: a path on its grid with its timing, or a hold.

The planner (:mod:`.planner`, stop-at-every-waypoint mode) and :mod:`.smooth` (one spline
through the waypoints) both cut a move into pieces; the planner then samples every piece at the
control rate. Owns :class:`Piece` (data only). Imports only the array aliases,
:class:`~.arcpath.GridPath` and the :mod:`.jerk` profiles; must not import the planner or
:mod:`.smooth` (they import this one) nor anything outside ``rotation/`` and ``planning/``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gimbalctl.planning.arcpath import GridPath
from gimbalctl.planning.jerk import SCurve, SmoothedProfile
from gimbalctl.rotation.arrays import FloatArray, IntArray

__all__ = ["Piece"]


@dataclass
class Piece:
    """A timed piece of the move toward waypoint ``waypoint``, lasting ``duration`` s.

    Attributes
    ----------
    waypoint : index of the waypoint the piece moves toward (or holds at).
    duration : s.
    path : the path on its grid; None for a hold.
    t_grid, x : time-optimal timing: the time (s) and x = ṡ² at every point of ``path.s``.
    min_jerk : True for minimum-jerk scaling over exactly ``duration`` (t_grid and x unused).
    profile : jerk-limited timing, an S-curve or a smoothed time-optimal profile in s from
        ``path.s[0]`` (t_grid and x unused).
    hold_joints : (3,) the joints held, rad (a hold).
    joints_at : joint-space paths (smooth mode): ``joints_at(i, δ)`` -> (n, 3) rad at
        s = s_i + δ; None to interpolate the grid.
    interval_waypoint : the waypoint index of every grid interval (smooth mode), else None.
    """

    waypoint: int
    duration: float
    path: GridPath | None = None
    t_grid: FloatArray | None = None
    x: FloatArray | None = None
    min_jerk: bool = False
    profile: SCurve | SmoothedProfile | None = None
    hold_joints: FloatArray | None = None
    joints_at: Callable[[NDArray[np.intp], FloatArray], FloatArray] | None = None
    interval_waypoint: IntArray | None = None
