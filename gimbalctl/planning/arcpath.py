"""A great-arc move followed in joint space, on a grid fine enough to time it.

:func:`slerp_paths` turns the shortest-arc slerp q0 -> q1 (or the long arc of the same great
circle) from the present joints into one or more :class:`GridPath` pieces that :mod:`.timing`
can time and the planner can sample; :func:`joint_line` is a straight joint-space move.

Each arc is sampled on a grid in its parameter s, refined until no joint moves more than
:data:`MAX_JOINT_STEP` between neighbours and no dq/ds changes by more than 10 % (near gimbal
lock the grid gets as fine as 1e-13), and followed by continuous IK
(:func:`gimbalctl.planning.kinematics.ik_path`). dq/ds and d²q/ds² come from the IK Jacobian
(:func:`.jacobian.path_derivatives`), and from central differences within 1e-6 rad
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

Owns :class:`GridPath` and :func:`slerp_paths`. Imports the rotation kernels and the planning
modules below it (geometry, limits, kinematics, jacobian); must not import the timing, piece,
smooth or planner modules (they import this one) nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gimbalctl.errors import LimitError, PlanError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import (
    axes,
    lock_distance,
    path_derivatives,
    path_first,
    path_second,
)
from gimbalctl.planning.kinematics import (
    Branches,
    euler_branches,
    fk_array,
    ik_at_lock,
    ik_path,
)
from gimbalctl.planning.limits import outside_range
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import BoolArray, FloatArray, IntArray

__all__ = ["MAX_JOINT_STEP", "GridPath", "joint_line", "slerp_paths"]

#: Largest joint change (rad) between neighbouring points of the path grid.
MAX_JOINT_STEP = math.radians(0.5)
#: Initial grid step of a path, rad of camera rotation.
_INITIAL_STEP = math.radians(0.25)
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


@dataclass
class GridPath:
    """A path on a grid: s (M,) (any increasing range), quaternions (M, 4), joints and their
    s-derivatives (M, 3), camera rate dθ/ds (M,); ``omega`` (3,) for an arc (the sample at
    s_i + δ is exp(δω) quats[i]), None for a straight joint-space line or a spline."""

    s: FloatArray
    quats: FloatArray
    joints: FloatArray
    dq: FloatArray
    ddq: FloatArray
    rate: FloatArray
    omega: FloatArray | None = None  # slerp: world angular velocity per unit s (rad)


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
    return _near_lock_differences(geom, s, joints, dq, ddq, regular, cuts, second)[:2]


def _near_lock_differences(
    geom: GimbalGeometry,
    s: FloatArray,
    joints: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    regular: BoolArray,
    cuts: list[int] | None,
    second: bool,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The Jacobian's dq/ds (and d²q/ds²) with the rows at and near gimbal lock replaced by
    central differences; also the mask of those rows."""
    lock_dist = lock_distance(geom, joints)
    near = ~regular | (lock_dist < _FD_NEAR_LOCK)
    if near.any():
        fd1 = _piecewise_gradient(s, joints, cuts or [])
        dq[near] = fd1[near]
        if second:
            ddq[near] = _piecewise_gradient(s, dq, cuts or [])[near]
    return dq, ddq, near


@dataclass
class _FirstDerivatives:
    """dq/ds on a refined grid with what :func:`path_second` needs to go on from it: the axes
    and their inverse (M, 3, 3) and the rows near gimbal lock (M,), whose dq/ds are central
    differences."""

    dq: FloatArray
    axes: FloatArray
    inverse: FloatArray
    near: BoolArray


def _first_derivatives(
    geom: GimbalGeometry,
    s: FloatArray,
    joints: FloatArray,
    omega: FloatArray,
    cuts: list[int] | None = None,
) -> _FirstDerivatives:
    """:func:`_grid_derivatives` without d²q/ds², keeping the axes and their inverse for
    :func:`_split_paths`."""
    a, a_inv, dq, regular = path_first(geom, joints, omega)
    dq[~regular] = 0.0
    dq, _, near = _near_lock_differences(geom, s, joints, dq, dq, regular, cuts, False)
    return _FirstDerivatives(dq, a, a_inv, near)


def _is_null_move(geom: GimbalGeometry, a: FloatArray, b: FloatArray) -> bool:
    """True if the straight joint-space line a -> b keeps the camera still (within
    :data:`_NULL_SPAN` rad beyond the distance between its ends): a turn of the aligned outer
    and inner joints at gimbal lock."""
    line = a + np.linspace(0.0, 1.0, 9)[:, None] * (b - a)
    quats = fk_array(geom, line)
    moved = qk.angle_between(quats[:1], quats)
    return bool(moved.max() <= _NULL_SPAN + moved[-1])


def _extend_through_lock(
    geom: GimbalGeometry, s: FloatArray, joints: FloatArray, branches: Branches
) -> FloatArray:
    """Rows exactly at gimbal lock: choose the free split so the joints move smoothly.

    IK at the lock holds the outer joint at the previous row's value; along a path the better
    choice is a smooth one. For each run of locked rows the outer joint is interpolated
    linearly between the rows around the run; a run that ends the path continues the two rows
    before it (or, if there are none, runs linearly to IK's own choice at the last row). The
    inner joint takes the rest. Row 0 (the present joints) is never changed. ``branches``:
    :func:`.kinematics.euler_branches` of the path's orientations.
    """
    ang, _, locked, sigma = branches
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
            sol = ik_at_lock(geom, ang[r], float(sigma[r]), prev)
            if sol is not None:
                out[r] = sol
    return out


def _arc_points(
    q0: FloatArray, q1: FloatArray, omega: FloatArray | None, s: FloatArray
) -> FloatArray:
    """Quaternions (n, 4) at parameters ``s`` (n,) of the arc q0 -> q1: the shortest-arc slerp
    (``omega`` None), or exp(s ω) q0 for the long arc (world angular velocity ω per unit s)."""
    if omega is None:
        return qk.slerp(q0, q1, s)
    return qk.multiply(qk.from_rotvec(s[:, None] * omega), q0)


def _refined_slerp(
    geom: GimbalGeometry,
    q0: FloatArray,
    q1: FloatArray,
    j0: FloatArray,
    angle: float,
    omega: FloatArray,
    long: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, list[int], _FirstDerivatives]:
    """Grid s, quaternions and continuous joints along the slerp q0 -> q1, the grid
    intervals where the joints turn in place at gimbal lock (null moves), and dq/ds on the
    grid.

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
    arc_omega = omega if long else None
    quats = _arc_points(q0, q1, arc_omega, s)
    branches = euler_branches(geom, quats)
    joints = _extend_through_lock(geom, s, ik_path(geom, quats, j0, branches=branches), branches)
    first = _first_derivatives(geom, s, joints, omega)
    dq = first.dq
    null_at: set[float] = set()  # s at the left end of each null-move interval
    for _ in range(200):
        step = np.abs(np.diff(joints, axis=0)).max(axis=1)
        size = np.maximum(np.abs(dq[:-1]).max(axis=1), np.abs(dq[1:]).max(axis=1))
        rel = np.abs(np.diff(dq, axis=0)).max(axis=1) / (size + 1e-12)
        ds = np.diff(s)
        # distance (rad, to first order) of each row from gimbal lock
        lock_dist = lock_distance(geom, joints)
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
        qs = _arc_points(q0, q1, arc_omega, sub)
        qs[is_check] = quats[owner[is_check] + 1]
        first = np.cumsum(run_len) - run_len
        sub_branches = euler_branches(geom, qs)
        js = ik_path(
            geom,
            qs,
            joints[bad[0]],
            {int(f): joints[k] for f, k in zip(first.tolist(), bad.tolist(), strict=True)},
            sub_branches,
        )
        redo = bool(np.abs(js[is_check] - joints[owner[is_check] + 1]).max() > 1e-9)
        keep = ~is_check
        new_s, new_q, new_j = [s, sub[keep]], [quats, qs[keep]], [joints, js[keep]]
        s = np.concatenate(new_s)
        order = np.argsort(s, kind="stable")
        s = s[order]
        quats = np.concatenate(new_q)[order]
        branches = _merged(branches, sub_branches, keep, order)
        if redo:
            joints = ik_path(geom, quats, j0, branches=branches)
            null_at.clear()
        else:
            joints = np.concatenate(new_j)[order]
        joints = _extend_through_lock(geom, s, joints, branches)
        cuts = np.flatnonzero(np.isin(s[:-1], list(null_at))).tolist() if null_at else []
        first = _first_derivatives(geom, s, joints, omega, cuts)
        dq = first.dq
    else:  # pragma: no cover - the loop always ends by size or by _MIN_DS
        raise PlanError("path refinement did not converge")
    nulls = sorted(int(k) for k in np.flatnonzero(np.isin(s[:-1], list(null_at))))
    return s, quats, joints, nulls, first


def _merged(old: Branches, new: Branches, keep: BoolArray, order: IntArray) -> Branches:
    """The branches of a refined grid: the old rows and the new rows ``keep`` of ``new``, in
    the grid's ``order``."""
    principal = np.concatenate([old[0], new[0][keep]])[order]
    other = np.concatenate([old[1], new[1][keep]])[order]
    locked = np.concatenate([old[2], new[2][keep]])[order]
    sigma = np.concatenate([old[3], new[3][keep]])[order]
    return principal, other, locked, sigma


def _jump_error(geom: GimbalGeometry, quats: FloatArray, joints: FloatArray, k: int) -> LimitError:
    """The error for a path whose continuous joint solution breaks between samples k, k+1."""
    onward = ik_path(geom.without_angle_limits(), quats[k + 1 : k + 2], joints[k])[0]
    where = (
        f"at joints {np.degrees(joints[k]).round(3).tolist()} deg (orientation "
        f"xyzw={np.round(quats[k], 6).tolist()})"
    )
    outside = outside_range(geom, onward)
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


def slerp_paths(
    geom: GimbalGeometry, q0: FloatArray, q1: FloatArray, j0: FloatArray, long: bool = False
) -> list[GridPath]:
    """The move along the great arc q0 -> q1 from joints j0: arc pieces, and joint-space null
    moves where the path needs the joints to turn in place at gimbal lock. Empty if q0 = q1.

    ``long``: the other way round the same great circle (the long arc, 2π − θ of camera
    rotation for a shortest arc of θ rad), for when a joint limit blocks the shortest one."""
    angle = float(qk.angle_between(q0, q1))
    if angle < 1e-12:
        return []
    # world angular velocity per unit s, taken from the slerp itself (at a half turn the
    # shortest arc is ambiguous: the axis must be the one the slerp kernel goes round)
    half = qk.slerp(q0, q1, 0.5)
    omega = 2.0 * qk.to_rotvec(qk.multiply(half, qk.conjugate(q0)))
    if long:
        omega = -omega * ((2.0 * math.pi - angle) / angle)
        angle = 2.0 * math.pi - angle
    try:
        s, quats, joints, nulls, first = _refined_slerp(geom, q0, q1, j0, angle, omega, long)
    except LimitError:
        # Past the lock the nearest continuation keeps the outer joint and takes the middle
        # joint beyond ±90 deg; if that runs out of range, follow the principal branch instead
        # (the outer and inner joints swing round at the lock), when the start allows it.
        principal = _principal(geom)
        if principal is None or not principal.lower[1] <= j0[1] <= principal.upper[1]:
            raise
        try:
            s, quats, joints, nulls, first = _refined_slerp(
                principal, q0, q1, j0, angle, omega, long
            )
        except LimitError:
            pass
        else:
            return _split_paths(geom, s, quats, joints, nulls, angle, omega, first)
        raise
    return _split_paths(geom, s, quats, joints, nulls, angle, omega, first)


def _principal(geom: GimbalGeometry) -> GimbalGeometry | None:
    """The geometry with the middle joint limited to its principal range ([−90, 90] deg
    Tait–Bryan, [0, 180] deg proper), or None if that changes nothing or leaves no range."""
    lo, hi = (0.0, math.pi) if geom.proper else (-math.pi / 2, math.pi / 2)
    mid = geom.joints[1]
    new_lo, new_hi = max(mid.lower, lo), min(mid.upper, hi)
    if (new_lo, new_hi) == (mid.lower, mid.upper) or not new_lo < new_hi:
        return None
    joints = list(geom.joints)
    joints[1] = replace(mid, min_angle=new_lo, max_angle=new_hi, continuous=False)
    return GimbalGeometry(geom.sequence, tuple(joints), geom.home)  # type: ignore[arg-type]


def _split_paths(
    geom: GimbalGeometry,
    s: FloatArray,
    quats: FloatArray,
    joints: FloatArray,
    nulls: list[int],
    angle: float,
    omega: FloatArray,
    first: _FirstDerivatives,
) -> list[GridPath]:
    """Cut the refined grid into arc paths and null moves (merged runs of null intervals).

    d²q/ds² of a piece with no row near gimbal lock goes on from the refinement's axes and
    dq/ds (row by row: the same numbers as computing it afresh); a piece with such rows is
    differenced on its own."""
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
            if first.near[sl].any():
                dq, ddq = _grid_derivatives(geom, s[sl], joints[sl], omega)
            else:
                dq = first.dq[sl].copy()
                ddq = path_second(geom, first.axes[sl], first.inverse[sl], dq)
            paths.append(
                GridPath(s[sl], quats[sl], joints[sl], dq, ddq, np.full(a + 1 - lo, angle), omega)
            )
        if b > a:
            paths.append(_joint_line(geom, joints[a], joints[b]))
        lo = b
    return paths


def _joint_line(geom: GimbalGeometry, a: FloatArray, b: FloatArray) -> GridPath:
    """A straight joint-space move a -> b (a null move: the camera stays still)."""
    s = np.linspace(0.0, 1.0, 33)
    joints = a + s[:, None] * (b - a)
    dq = np.broadcast_to(b - a, joints.shape).copy()
    return GridPath(s, fk_array(geom, joints), joints, dq, np.zeros_like(dq), np.zeros_like(s))


def joint_line(geom: GimbalGeometry, a: FloatArray, b: FloatArray) -> GridPath:
    """A straight joint-space move a -> b (3,) rad, s in [0, 1], on a grid with no joint moving
    more than :data:`MAX_JOINT_STEP` between points; the camera turns (off any great arc) at
    the rate |axes · (b − a)| per unit s. Inside the joint ranges whenever a and b are."""
    n = max(4, math.ceil(float(np.abs(b - a).max()) / MAX_JOINT_STEP)) + 1
    s = np.linspace(0.0, 1.0, n)
    joints = a + s[:, None] * (b - a)
    dq = np.broadcast_to(b - a, joints.shape).copy()
    rate = np.linalg.norm(np.einsum("mij,j->mi", axes(geom, joints), b - a), axis=1)
    return GridPath(s, fk_array(geom, joints), joints, dq, np.zeros_like(dq), rate)
