"""Smooth mode of the planner: one C2 path through every waypoint, without stopping.

The waypoints' joint solutions (each by IK nearest the one before, from the present joints)
are joined by a natural cubic spline q(s) in joint space, with knots at the cumulative camera
angle between waypoints (chord-length parametrisation, rad). The camera orientation
FK(q(s)) is C2 in orientation (FK is smooth), its angular rate and acceleration continuous
through the waypoints, and, being planned on the joints, it has no speed blow-up near gimbal
lock. The spline is timed as one path (:func:`.timing.time_optimal`, or with jerk limits
one S-curve, :func:`.jerk.path_bounds`), at rest only at both ends. The camera does not
follow great arcs between waypoints in this mode.

Per waypoint: ``speed`` caps the camera speed on the stretch that ends at it; ``duration`` and a
``hold`` before the last waypoint are refused (the path does not stop); a hold at the last
waypoint is kept.

Owns :func:`smooth_pieces` and the spline (:func:`natural_cubic`). Imports the planning modules
below the planner (geometry, limits, kinematics, jacobian, arcpath, timing, piece, waypoint);
must not import :mod:`.planner` (it imports this one) nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from gimbalctl.errors import LimitError, PlanError
from gimbalctl.planning.arcpath import MAX_JOINT_STEP, GridPath
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.jerk import (
    SmoothedProfile,
    path_bounds,
    smoothed_profile,
    third_derivative,
)
from gimbalctl.planning.kinematics import fk_array, ik_nearest
from gimbalctl.planning.limits import (
    first_outside,
    range_text,
    speed_cap,
    speed_cap_bound,
)
from gimbalctl.planning.piece import Piece
from gimbalctl.planning.reach import unreachable_error
from gimbalctl.planning.timing import grid_times, time_optimal
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["natural_cubic", "smooth_pieces"]


def natural_cubic(u: FloatArray, y: FloatArray) -> FloatArray:
    """Second derivatives (n, 3) at the knots of the natural cubic spline through (u, y).

    Parameters
    ----------
    u : (n,) strictly increasing knots.
    y : (n, 3) values.
    """
    n = u.shape[0]
    m = np.zeros_like(y)
    if n < 3:
        return m
    h = np.diff(u)
    a = np.zeros((n - 2, n - 2))
    idx = np.arange(n - 2)
    a[idx, idx] = 2.0 * (h[:-1] + h[1:])
    a[idx[1:], idx[:-1]] = h[1:-1]
    a[idx[:-1], idx[1:]] = h[1:-1]
    slope = np.diff(y, axis=0) / h[:, None]
    rhs = 6.0 * (slope[1:] - slope[:-1])
    m[1:-1] = np.linalg.solve(a, rhs)
    return m


def _spline_eval(
    u: FloatArray, y: FloatArray, m: FloatArray, k: NDArray[np.intp], t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value, first and second derivative at offsets ``t`` into knot intervals ``k``."""
    h = (u[k + 1] - u[k])[:, None]
    mk, mk1 = m[k], m[k + 1]
    tt = t[:, None]
    b = (y[k + 1] - y[k]) / h - h * (2.0 * mk + mk1) / 6.0
    c = 0.5 * mk
    d = (mk1 - mk) / (6.0 * h)
    val = y[k] + tt * (b + tt * (c + tt * d))
    d1 = b + tt * (2.0 * c + 3.0 * tt * d)
    d2 = 2.0 * c + 6.0 * tt * d
    return val, d1, d2


def smooth_pieces(
    geom: GimbalGeometry,
    start: FloatArray,
    wps: list[Waypoint],
    cap: float | None,
    scale: float,
) -> list[Piece]:
    """The pieces (the spline, then an optional final hold) of a smooth plan."""
    for i, wp in enumerate(wps):
        if wp.duration is not None:
            raise PlanError(
                f"waypoint {i}: duration {wp.duration:g} s is not supported in smooth mode (the "
                "path does not stop at waypoints); give a speed, or plan without smooth"
            )
        if wp.hold > 0 and i < len(wps) - 1:
            raise PlanError(
                f"waypoint {i}: hold {wp.hold:g} s is not supported in smooth mode before the "
                "last waypoint (the path does not stop there)"
            )
    quats = np.stack([fk_array(geom, start)] + [wp.orientation.as_xyzw() for wp in wps])
    knots_j = [np.asarray(start, dtype=np.float64)]
    for i in range(len(wps)):
        sol, ok = ik_nearest(geom, quats[i + 1][None, :], knots_j[-1][None, :])
        if not ok[0]:
            raise unreachable_error(geom, quats[i + 1], i, wps[i].label)
        knots_j.append(sol[0])
    y = np.stack(knots_j)
    gaps = qk.angle_between(quats[:-1], quats[1:])
    for i, gap in enumerate(gaps.tolist()):
        if gap < 1e-9:
            raise PlanError(
                f"waypoint {i}: it repeats the orientation before it; smooth mode needs distinct "
                "consecutive waypoints"
            )
    u = np.concatenate(([0.0], np.cumsum(gaps)))
    m = natural_cubic(u, y)

    # grid: per knot interval enough points that no joint moves more than MAX_JOINT_STEP
    probe_k = np.repeat(np.arange(len(wps)), 64)
    probe_t = np.tile(np.linspace(0.0, 1.0, 64), len(wps)) * np.diff(u)[probe_k]
    _, d1, _ = _spline_eval(u, y, m, probe_k, probe_t)
    speed = np.abs(d1).max(axis=1).reshape(len(wps), 64).max(axis=1)  # rad per unit s
    counts = np.maximum(4, np.ceil(speed * np.diff(u) / (0.5 * MAX_JOINT_STEP))).astype(int)
    ks = np.repeat(np.arange(len(wps)), counts)
    local = np.concatenate([np.arange(c) / c for c in counts.tolist()])
    ts = local * np.diff(u)[ks]
    ks = np.append(ks, len(wps) - 1)
    ts = np.append(ts, u[-1] - u[-2])
    joints, dq, ddq = _spline_eval(u, y, m, ks, ts)
    s = u[ks] + ts

    outside = first_outside(geom, joints)
    if outside is not None:
        row, j = outside
        spec = geom.joints[j]
        raise LimitError(
            f"the smooth path overshoots the joint range on its way to this waypoint: "
            f"{spec.name} reaches {math.degrees(joints[row, j]):.3f} deg, outside "
            f"{range_text(spec)}; plan without smooth or add a waypoint",
            joint=spec.name,
            waypoint=int(ks[row]),
        )
    rate = np.linalg.norm(np.einsum("mij,mj->mi", axes(geom, joints), dq), axis=1)
    caps = [speed_cap(cap, wp.speed) for wp in wps]
    path = GridPath(s, fk_array(geom, joints), joints, dq, ddq, rate, None)

    def joints_at(i: NDArray[np.intp], delta: FloatArray) -> FloatArray:
        return _spline_eval(u, y, m, ks[i], ts[i] + delta)[0]

    per_waypoint = np.array([math.inf if c is None else c for c in caps])
    max_x = None
    if any(c is not None for c in caps):
        max_x = speed_cap_bound(rate, per_waypoint[ks] * scale)
    vmax, amax = geom.max_speeds * scale, geom.max_accels * scale
    x = time_optimal(s, dq, ddq, vmax, amax, max_x)
    t_grid = grid_times(s, x)
    piece = Piece(len(wps) - 1, float(t_grid[-1]), path, t_grid, x)
    if geom.jerk_configured:  # the faster of one S-curve and the smoothed time-optimal profile
        jmax = np.array([j.max_jerk for j in geom.joints], dtype=np.float64) * scale
        lowest = float(per_waypoint.min())  # the S-curve keeps the tightest cap on all of it
        wmax = lowest * scale if math.isfinite(lowest) else None
        dddq = third_derivative(s, ddq)
        curve = path_bounds(s, dq, ddq, vmax, amax, jmax, rate, wmax, dddq)
        smoothed = smoothed_profile(s, dq, ddq, x, t_grid, vmax, amax, jmax, dddq=dddq)
        if max_x is not None:  # per-waypoint caps: the smoothed profile stretched to keep them
            smoothed = _capped(smoothed, rate, per_waypoint[ks] * scale)
        profile = curve if curve.duration <= smoothed.duration else smoothed
        piece = Piece(len(wps) - 1, profile.duration, path, profile=profile)
    piece.joints_at = joints_at
    piece.interval_waypoint = ks[:-1].astype(np.int64)
    pieces = [piece]
    if wps[-1].hold > 0:
        pieces.append(Piece(len(wps) - 1, wps[-1].hold, hold_joints=y[-1]))
    return pieces


def _capped(profile: SmoothedProfile, rate: FloatArray, cap: FloatArray) -> SmoothedProfile:
    """``profile`` stretched until the camera speed rate · ṡ stays under ``cap`` (M,) rad/s,
    the per-grid-point caps (measured at as many times as the profile was)."""
    t = np.linspace(0.0, profile.duration, 1500)
    pos, sd, _ = profile.sample(t)
    i = np.clip(np.searchsorted(profile.s_rel, pos, side="right") - 1, 0, len(rate) - 1)
    ratio = float((np.interp(pos, profile.s_rel, rate) * sd / cap[i]).max())
    return replace(profile, stretch=profile.stretch * max(1.0, ratio))
