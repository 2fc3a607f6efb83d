"""The limit check of every online sample: the last line before a goal goes on the bus.

Planned moves are checked whole before their first byte (:meth:`Trajectory.check` at planning,
the servo tick ranges when they are turned into ticks); the samples that the online generator
makes every cycle (targets, rates, braking, and the join onto a planned move) are checked here,
one at a time, against the same limits: each joint's speed, acceleration and jerk (the change
of acceleration over the period), and the camera's angular speed cap. Position ranges are the
bus's (:meth:`DynamixelBus.write_goals` refuses a goal tick outside a servo's range). A breach
raises LimitError, which the cycle treats as any fault: stop, report, raise.

Owns :class:`LimitGuard`. Imports numpy, the planning geometry and Jacobian, the motion state
and the error tree.
"""

from __future__ import annotations

import math

import numpy as np

from gimbalctl.control.motion import Commanded
from gimbalctl.errors import LimitError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes

__all__ = ["CAMERA_TOL", "RTOL", "LimitGuard"]

RTOL = 1e-6
"""Relative slack on the joint limits (Ruckig meets them to rounding)."""

CAMERA_TOL = 0.01
"""Relative slack on the camera speed cap: rate changes keep the joint rates in proportion,
so the camera's speed stays between the old and the new rate's, up to how much the joint
axes turn during the change (well under 1 % at the configured accelerations)."""


class LimitGuard:
    """Checks commanded states against ``geometry``'s limits at ``period`` (s) and the camera
    speed cap ``camera_cap`` (rad/s or None)."""

    def __init__(self, geometry: GimbalGeometry, period: float, camera_cap: float | None) -> None:
        self.geometry, self.period, self.camera_cap = geometry, period, camera_cap
        self.names = geometry.names
        self.vmax = (geometry.max_speeds * (1 + RTOL)).tolist()
        self.amax = (geometry.max_accels * (1 + RTOL)).tolist()
        self.dmax = (geometry.jerk_limits * period * (1 + RTOL)).tolist()  # rad/s² per period
        self.previous: list[float] | None = None

    def reset(self, acceleration: list[float] | None) -> None:
        """Start a new source from ``acceleration`` (rad/s²; None: no jerk check next)."""
        self.previous = acceleration

    def check(
        self,
        position: list[float],
        velocity: list[float],
        acceleration: list[float],
        mode: str,
    ) -> None:
        """Raise LimitError naming the joint and limit when the commanded ``position`` (rad),
        ``velocity`` (rad/s) and ``acceleration`` (rad/s²) break one (``mode`` names the
        source in the message)."""
        (v0, v1, v2), acc = velocity, acceleration
        vmax, amax = self.vmax, self.amax
        if not (
            abs(v0) <= vmax[0]
            and abs(v1) <= vmax[1]
            and abs(v2) <= vmax[2]
            and abs(acc[0]) <= amax[0]
            and abs(acc[1]) <= amax[1]
            and abs(acc[2]) <= amax[2]
        ):
            self._joint_breach(Commanded(position, velocity, acceleration), mode)
        previous, self.previous = self.previous, acc
        if previous is not None:
            d = self.dmax
            if not (
                abs(acc[0] - previous[0]) <= d[0]
                and abs(acc[1] - previous[1]) <= d[1]
                and abs(acc[2] - previous[2]) <= d[2]
            ):
                k = max(range(3), key=lambda j: abs(acc[j] - previous[j]) / d[j])
                jerk = abs(acc[k] - previous[k]) / self.period
                raise LimitError(
                    f"{mode}: commanded jerk {math.degrees(jerk):.1f} deg/s³ above the limit "
                    f"{math.degrees(self.geometry.jerk_limits[k]):.1f} deg/s³",
                    joint=self.names[k],
                )
        cap = self.camera_cap
        if cap is not None and abs(v0) + abs(v1) + abs(v2) > cap:  # |ω| <= Σ|q̇| (unit axes)
            omega = axes(self.geometry, np.array(position)) @ np.array(velocity)
            speed = float(np.linalg.norm(omega))
            if speed > cap * (1 + CAMERA_TOL):
                raise LimitError(
                    f"{mode}: the camera would turn at {math.degrees(speed):.1f} deg/s, above "
                    f"control.max_camera_speed_deg_s = {math.degrees(cap):.1f}"
                )

    def _joint_breach(self, state: Commanded, mode: str) -> None:
        for k in range(3):
            v, a = state.velocity[k], state.acceleration[k]
            if abs(v) > self.vmax[k]:
                limit, what, unit = self.geometry.max_speeds[k], "speed", "deg/s"
            elif abs(a) > self.amax[k]:
                v, limit, what, unit = a, self.geometry.max_accels[k], "acceleration", "deg/s²"
            else:
                continue
            raise LimitError(
                f"{mode}: commanded {what} {math.degrees(abs(v)):.1f} {unit} above the limit "
                f"{math.degrees(limit):.1f} {unit}",
                joint=self.names[k],
            )
