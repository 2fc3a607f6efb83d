"""A planned move as arrays sampled at the control rate: the controller only indexes them.

:class:`Trajectory` holds, for N samples at times ``t`` (s, uniform at 1/rate from 0 to
``duration``): the camera ``quaternions`` (N, 4) xyzw, the ``joints`` (N, 3) rad and the joint
``velocities`` (N, 3) rad/s. :meth:`Trajectory.check` verifies the arrays against the geometry:
every sample inside the joint ranges, every finite-difference speed and acceleration inside the
limits, the quaternions equal to the forward kinematics of the joints, and the camera speed under
the cap the trajectory was planned with.

Owns :class:`Trajectory` and :class:`Sample`. Imports the rotation kernels, :mod:`.geometry`,
:mod:`.limits` and :mod:`.kinematics` (FK); must not import the path, timing or planner modules
nor anything outside ``rotation/`` and ``planning/`` (the controller imports this one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from gimbalctl.errors import InputError, LimitError, PlanError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import fk_array
from gimbalctl.planning.limits import first_outside, range_text
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray, IntArray

__all__ = ["Sample", "Trajectory"]

#: Relative slack of :meth:`Trajectory.check` on the speed and acceleration limits (rounding).
CHECK_RTOL = 1e-9


class Sample(NamedTuple):
    """One state of a trajectory: ``t`` (s), ``quaternion`` (4,) xyzw, ``joints`` (3,) rad,
    ``velocity`` (3,) rad/s."""

    t: float
    quaternion: FloatArray
    joints: FloatArray
    velocity: FloatArray


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed move.

    Parameters
    ----------
    geometry : the gimbal it was planned for (limits used by :meth:`check`).
    t : (N,) sample times, s, strictly increasing, from 0.
    quaternions : (N, 4) camera orientation, xyzw.
    joints : (N, 3) joint angles, rad.
    velocities : (N, 3) joint velocities, rad/s.
    waypoint : (N,) index of the waypoint each sample moves toward (or holds at).
    max_camera_speed : the camera speed cap it was planned with, rad/s, or None.
    paths : the path kind of every waypoint's segment, in waypoint order: ``"shortest"``
        (the shortest great arc; also for a waypoint already reached), ``"long"`` (the long
        arc of the same great circle), ``"via"`` (great arcs through via-orientations),
        ``"joint"`` (a straight joint-space line, off the great circle) or ``"spline"`` (smooth
        mode); empty for a trajectory not made by the planner.
    jerk_limited : planned under the joints' jerk limits (``max_jerk_deg_s3``):
        :meth:`check` then verifies the finite-difference jerk too.
    """

    geometry: GimbalGeometry
    t: FloatArray
    quaternions: FloatArray
    joints: FloatArray
    velocities: FloatArray
    waypoint: IntArray
    max_camera_speed: float | None = None
    paths: tuple[str, ...] = ()
    jerk_limited: bool = False

    def __post_init__(self) -> None:
        n = self.t.shape[0] if self.t.ndim == 1 else -1
        shapes = {
            "t": (self.t.shape, (n,)),
            "quaternions": (self.quaternions.shape, (n, 4)),
            "joints": (self.joints.shape, (n, 3)),
            "velocities": (self.velocities.shape, (n, 3)),
            "waypoint": (self.waypoint.shape, (n,)),
        }
        for name, (got, want) in shapes.items():
            if n < 1 or got != want:
                raise InputError(f"Trajectory.{name}: expected shape {want}, got {got}")
        for name in ("t", "quaternions", "joints", "velocities", "waypoint"):
            getattr(self, name).flags.writeable = False

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def at(self, t: float) -> Sample:
        """The state at time ``t`` (s): joints and velocities interpolated linearly, the
        quaternion by slerp between the neighbouring samples. After the end the gimbal rests at
        the last sample; a negative or non-finite ``t`` raises InputError."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError(f"Trajectory.at: t must be a time in s, got {t!r}") from None
        if not math.isfinite(t) or t < 0:
            raise InputError(f"Trajectory.at: t must be a finite time >= 0 s, got {t!r}")
        ts = self.t
        if t >= ts[-1] or len(ts) == 1:
            return Sample(
                float(t),
                self.quaternions[-1].copy(),
                self.joints[-1].copy(),
                np.zeros(3) if t > ts[-1] else self.velocities[-1].copy(),
            )
        i = int(np.searchsorted(ts, t, side="right") - 1)
        f = (t - ts[i]) / (ts[i + 1] - ts[i])
        q = qk.slerp(self.quaternions[i], self.quaternions[i + 1], f)
        j = self.joints[i] + f * (self.joints[i + 1] - self.joints[i])
        v = self.velocities[i] + f * (self.velocities[i + 1] - self.velocities[i])
        return Sample(float(t), q, j, v)

    def check(self) -> None:
        """Verify the trajectory against its geometry; raise LimitError on the first breach.

        Checked: finite arrays; strictly increasing times; every joint inside its range;
        finite-difference joint speeds Δq/Δt and accelerations (second differences) and the
        stored velocities inside the joints' limits (relative slack :data:`CHECK_RTOL`); the
        quaternions within 1e-9 rad of the forward kinematics of the joints; the camera speed
        (angle between samples / Δt) under ``max_camera_speed``. Messages name the joint, the
        sample, its time, the waypoint and the numbers. A ``jerk_limited`` trajectory also has
        its third differences (jerk) checked against the joints' jerk limits.
        """
        g = self.geometry
        for name in ("t", "quaternions", "joints", "velocities"):
            arr = getattr(self, name)
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr).reshape(len(self), -1).all(1))[0])
                raise PlanError(f"Trajectory.{name}: sample {bad} is not finite: {arr[bad]}")
        dt = np.diff(self.t)
        if np.any(dt <= 0):
            bad = int(np.flatnonzero(dt <= 0)[0])
            raise PlanError(f"Trajectory.t: times not increasing at sample {bad + 1}")

        def fail(kind: str, values: FloatArray, limit: FloatArray, unit: str) -> None:
            excess = np.abs(values) / limit[None, :]
            row, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
            if excess[row, j] > 1.0 + CHECK_RTOL:
                raise LimitError(
                    f"sample {row} (t = {self.t[row]:.4f} s): {kind} "
                    f"{math.degrees(values[row, j]):.4f} {unit} exceeds the limit "
                    f"{math.degrees(limit[j]):.4f} {unit}",
                    joint=g.joints[j].name,
                    waypoint=int(self.waypoint[row]),
                )

        outside = first_outside(g, self.joints)
        if outside is not None:
            row, j = outside
            spec = g.joints[j]
            raise LimitError(
                f"sample {row} (t = {self.t[row]:.4f} s): angle "
                f"{math.degrees(self.joints[row, j]):.4f} deg outside {range_text(spec, 4)}",
                joint=spec.name,
                waypoint=int(self.waypoint[row]),
            )
        fail("stored velocity", self.velocities, g.max_speeds, "deg/s")
        if len(self) >= 2:
            vel = np.diff(self.joints, axis=0) / dt[:, None]
            fail("finite-difference speed", vel, g.max_speeds, "deg/s")
        if len(self) >= 3:
            acc = 2.0 * np.diff(vel, axis=0) / (dt[1:] + dt[:-1])[:, None]
            fail("finite-difference acceleration", acc, g.max_accels, "deg/s²")
        if self.jerk_limited and len(self) >= 4:
            jerk = np.diff(acc, axis=0) / dt[2:, None]
            fail("finite-difference jerk", jerk, g.jerk_limits, "deg/s³")
        err = qk.angle_between(fk_array(g, self.joints), self.quaternions)
        if np.any(err > 1e-9):
            row = int(np.argmax(err))
            raise PlanError(
                f"sample {row}: quaternion differs from the joints' orientation by "
                f"{err[row]:.3g} rad"
            )
        if self.max_camera_speed is not None and len(self) >= 2:
            speed = qk.angle_between(self.quaternions[:-1], self.quaternions[1:]) / dt
            row = int(np.argmax(speed))
            if speed[row] > self.max_camera_speed * (1.0 + CHECK_RTOL):
                raise LimitError(
                    f"sample {row} (t = {self.t[row]:.4f} s): camera speed "
                    f"{math.degrees(speed[row]):.4f} deg/s exceeds the cap "
                    f"{math.degrees(self.max_camera_speed):.4f} deg/s",
                    waypoint=int(self.waypoint[row]),
                )
