"""The planner: present joints + waypoints -> a :class:`~gimbalctl.trajectory.Trajectory`.

Path (in SO(3), then followed in joint space):

- default: one shortest-arc slerp per segment, stopping at each waypoint (and holding there for
  ``Waypoint.hold`` s). The camera follows the great arc exactly: every sample's quaternion is
  the slerp at that sample's path parameter, and its joints are the IK solution of it.
- ``smooth=True``: one C2 curve through all waypoints that does not stop at them (see
  :mod:`gimbalctl.smooth`).

Each arc is sampled on a grid in its parameter s, refined until no joint moves more than
:data:`MAX_JOINT_STEP` between neighbours and no dq/ds changes by more than 10 % (near gimbal
lock the grid gets as fine as 1e-13), and followed by continuous IK
(:func:`gimbalctl.kinematics.ik_path`). dq/ds and d²q/ds² come from the IK Jacobian
(:func:`gimbalctl.kinematics.path_derivatives`), and from central differences within 1e-6 rad
of the lock. Samples between grid points are exact: q(s_i + δ) = exp(δω) q(s_i), then IK.

At gimbal lock (the middle joint at ±90°):

- rows exactly at the lock get the free split of the aligned joints that continues the joints
  smoothly (:func:`_extend_through_lock`);
- where the arc touches the lock and goes on with another split (it starts there, or crosses it
  and the limits forbid the middle joint past 90°), the camera stops at the lock while the outer
  and inner joints turn in place (a *null move*, a straight joint-space line), then goes on;
- if the nearest continuation past the lock runs out of the middle joint's range, the arc is
  followed on the principal branch instead (the outer and inner joints swing round);
- an arc that runs along the lock (within ~1e-7 rad of it for a long stretch) cannot be timed
  reliably there and is refused with a message asking for a waypoint away from the lock.

Timing (:mod:`gimbalctl.timing`):

- no duration: time-optimal under every joint's speed and acceleration limit and the camera
  speed cap (the lesser of ``max_camera_speed`` and ``Waypoint.speed``, rad/s), which slows the
  camera down by itself where the joints need it (near gimbal lock);
- ``Waypoint.duration`` (s): minimum-jerk scaling over exactly that time, refused with a
  :class:`~gimbalctl.errors.LimitError` stating the shortest feasible duration if it breaks a
  limit (and with a PlanError if the move needs a null move, which stops the camera).

The limits are used scaled by :data:`LIMIT_SCALE` so that the continuous motion between grid
points stays inside them; the result is always verified by :meth:`Trajectory.check` before it is
returned. The whole move is stretched by less than one control period so that its duration is a
whole number of periods: samples are at t = k / rate_hz, k = 0..N−1, the last one at rest.

Bad input (NaN, non-positive rate or limits, a waypoint outside the joint ranges or not
reachable, a duration too short) raises :class:`~gimbalctl.errors.PlanError` or
:class:`~gimbalctl.errors.LimitError` naming the waypoint, the joint and the numbers before
anything is produced.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gimbalctl import qkernels as qk
from gimbalctl.errors import InputError, LimitError, PlanError
from gimbalctl.geometry import GimbalGeometry, Joint
from gimbalctl.kinematics import (
    ANGLE_TOL,
    _decompose,
    _locked_one,
    _select,
    fk_array,
    ik_path,
    path_derivatives,
)
from gimbalctl.quaternion import Quaternion
from gimbalctl.timing import (
    grid_times,
    min_jerk,
    min_jerk_shortest,
    sample_profile,
    time_optimal,
)
from gimbalctl.trajectory import Trajectory

__all__ = ["LIMIT_SCALE", "MAX_JOINT_STEP", "Waypoint", "plan"]

FloatArray = NDArray[np.float64]

#: Largest joint change (rad) between neighbouring points of the path grid.
MAX_JOINT_STEP = math.radians(0.5)
#: Initial grid step of a path, rad of camera rotation.
_INITIAL_STEP = math.radians(0.25)
#: The joint limits are planned at this fraction of their value (grid discretisation margin).
LIMIT_SCALE = 0.998
#: Largest relative change of dq/ds across a grid interval.
_MAX_REL_CHANGE = 0.1
#: A joint jump across an interval shorter than this (rad of camera rotation), this close to
#: gimbal lock (rad), that keeps the camera still is a null move: the aligned joints turn in
#: place (their split is resolved no finer: closer to the lock it is rounding noise,
#: ~1e-16 / distance rad).
_NULL_SPAN = 1e-9
#: Most grid points of one segment (a guard against paths that hug gimbal lock).
_MAX_GRID = 100_000
#: Grid intervals shorter than this (in s, the path parameter in [0, 1]) are not split further.
_MIN_DS = 1e-13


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
    """

    orientation: Quaternion
    hold: float = 0.0
    duration: float | None = None
    speed: float | None = None

    def __post_init__(self) -> None:
        q = self.orientation
        if not isinstance(q, Quaternion):
            q = Quaternion.from_xyzw(q)
        if not q.single:
            raise InputError(f"Waypoint.orientation: expected one quaternion, got {len(q)}")
        object.__setattr__(self, "orientation", q)


@dataclass
class _Path:
    """A path on a grid: s (M,), quaternions (M, 4), joints and derivatives (M, 3), camera
    rate dθ/ds (M,), and how to evaluate it between grid points."""

    s: FloatArray
    quats: FloatArray
    joints: FloatArray
    dq: FloatArray
    ddq: FloatArray
    rate: FloatArray
    omega: FloatArray | None = None  # slerp: world angular velocity per unit s (rad)


@dataclass
class _Piece:
    """A timed piece of the move: a path with its timing, or a hold (path None)."""

    waypoint: int
    duration: float
    path: _Path | None = None
    t_grid: FloatArray | None = None  # time-optimal timing: times and x = ṡ² on path.s
    x: FloatArray | None = None
    min_jerk: bool = False
    hold_joints: FloatArray | None = None
    # joint-space paths (smooth mode): joints_at(i, δ) -> (n, 3) at s = s_i + δ, and the
    # waypoint index of every grid interval
    joints_at: Callable[[NDArray[np.intp], FloatArray], FloatArray] | None = None
    interval_waypoint: NDArray[np.int64] | None = None


# --- validation ------------------------------------------------------------------------------


def _positive(value: Any, what: str, allow_none: bool = False, allow_zero: bool = False) -> Any:
    if value is None and allow_none:
        return None
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        want = ">= 0" if allow_zero else "> 0"
        raise PlanError(f"{what} must be a finite number {want}, got {value!r}")
    return float(value)


def _start(geom: GimbalGeometry, start_joints: Any) -> FloatArray:
    try:
        arr = np.asarray(start_joints, dtype=np.float64)
    except (TypeError, ValueError):
        raise PlanError(
            f"start_joints: expected 3 joint angles (rad), got {start_joints!r}"
        ) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PlanError(
            f"start_joints: expected 3 finite joint angles (rad), got {start_joints!r}"
        )
    for j, spec in enumerate(geom.joints):
        if not spec.lower - ANGLE_TOL <= arr[j] <= spec.upper + ANGLE_TOL:
            raise LimitError(
                f"start angle {math.degrees(arr[j]):.3f} deg is outside "
                f"[{math.degrees(spec.min_angle):.3f}, {math.degrees(spec.max_angle):.3f}] deg",
                joint=spec.name,
            )
    return arr


def _waypoints(waypoints: Any) -> list[Waypoint]:
    if isinstance(waypoints, Waypoint | Quaternion) or not isinstance(waypoints, Sequence):
        raise PlanError(
            f"waypoints: expected a sequence of Waypoint or Quaternion, got {waypoints!r}"
        )
    if len(waypoints) == 0:
        raise PlanError("waypoints: expected at least one waypoint, got none")
    out = []
    for i, wp in enumerate(waypoints):
        if isinstance(wp, Quaternion):
            if not wp.single:
                raise PlanError(f"waypoint {i}: expected one quaternion, got a stack of {len(wp)}")
            wp = Waypoint(wp)
        elif not isinstance(wp, Waypoint):
            raise PlanError(f"waypoint {i}: expected a Waypoint or a Quaternion, got {wp!r}")
        _positive(wp.hold, f"waypoint {i}: hold (s)", allow_zero=True)
        _positive(wp.duration, f"waypoint {i}: duration (s)", allow_none=True)
        _positive(wp.speed, f"waypoint {i}: speed (rad/s)", allow_none=True)
        if wp.duration is not None and wp.speed is not None:
            raise PlanError(f"waypoint {i}: give a duration or a speed, not both")
        out.append(wp)
    return out


def _at_waypoint(exc: LimitError, index: int) -> LimitError:
    text = str(exc)
    prefix = f"joint {exc.joint!r}: "
    text = text.removeprefix(prefix)
    return LimitError(text, joint=exc.joint, waypoint=index)


# --- paths -----------------------------------------------------------------------------------


def _derivatives(s: FloatArray, y: FloatArray) -> FloatArray:
    """Second-order finite-difference derivative dy/ds on a non-uniform grid (M >= 2)."""
    if s.shape[0] == 2:
        d = (y[1] - y[0]) / (s[1] - s[0])
        return np.stack([d, d])
    return np.gradient(y, s, axis=0, edge_order=2)


#: Closer than this to gimbal lock (rad) dq/ds is taken from central differences of the joints:
#: there A⁻¹ω amplifies the rounding of the joints' split (~1e-16 / distance) once more.
_FD_NEAR_LOCK = 1e-6


def _piecewise_gradient(s: FloatArray, y: FloatArray, cuts: list[int]) -> FloatArray:
    """d y / d s by central differences, separately on the runs between the cut intervals."""
    out = np.zeros_like(y)
    lo = 0
    for k in [*cuts, len(s) - 1]:
        if k > lo:
            out[lo : k + 1] = _derivatives(s[lo : k + 1], y[lo : k + 1])
        lo = k + 1
    return out


def _grid_derivatives(
    geom: GimbalGeometry,
    s: FloatArray,
    joints: FloatArray,
    omega: FloatArray,
    cuts: list[int] | None = None,
    second: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """dq/ds and d²q/ds² on a grid of the arc: the analytic IK Jacobian, and central
    differences of the (continuous, policy-chosen) joints at and near gimbal lock; ``cuts``
    are grid intervals (null moves) the differences must not straddle."""
    dq, ddq, regular = path_derivatives(geom, joints, omega, second)
    lock_dist = np.abs(np.sin(joints[:, 1]) if geom.proper else np.cos(joints[:, 1]))
    near = ~regular | (lock_dist < _FD_NEAR_LOCK)
    if near.any():
        fd1 = _piecewise_gradient(s, joints, cuts or [])
        dq[near] = fd1[near]
        if second:
            ddq[near] = _piecewise_gradient(s, dq, cuts or [])[near]
    return dq, ddq


def _is_null_move(geom: GimbalGeometry, a: FloatArray, b: FloatArray) -> bool:
    """True if the straight joint-space line a -> b keeps the camera still (within
    :data:`_NULL_SPAN` rad beyond the distance between its ends): a turn of the aligned outer
    and inner joints at gimbal lock."""
    line = a + np.linspace(0.0, 1.0, 9)[:, None] * (b - a)
    quats = fk_array(geom, line)
    moved = qk.angle_between(quats[:1], quats)
    return bool(moved.max() <= _NULL_SPAN + moved[-1])


def _extend_through_lock(
    geom: GimbalGeometry, s: FloatArray, quats: FloatArray, joints: FloatArray
) -> FloatArray:
    """Rows exactly at gimbal lock: choose the free split so the joints move smoothly.

    IK at the lock holds the outer joint at the previous row's value; along a path the better
    choice is a smooth one. For each run of locked rows the outer joint is interpolated
    linearly between the rows around the run; a run that ends the path continues the two rows
    before it (or, if there are none, runs linearly to IK's own choice at the last row). The
    inner joint takes the rest. Row 0 (the present joints) is never changed.
    """
    ang, _, locked, sigma = _decompose(geom, quats)
    locked = locked.copy()
    locked[0] = False
    if not locked.any():
        return joints
    out = joints.copy()
    o, n = geom.outer, len(s)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], locked.astype(np.int8), [0]))))
    for r0, r1 in zip(edges[::2].tolist(), (edges[1::2] - 1).tolist(), strict=True):
        left = r0 - 1
        if r1 + 1 < n:
            right_s, right_o = s[r1 + 1], out[r1 + 1, o]
        elif r0 >= 2 and not locked[r0 - 2]:
            slope = (out[left, o] - out[left - 1, o]) / (s[left] - s[left - 1])
            right_s, right_o = s[r1], out[left, o] + slope * (s[r1] - s[left])
        else:
            right_s, right_o = s[r1], out[r1, o]
        for r in range(r0, r1 + 1):
            f = (s[r] - s[left]) / (right_s - s[left]) if right_s > s[left] else 1.0
            prev = out[r - 1].copy()
            prev[o] = out[left, o] + f * (right_o - out[left, o])
            sol = _locked_one(geom, ang[r], float(sigma[r]), prev)
            if sol is not None:
                out[r] = sol
    return out


def _refined_slerp(
    geom: GimbalGeometry, q0: FloatArray, q1: FloatArray, j0: FloatArray, angle: float,
    omega: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, list[int]]:
    """Grid s, quaternions and continuous joints along the slerp q0 -> q1, and the grid
    intervals where the joints turn in place at gimbal lock (null moves).

    An interval is split while a joint moves more than :data:`MAX_JOINT_STEP` across it or a
    joint's dq/ds changes by more than :data:`_MAX_REL_CHANGE` of its size (near gimbal lock).
    New points are solved by continuous IK from the interval's left end; if that continuation
    does not land on the interval's right end (a branch change), the rest is solved again. A
    jump that survives down to :data:`_MIN_DS` is a null move if the straight joint line keeps
    the camera still (the path touches the lock and continues with another split of the
    aligned joints); otherwise the path is refused (:func:`_jump_error`).
    """
    n = max(4, math.ceil(angle / _INITIAL_STEP)) + 1
    s = np.linspace(0.0, 1.0, n)
    quats = qk.slerp(q0, q1, s)
    joints = _extend_through_lock(geom, s, quats, ik_path(geom, quats, j0))
    dq = _grid_derivatives(geom, s, joints, omega, second=False)[0]
    null_at: set[float] = set()  # s at the left end of each null-move interval
    for _ in range(200):
        step = np.abs(np.diff(joints, axis=0)).max(axis=1)
        size = np.maximum(np.abs(dq[:-1]).max(axis=1), np.abs(dq[1:]).max(axis=1))
        rel = np.abs(np.diff(dq, axis=0)).max(axis=1) / (size + 1e-12)
        ds = np.diff(s)
        # distance (rad, to first order) of each row from gimbal lock
        lock_dist = np.abs(np.sin(joints[:, 1]) if geom.proper else np.cos(joints[:, 1]))
        # dq/ds changes only matter where the joints move, on intervals not much finer than
        # the scale of the features near the lock (the distance to it), and not right at the
        # lock, where they are rounding noise of A⁻¹ω (relative size ~1e-16 / distance²)
        feature = np.maximum(lock_dist[:-1], lock_dist[1:])
        rel = np.where(
            (step > MAX_JOINT_STEP * 1e-3) & (ds * angle > 1e-3 * feature) & (feature > 1e-7),
            rel,
            0.0,
        )
        need = np.maximum(step / MAX_JOINT_STEP, rel / _MAX_REL_CHANGE)
        splittable = ds >= _MIN_DS
        near_lock = np.minimum(lock_dist[:-1], lock_dist[1:]) <= _NULL_SPAN
        jumps = (step > MAX_JOINT_STEP) & (ds * angle <= _NULL_SPAN) & near_lock
        for k in np.flatnonzero(jumps).tolist():
            if float(s[k]) not in null_at and _is_null_move(geom, joints[k], joints[k + 1]):
                null_at.add(float(s[k]))
        for k in np.flatnonzero((step > MAX_JOINT_STEP) & ~splittable).tolist():
            if float(s[k]) not in null_at:
                raise _jump_error(geom, quats, joints, k)
        if null_at:
            splittable &= ~np.isin(s[:-1], list(null_at))
        bad = np.flatnonzero((need > 1.0) & splittable)
        if bad.size == 0:
            break
        if s.size > _MAX_GRID:
            lock_min = float(lock_dist.min())
            raise PlanError(
                f"the great arc runs within {math.degrees(lock_min):.3g} deg of gimbal lock "
                f"where the joints cannot follow it smoothly (more than {_MAX_GRID} grid "
                "points); add a waypoint away from the lock"
            )
        counts = np.minimum(64, np.ceil(2.0 * need[bad])).astype(np.int64)  # sub-intervals
        # per bad interval k: its (counts-1) interior points, then a copy of point k+1
        run_len = counts  # interior points + the check row
        owner = np.repeat(bad, run_len)
        pos = np.arange(owner.size) - np.repeat(np.cumsum(run_len) - run_len, run_len) + 1
        frac = pos / np.repeat(counts, run_len)
        sub = s[owner] + frac * (s[owner + 1] - s[owner])
        is_check = pos == np.repeat(counts, run_len)
        sub[is_check] = s[owner[is_check]]  # placeholder, replaced by the exact node below
        qs = qk.slerp(q0, q1, sub)
        qs[is_check] = quats[owner[is_check] + 1]
        first = np.cumsum(run_len) - run_len
        js = ik_path(geom, qs, joints[bad[0]],
                     {int(f): joints[k] for f, k in zip(first.tolist(), bad.tolist(), strict=True)})
        redo = bool(np.abs(js[is_check] - joints[owner[is_check] + 1]).max() > 1e-9)
        keep = ~is_check
        new_s, new_q, new_j = [s, sub[keep]], [quats, qs[keep]], [joints, js[keep]]
        s = np.concatenate(new_s)
        order = np.argsort(s, kind="stable")
        s = s[order]
        quats = np.concatenate(new_q)[order]
        if redo:
            joints = ik_path(geom, quats, j0)
            null_at.clear()
        else:
            joints = np.concatenate(new_j)[order]
        joints = _extend_through_lock(geom, s, quats, joints)
        cuts = np.flatnonzero(np.isin(s[:-1], list(null_at))).tolist() if null_at else []
        dq = _grid_derivatives(geom, s, joints, omega, cuts, second=False)[0]
    else:  # pragma: no cover - the loop always ends by size or by _MIN_DS
        raise PlanError("path refinement did not converge")
    nulls = sorted(int(k) for k in np.flatnonzero(np.isin(s[:-1], list(null_at))))
    return s, quats, joints, nulls


def _jump_error(geom: GimbalGeometry, quats: FloatArray, joints: FloatArray, k: int) -> LimitError:
    """The error for a path whose continuous joint solution breaks between samples k, k+1."""
    free = GimbalGeometry.from_values(
        geom.sequence,
        max_speeds=geom.max_speeds.tolist(),
        max_accels=geom.max_accels.tolist(),
        continuous=(True, True, True),
        names=geom.names,
    )
    onward = ik_path(free, quats[k + 1 : k + 2], joints[k])[0]
    where = (
        f"at joints {np.degrees(joints[k]).round(3).tolist()} deg (orientation "
        f"xyzw={np.round(quats[k], 6).tolist()})"
    )
    outside = (onward < geom.lower - ANGLE_TOL) | (onward > geom.upper + ANGLE_TOL)
    if np.abs(onward - joints[k]).max() <= MAX_JOINT_STEP and outside.any():
        j = int(np.flatnonzero(outside)[0])
        spec = geom.joints[j]
        side, bound = (
            ("min", spec.min_angle) if onward[j] < geom.lower[j] else ("max", spec.max_angle)
        )
        return LimitError(
            f"the path leaves the joint range {where}: {spec.name} would pass its {side} "
            f"{math.degrees(bound):.3f} deg and no other joint solution continues the move; "
            "add a waypoint that goes around",
            joint=spec.name,
        )
    delta = np.abs(joints[k + 1] - joints[k])
    j = int(np.argmax(delta / geom.max_speeds))
    spec = geom.joints[j]
    return LimitError(
        f"the path crosses gimbal lock {where} where {spec.name} would have to jump from "
        f"{math.degrees(joints[k, j]):.3f} to {math.degrees(joints[k + 1, j]):.3f} deg; "
        "add a waypoint that passes beside the lock",
        joint=spec.name,
    )


def _slerp_paths(
    geom: GimbalGeometry, q0: FloatArray, q1: FloatArray, j0: FloatArray
) -> list[_Path]:
    """The move along the great arc q0 -> q1 from joints j0: arc pieces, and joint-space null
    moves where the path needs the joints to turn in place at gimbal lock. Empty if q0 = q1."""
    angle = float(qk.angle_between(q0, q1))
    if angle < 1e-12:
        return []
    # world angular velocity per unit s, taken from the slerp itself (at a half turn the
    # shortest arc is ambiguous: the axis must be the one the slerp kernel goes round)
    half = qk.slerp(q0, q1, 0.5)
    omega = 2.0 * qk.to_rotvec(qk.multiply(half, qk.conjugate(q0)))
    try:
        s, quats, joints, nulls = _refined_slerp(geom, q0, q1, j0, angle, omega)
    except LimitError:
        # Past the lock the nearest continuation keeps the outer joint and takes the middle
        # joint beyond ±90 deg; if that runs out of range, follow the principal branch instead
        # (the outer and inner joints swing round at the lock), when the start allows it.
        principal = _principal(geom)
        if principal is None or not principal.lower[1] <= j0[1] <= principal.upper[1]:
            raise
        try:
            s, quats, joints, nulls = _refined_slerp(principal, q0, q1, j0, angle, omega)
        except LimitError:
            pass
        else:
            return _split_paths(geom, s, quats, joints, nulls, angle, omega)
        raise
    return _split_paths(geom, s, quats, joints, nulls, angle, omega)


def _principal(geom: GimbalGeometry) -> GimbalGeometry | None:
    """The geometry with the middle joint limited to its principal range ([−90, 90] deg
    Tait–Bryan, [0, 180] deg proper), or None if that changes nothing or leaves no range."""
    lo, hi = (0.0, math.pi) if geom.proper else (-math.pi / 2, math.pi / 2)
    mid = geom.joints[1]
    new_lo, new_hi = max(mid.lower, lo), min(mid.upper, hi)
    if (new_lo, new_hi) == (mid.lower, mid.upper) or not new_lo < new_hi:
        return None
    joints = list(geom.joints)
    joints[1] = Joint(mid.name, mid.max_speed, mid.max_accel, new_lo, new_hi, False)
    return GimbalGeometry(geom.sequence, tuple(joints), geom.home)  # type: ignore[arg-type]


def _split_paths(
    geom: GimbalGeometry,
    s: FloatArray,
    quats: FloatArray,
    joints: FloatArray,
    nulls: list[int],
    angle: float,
    omega: FloatArray,
) -> list[_Path]:
    """Cut the refined grid into arc paths and null moves (merged runs of null intervals)."""
    # merge runs of consecutive null intervals [k, m] into one turn in place, if it is one
    runs: list[tuple[int, int]] = []
    for k in nulls:
        if runs and runs[-1][1] == k and _is_null_move(geom, joints[runs[-1][0]], joints[k + 1]):
            runs[-1] = (runs[-1][0], k + 1)
        else:
            runs.append((k, k + 1))
    paths = []
    lo = 0
    for a, b in [*runs, (len(s) - 1, len(s) - 1)]:
        if a > lo:
            sl = slice(lo, a + 1)
            dq, ddq = _grid_derivatives(geom, s[sl], joints[sl], omega)
            paths.append(
                _Path(s[sl], quats[sl], joints[sl], dq, ddq, np.full(a + 1 - lo, angle), omega)
            )
        if b > a:
            paths.append(_joint_line(geom, joints[a], joints[b]))
        lo = b
    return paths


def _joint_line(geom: GimbalGeometry, a: FloatArray, b: FloatArray) -> _Path:
    """A straight joint-space move a -> b (a null move: the camera stays still)."""
    s = np.linspace(0.0, 1.0, 33)
    joints = a + s[:, None] * (b - a)
    dq = np.broadcast_to(b - a, joints.shape).copy()
    return _Path(s, fk_array(geom, joints), joints, dq, np.zeros_like(dq), np.zeros_like(s))


# --- timing ----------------------------------------------------------------------------------


def _cap(global_cap: float | None, wp_speed: float | None) -> float | None:
    caps = [c for c in (global_cap, wp_speed) if c is not None]
    return min(caps) if caps else None


def _time_path(
    geom: GimbalGeometry, path: _Path, index: int, wp: Waypoint, cap: float | None, scale: float
) -> _Piece:
    vmax = geom.max_speeds * scale
    amax = geom.max_accels * scale
    wmax = None if cap is None else cap * scale
    if wp.duration is None:
        max_x = None
        if wmax is not None:
            moving = path.rate > 0
            max_x = np.full(path.s.shape, np.inf)
            max_x[moving] = (wmax / path.rate[moving]) ** 2
        x = time_optimal(path.s, path.dq, path.ddq, vmax, amax, max_x)
        t_grid = grid_times(path.s, x)
        return _Piece(index, float(t_grid[-1]), path, t_grid, x)
    shortest, binding = min_jerk_shortest(path.s, path.dq, path.ddq, vmax, amax, path.rate, wmax)
    if wp.duration < shortest:
        shortest_ms = math.ceil(shortest * 1000.0) / 1000.0
        if binding.joint is None:
            what = f"the camera speed cap {math.degrees(cap or 0.0):.3f} deg/s"
            joint = None
        else:
            spec = geom.joints[binding.joint]
            joint = spec.name
            what = (
                f"the {binding.kind} limit "
                + (f"{math.degrees(spec.max_speed):.3f} deg/s" if binding.kind == "speed"
                   else f"{math.degrees(spec.max_accel):.3f} deg/s²")
            )
        raise LimitError(
            f"duration {wp.duration:g} s breaks {what}; the shortest feasible duration is "
            f"{shortest_ms:.3f} s",
            joint=joint,
            waypoint=index,
        )
    return _Piece(index, float(wp.duration), path, min_jerk=True)


# --- sampling --------------------------------------------------------------------------------


def _interp_rows(x: FloatArray, xp: FloatArray, fp: FloatArray) -> FloatArray:
    return np.stack([np.interp(x, xp, fp[:, j]) for j in range(fp.shape[1])], axis=1)


def _eval_piece(
    geom: GimbalGeometry, piece: _Piece, tau: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """Quaternions, joints, joint velocities and waypoint indices of a piece at local times
    ``tau`` (s)."""
    n = tau.shape[0]
    if piece.path is None:
        assert piece.hold_joints is not None
        joints = np.broadcast_to(piece.hold_joints, (n, 3)).copy()
        wp = np.full(n, piece.waypoint, dtype=np.int64)
        return fk_array(geom, joints), joints, np.zeros((n, 3)), wp
    path = piece.path
    if piece.min_jerk:
        span = path.s[-1] - path.s[0]
        sig, d1, _ = min_jerk(np.clip(tau / piece.duration, 0.0, 1.0))
        s = path.s[0] + span * sig
        sd = span * d1 / piece.duration
        i = np.clip(np.searchsorted(path.s, s, side="right") - 1, 0, len(path.s) - 2)
        delta = s - path.s[i]
    else:
        assert piece.t_grid is not None and piece.x is not None
        i, delta, sd, _ = sample_profile(path.s, piece.x, piece.t_grid, tau)
    frac = (delta / (path.s[i + 1] - path.s[i]))[:, None]
    if path.omega is not None:
        # q(s_i + δ) = exp(δ ω) q(s_i) on the great arc: exact even where the grid is 1e-13 fine
        quats = qk.multiply(qk.from_rotvec(delta[:, None] * path.omega), path.quats[i])
        guess = path.joints[i] + frac * (path.joints[i + 1] - path.joints[i])
        joints, ok = _select(geom, quats, guess)
        if not ok.all():  # pragma: no cover - the grid was admissible around every sample
            raise PlanError("internal: a sample of an admissible path has no admissible IK")
    else:
        if piece.joints_at is not None:
            joints = piece.joints_at(i, delta)
        else:  # a straight joint-space line: linear on its grid
            joints = path.joints[i] + frac * (path.joints[i + 1] - path.joints[i])
        quats = fk_array(geom, joints)
    dq = path.dq[i] + frac * (path.dq[i + 1] - path.dq[i])
    vel = dq * sd[:, None]
    if piece.interval_waypoint is None:
        wp = np.full(n, piece.waypoint, dtype=np.int64)
    else:
        wp = piece.interval_waypoint[i]
    return quats, joints, vel, wp


# --- the planner -----------------------------------------------------------------------------


def plan(
    geom: GimbalGeometry,
    start_joints: Any,
    waypoints: Sequence[Waypoint | Quaternion],
    rate_hz: float = 100.0,
    max_camera_speed: float | None = None,
    smooth: bool = False,
) -> Trajectory:
    """Plan a timed move from the present joints through the waypoints.

    Parameters
    ----------
    geom : the gimbal.
    start_joints : (3,) present joint angles, rad (inside the joint ranges).
    waypoints : :class:`Waypoint` or bare :class:`Quaternion` objects, in order.
    rate_hz : control rate, Hz (> 0): the trajectory's sample rate.
    max_camera_speed : cap on the camera's angular speed, rad/s, or None.
    smooth : one C2 path through the waypoints without stopping (see :mod:`gimbalctl.smooth`).

    Returns
    -------
    Trajectory, already verified by :meth:`Trajectory.check`.

    Raises
    ------
    PlanError / LimitError naming the waypoint, the joint and the numbers.
    """
    if not isinstance(geom, GimbalGeometry):
        raise PlanError(f"geom: expected a GimbalGeometry, got {geom!r}")
    rate = _positive(rate_hz, "rate_hz (Hz)")
    cap = _positive(max_camera_speed, "max_camera_speed (rad/s)", allow_none=True)
    start = _start(geom, start_joints)
    wps = _waypoints(waypoints)
    if not isinstance(smooth, bool):
        raise PlanError(f"smooth: expected True or False, got {smooth!r}")

    scale = LIMIT_SCALE
    failure: LimitError | None = None
    for _attempt in range(6):
        if smooth:
            from gimbalctl.smooth import smooth_pieces

            pieces = smooth_pieces(geom, start, wps, cap, scale)
        else:
            pieces = _stop_pieces(geom, start, wps, cap, scale)
        traj = _sample(geom, pieces, rate, cap)
        try:
            traj.check()
        except LimitError as exc:
            # overshoots between grid points (a few tenths of a percent; up to tens of percent
            # on arcs that hug gimbal lock, where dq/ds is known less well) are re-planned with
            # the limits scaled down; anything larger is a bug, reported as such
            ratio = _worst_ratio(traj)
            if not 1.0 < ratio < 2.0 or any(p.min_jerk for p in pieces):
                raise _check_failure(traj, exc) from exc
            scale = scale / ratio * 0.999
            failure = exc
            continue
        return traj
    assert failure is not None
    raise _check_failure(traj, failure)


def _check_failure(traj: Trajectory, exc: LimitError) -> PlanError:
    """The error for a planned trajectory that fails its own check (refused, never returned)."""
    g = traj.geometry
    mid = traj.joints[:, 1]
    dist = np.abs(np.sin(mid) if g.proper else np.cos(mid))
    if float(dist.min()) < 1e-6:
        return PlanError(
            f"waypoint {exc.waypoint}: the move runs within "
            f"{math.degrees(float(dist.min())):.2g} deg of gimbal lock, along it, where the "
            f"joint path cannot be timed reliably ({exc}); add a waypoint away from the lock"
        )
    return PlanError(f"internal: the planned trajectory fails its check: {exc}")


def _stop_pieces(
    geom: GimbalGeometry, start: FloatArray, wps: list[Waypoint], cap: float | None, scale: float
) -> list[_Piece]:
    pieces: list[_Piece] = []
    q_prev = fk_array(geom, start)
    j_prev = start
    for i, wp in enumerate(wps):
        q_next = wp.orientation.as_xyzw()
        try:
            paths = _slerp_paths(geom, q_prev, q_next, j_prev)
        except LimitError as exc:
            raise _at_waypoint(exc, i) from None
        except PlanError as exc:
            raise PlanError(f"waypoint {i}: {exc}") from None
        if not paths:
            # already there: the joints stay (IK nearest the present joints is the present joints)
            if wp.duration is not None:
                pieces.append(_Piece(i, float(wp.duration), hold_joints=j_prev))
        elif len(paths) > 1 and wp.duration is not None:
            raise PlanError(
                f"waypoint {i}: the move touches gimbal lock, where the aligned joints must turn "
                "in place (the camera stops there); a fixed duration cannot be kept through "
                "that stop: give a speed instead, or a waypoint beside the lock"
            )
        else:
            for path in paths:
                pieces.append(_time_path(geom, path, i, wp, _cap(cap, wp.speed), scale))
            j_prev = paths[-1].joints[-1]
        if wp.hold > 0:
            pieces.append(_Piece(i, wp.hold, hold_joints=j_prev))
        q_prev = q_next
    if not pieces:  # every waypoint is the present orientation: a one-sample trajectory
        pieces.append(_Piece(len(wps) - 1, 0.0, hold_joints=j_prev))
    return pieces


def _sample(
    geom: GimbalGeometry, pieces: list[_Piece], rate: float, cap: float | None
) -> Trajectory:
    total = sum(p.duration for p in pieces)
    periods = max(0, math.ceil(total * rate - 1e-9))
    n = periods + 1
    t = np.arange(n) / rate
    stretch = (periods / rate) / total if total > 0 else 1.0
    t_plan = t / stretch if total > 0 else t
    quats = np.empty((n, 4))
    joints = np.empty((n, 3))
    vel = np.zeros((n, 3))
    wp_index = np.zeros(n, dtype=np.int64)
    t0 = 0.0
    filled = np.zeros(n, dtype=bool)
    for k, piece in enumerate(pieces):
        t1 = t0 + piece.duration
        last = k == len(pieces) - 1
        mask = (t_plan >= t0) & ((t_plan < t1) | last) & ~filled
        if mask.any():
            tau = np.minimum(t_plan[mask] - t0, piece.duration)
            q, j, v, w = _eval_piece(geom, piece, tau)
            quats[mask], joints[mask], vel[mask], wp_index[mask] = q, j, v / stretch, w
            filled |= mask
        t0 = t1
    if not pieces:
        raise PlanError("internal: no pieces")  # pragma: no cover
    if not filled.all():  # pragma: no cover
        raise PlanError("internal: unsampled times")
    vel[-1] = 0.0
    return Trajectory(geom, t, quats, joints, vel, wp_index, cap)


def _worst_ratio(traj: Trajectory) -> float:
    """Largest finite-difference speed or acceleration as a fraction of its limit."""
    g = traj.geometry
    if len(traj) < 3:
        return 1.0
    dt = np.diff(traj.t)
    v = np.diff(traj.joints, axis=0) / dt[:, None]
    a = 2.0 * np.diff(v, axis=0) / (dt[1:] + dt[:-1])[:, None]
    ratios = [
        float((np.abs(v) / g.max_speeds).max()),
        float((np.abs(a) / g.max_accels).max()),
        float((np.abs(traj.velocities) / g.max_speeds).max()),
    ]
    if traj.max_camera_speed is not None:
        w = qk.angle_between(traj.quaternions[:-1], traj.quaternions[1:]) / dt
        ratios.append(float(w.max()) / traj.max_camera_speed)
    return max(ratios)
