"""A ROS 2 ``trajectory_msgs/JointTrajectory`` as a planned move (a timed joint-space path).

The points' ``time_from_start`` count from the message's arrival (a zero ``header.stamp``, or
one not in the future; a start in the future is refused, not delayed). The path starts at the
commanded joints and velocity of the moment, passes every point at its time, and ends at rest
at the last point: a cubic Hermite spline per joint, through the points' ``velocities`` where
the message gives them, else through a velocity estimated from the neighbouring points (zero
where the joint turns back, so nothing overshoots a point), zero at the last point. It is
sampled at the control rate and checked against every joint's range, speed and acceleration
(:meth:`~gimbalctl.planning.trajectory.Trajectory.check`) before anything moves. Joints the
message does not name hold their commanded angle.

Every refusal is an :class:`~gimbalctl.errors.InputError` or
:class:`~gimbalctl.errors.LimitError` naming the point, the joint and the field.

Owns :func:`to_trajectory` and :data:`MAX_DURATION_S`. Imports numpy, the planning geometry,
kinematics and trajectory, and the error tree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from gimbalctl.errors import InputError, LimitError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import fk_array
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["MAX_DURATION_S", "MAX_POINTS", "to_trajectory"]

MAX_DURATION_S = 600.0  # a longer trajectory is refused, s
MAX_POINTS = 10_000  # more points than this are refused


def _seconds(duration: Any, where: str) -> float:
    sec, nanosec = duration.sec, duration.nanosec
    if not (isinstance(sec, int) and isinstance(nanosec, int) and 0 <= nanosec < 1_000_000_000):
        raise InputError(f"{where}: not a valid duration (sec {sec!r}, nanosec {nanosec!r})")
    return sec + nanosec * 1e-9


def _floats(values: Any, n: int, where: str) -> list[float] | None:
    """``values`` as n finite floats, None when empty; InputError otherwise."""
    out = [float(v) for v in values]
    if not out:
        return None
    if len(out) != n:
        raise InputError(f"{where}: {len(out)} values for {n} joint names")
    for k, v in enumerate(out):
        if not math.isfinite(v):
            raise InputError(f"{where}[{k}]: {v!r} is not a finite number")
    return out


def _joint_columns(names: Sequence[str], published: Sequence[str]) -> list[int]:
    columns = []
    for k, name in enumerate(names):
        if name not in published:
            raise InputError(
                f"joint_names[{k}]: unknown joint {name!r} (this gimbal's joints: "
                f"{', '.join(published)})"
            )
        if published.index(name) in columns:
            raise InputError(f"joint_names[{k}]: joint {name!r} is named twice")
        columns.append(published.index(name))
    return columns


def to_trajectory(
    msg: Any,
    *,
    published: Sequence[str],
    geometry: GimbalGeometry,
    start: Sequence[float],
    start_velocity: Sequence[float],
    rate_hz: float,
    future_s: float = 0.0,
) -> Trajectory:
    """The planned move of the JointTrajectory ``msg`` (read by attribute: ``joint_names``,
    ``points[i].positions / velocities / time_from_start``) from the joints ``start`` (rad)
    moving at ``start_velocity`` (rad/s), sampled at ``rate_hz``. ``published``: the joint
    names of /joint_states, in joint order; ``future_s``: how far ``header.stamp`` lies ahead
    of now (s; > one period is refused). Raises InputError / LimitError naming what is wrong."""
    if future_s > 1.0 / rate_hz:
        raise InputError(
            f"header.stamp: {future_s:.3f} s in the future; a delayed start is not supported "
            "(send a zero stamp)"
        )
    columns = _joint_columns(list(msg.joint_names), published)
    points = list(msg.points)
    if not points:
        raise InputError("points: the trajectory has no point")
    if len(points) > MAX_POINTS:
        raise InputError(f"points: {len(points)} points, at most {MAX_POINTS} are accepted")
    lower, upper = geometry.lower, geometry.upper
    times, rows, vels = [0.0], [np.array(start, dtype=float)], [np.array(start_velocity, float)]
    given = [True]
    for i, point in enumerate(points):
        where = f"points[{i}]"
        t = _seconds(point.time_from_start, f"{where}.time_from_start")
        if t <= times[-1]:
            raise InputError(
                f"{where}.time_from_start: {t:.6f} s is not after the previous point's "
                f"{times[-1]:.6f} s (times must increase from > 0)"
            )
        if t > MAX_DURATION_S:
            raise InputError(f"{where}.time_from_start: {t:.3f} s exceeds {MAX_DURATION_S:g} s")
        positions = _floats(point.positions, len(columns), f"{where}.positions")
        if positions is None:
            raise InputError(f"{where}.positions: empty (every point needs positions)")
        row = rows[0].copy()
        for col, value in zip(columns, positions, strict=True):
            if not lower[col] <= value <= upper[col]:
                raise LimitError(
                    f"{where}.positions: {math.degrees(value):.3f} deg outside the joint's "
                    f"range [{math.degrees(lower[col]):.3f}, {math.degrees(upper[col]):.3f}] deg",
                    joint=published[col],
                )
            row[col] = value
        velocity = _floats(point.velocities, len(columns), f"{where}.velocities")
        vel = np.zeros(3)
        if velocity is not None:
            for col, value in zip(columns, velocity, strict=True):
                vel[col] = value
        times.append(t)
        rows.append(row)
        vels.append(vel)
        given.append(velocity is not None)
    knots_t, knots_q = np.array(times), np.array(rows)
    knots_v = _velocities(knots_t, knots_q, np.array(vels), given)
    return _sample(geometry, knots_t, knots_q, knots_v, rate_hz)


def _velocities(t: FloatArray, q: FloatArray, v: FloatArray, given: list[bool]) -> FloatArray:
    """Knot velocities: given ones kept, the last zero unless given, interior ones from the
    neighbours (zero where a joint turns back)."""
    out = v.copy()
    n = len(t)
    for i in range(1, n):
        if given[i]:
            continue
        if i == n - 1:
            out[i] = 0.0
            continue
        before = (q[i] - q[i - 1]) / (t[i] - t[i - 1])
        after = (q[i + 1] - q[i]) / (t[i + 1] - t[i])
        mean = (q[i + 1] - q[i - 1]) / (t[i + 1] - t[i - 1])
        out[i] = np.where(before * after > 0, mean, 0.0)
    return out


def _sample(
    geometry: GimbalGeometry, t: FloatArray, q: FloatArray, v: FloatArray, rate_hz: float
) -> Trajectory:
    period = 1.0 / rate_hz
    count = math.ceil(t[-1] / period - 1e-9) + 1
    ts = np.arange(count) * period
    at = np.minimum(ts, t[-1])
    seg = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    h = (t[seg + 1] - t[seg])[:, None]
    s = ((at - t[seg]) / h[:, 0])[:, None]
    p0, p1, m0, m1 = q[seg], q[seg + 1], v[seg] * h, v[seg + 1] * h
    s2, s3 = s * s, s * s * s
    joints = (
        (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * m1
    )
    vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1
           + (3 * s2 - 2 * s) * m1) / h
    vel[ts > t[-1]] = 0.0
    traj = Trajectory(
        geometry,
        ts,
        fk_array(geometry, joints),
        joints,
        vel,
        seg.astype(np.int64),
    )
    traj.check()
    return traj
