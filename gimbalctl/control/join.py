"""Entering a planned move while the joints are moving: a jerk-limited join onto the plan.

A planned trajectory starts at rest. When a planned move replaces a target or a rate
mid-motion, stopping first would jolt the camera and waste time, so the move is entered
through a join: a Ruckig trajectory from the commanded state (position, velocity,
acceleration) to the state of one of the plan's samples (its position and planned velocity,
and the acceleration of the planned velocities around it), under every joint's speed,
acceleration and jerk limit, whose duration is a whole number of control periods (Ruckig's
discrete durations). The cycle plays the join's samples, then the plan from the sample after
the one joined. Position, speed and acceleration
are continuous at both ends.

The sample joined is the one of the plan's first half whose velocity is nearest the present
velocity (relative to the speed limits): a move in the direction the joints already turn is
joined at speed; one that reverses them is joined near its start. A join that would leave a
joint's range, or break the camera speed cap, is tried again with the cap shared out as
per-joint speed limits that add up to it (as a target move shares it), then the same two ways
at the plan's first sample (a stop-and-go onto the plan); if all fail, LimitError names the
joint and nothing changes. A plan made from a commanded pose the joints have since left (the
cycle ran on while it was planned) is joined from where they are, at rest or not.

Owns :func:`join_path`. Imports numpy, ruckig, the planning geometry and trajectory, the
motion module's extrema and the error tree.
"""

from __future__ import annotations

import math

import numpy as np
from ruckig import (
    DurationDiscretization,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
)
from ruckig import Trajectory as RuckigTrajectory

from gimbalctl.control.motion import Commanded, extrema, speed_shares
from gimbalctl.errors import LimitError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.trajectory import Trajectory

__all__ = ["join_path"]


def _sample_states(traj: Trajectory, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The plan's velocities (rad/s, as planned) and accelerations (rad/s², central
    differences of those velocities, one-sided at the ends) at its samples: the state a join
    must end in to run into the following samples without a jerk bump."""
    v = traj.velocities
    a = np.gradient(v, period, axis=0) if len(v) > 1 else np.zeros_like(v)
    return v, a


def _candidate(traj: Trajectory, velocity: list[float], limits: np.ndarray) -> int:
    half = max(1, len(traj.t) // 2)
    mismatch = np.max(np.abs(traj.velocities[:half] - np.asarray(velocity)) / limits, axis=1)
    return int(np.argmin(mismatch))


def join_path(
    traj: Trajectory,
    state: Commanded,
    geometry: GimbalGeometry,
    ranges: tuple[list[float], list[float]],
    camera_cap: float | None,
) -> tuple[list[Commanded], int]:
    """The join from ``state`` onto ``traj``: (its samples, one per period, the last at the
    plan's sample k; k). Raises LimitError when no join stays in the ranges and the cap."""
    period = float(traj.t[1] - traj.t[0]) if len(traj.t) > 1 else 0.01
    vel, acc = _sample_states(traj, period)
    speeds = geometry.max_speeds
    first = _candidate(traj, state.velocity, speeds)
    failure = ""
    for k in dict.fromkeys((first, 0)):
        for max_velocity in _speed_limits(traj, vel, acc, k, state, geometry, camera_cap):
            rows, failure = _try(
                traj, vel, acc, k, state, geometry, ranges, camera_cap, period, max_velocity
            )
            if rows is not None:
                return [Commanded(p, v, a) for p, v, a in rows], k
    raise LimitError(f"cannot join the planned move from the present motion: {failure}")


def _speed_limits(
    traj: Trajectory,
    vel: np.ndarray,
    acc: np.ndarray,
    k: int,
    state: Commanded,
    geometry: GimbalGeometry,
    cap: float | None,
) -> list[list[float]]:
    """The joint speed limits (rad/s) a join onto sample ``k`` is tried with: the joints' own,
    then (with a camera speed ``cap``) the cap shared out as a target move shares it, each
    joint at least as fast as the sample's velocity carried on by its acceleration needs."""
    limits = [geometry.max_speeds.tolist()]
    if cap is not None:
        jerks = geometry.jerk_limits
        shares = speed_shares(
            cap,
            geometry.max_speeds.tolist(),
            jerks.tolist(),
            list(state.velocity),
            list(state.acceleration),
            list(state.position),
            traj.joints[k].tolist(),
        )
        need = np.abs(vel[k]) + acc[k] ** 2 / (2.0 * jerks)
        shared = np.minimum(np.maximum(shares, need * (1 + 1e-6)), geometry.max_speeds)
        limits.append(shared.tolist())
    return limits


def _try(
    traj: Trajectory,
    vel: np.ndarray,
    acc: np.ndarray,
    k: int,
    state: Commanded,
    geometry: GimbalGeometry,
    ranges: tuple[list[float], list[float]],
    cap: float | None,
    period: float,
    max_velocity: list[float],
) -> tuple[list[tuple[list[float], list[float], list[float]]] | None, str]:
    inp = InputParameter(3)
    inp.current_position = list(state.position)
    inp.current_velocity = list(state.velocity)
    inp.current_acceleration = list(state.acceleration)
    inp.target_position = traj.joints[k].tolist()
    speeds = geometry.max_speeds
    if np.any(np.abs(vel[k]) > speeds * (1 + 1e-9)):
        return None, f"sample {k} of the plan is faster than a joint's speed limit"
    # within rounding of the limit (Ruckig refuses a target velocity beyond max_velocity)
    inp.target_velocity = (np.minimum(np.abs(vel[k]), speeds) * np.sign(vel[k])).tolist()
    inp.target_acceleration = acc[k].tolist()
    inp.max_velocity = max_velocity
    inp.max_acceleration = geometry.max_accels.tolist()
    inp.max_jerk = geometry.jerk_limits.tolist()
    inp.synchronization = Synchronization.Time
    inp.duration_discretization = DurationDiscretization.Discrete
    otg = Ruckig(3, period)
    path = RuckigTrajectory(3)
    try:
        result = otg.calculate(inp, path)
    except (RuckigError, ValueError) as exc:  # an input Ruckig cannot reach under these limits
        return None, f"Ruckig found no join ({exc or type(exc).__name__})"
    if result not in (Result.Working, Result.Finished):
        return None, f"Ruckig found no join ({result.name})"
    lows, highs = extrema(path)
    for name, lo, hi, low, up in zip(geometry.names, lows, highs, *ranges, strict=True):
        if lo < low - 1e-12 or hi > up + 1e-12:
            return None, f"joint {name!r} would leave its range on the way"
    n = max(1, round(path.duration / period))
    rows = [path.at_time(i * period) for i in range(1, n + 1)]
    rows[-1] = (inp.target_position, inp.target_velocity, inp.target_acceleration)
    if cap is not None:
        q = np.array([r[0] for r in rows])
        v = np.array([r[1] for r in rows])
        omega = np.einsum("nij,nj->ni", axes(geometry, q), v)
        worst = float(np.max(np.linalg.norm(omega, axis=1)))
        if worst > cap * (1 + 1e-6):
            return None, (
                f"the camera would turn at {math.degrees(worst):.1f} deg/s, above the cap of "
                f"{math.degrees(cap):.1f} deg/s"
            )
    return [(list(p), list(v), list(a)) for p, v, a in rows], ""
