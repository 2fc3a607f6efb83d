"""Forward and inverse kinematics of the gimbal: joint angles <-> camera quaternion.

Forward: the joint angles are the Euler angles of :attr:`GimbalGeometry.sequence`, so
``fk(geom, q) = Quaternion.from_euler(geom.sequence, q)``.

Inverse kinematics (IK) is a choice among solutions. Away from gimbal lock every orientation has
two Euler branches, (a0, m, a2) and (a0 + π, m', a2 + π) with m' = π − m (Tait–Bryan, e.g.
``"ZYX"``) or m' = −m (proper Euler, e.g. ``"ZXZ"``), and each joint may add 2πk turns. A joint
value is admissible inside its [min, max] (any value for a continuous joint). :func:`ik` returns
the admissible solution nearest ``previous_joints`` in the speed-weighted distance
Σ ((qⱼ − prevⱼ) / max_speedⱼ)², i.e. the one the servos reach soonest; for each branch the best
turn of every joint is found in closed form (the nearest admissible 2πk, no search).

**Singularity policy.** At gimbal lock (middle angle within :data:`IK_LOCK_TOL` rad of ±90°
Tait–Bryan, 0 or 180° proper) the first and third axes line up and only one combination
C = a2 + σ·a0 (σ = ±1, fixed by the sequence and the lock) is defined. There the base-side
(outer) joint **holds its previous value** and the camera-side (inner) joint takes the rest,
a_inner = C − σ·a_outer (nearest admissible turn). If that leaves the inner joint's range, the
outer joint moves by the least amount that brings it back. The window is so narrow (1e-13 rad)
that this choice moves the camera by < 1e-12 rad; outside it the exact solution is used, which is
accurate to ~1e-15 rad even 1e-9 rad from the lock (the Euler kernel never forces an angle to
zero). No NaN is produced anywhere. Near (not at) the lock the exact solution itself moves fast
(the yaw and roll rates grow as 1/cos(pitch)); the planner slows the path down there, and
:func:`ik_path` follows it continuously.

When no admissible solution exists, :class:`~gimbalctl.errors.LimitError` names the joint, the
angle it would need and the orientation.

Units: radians. Arrays: quaternions (..., 4) xyzw, joints (..., 3) in sequence order.

:func:`ik_one` is :func:`ik` for one orientation in Python floats (the live loop validates
each target with it): the same numbers, bit for bit, at a fraction of the array set-up;
:func:`ik` itself takes that path for one orientation. The float path
(:func:`ik_one_or_none`, the singularity policy included) and :data:`IK_LOCK_TOL` live in
:mod:`.floatik` and are re-exported here.

Owns FK (:func:`fk`), IK (:func:`ik`, :func:`ik_one`, :func:`ik_path` and their kernels
:func:`ik_nearest`, :func:`euler_branches`, :func:`ik_at_lock`, :func:`no_solution_error`,
:func:`refusals_unread`); the joint axes and the IK Jacobian are :mod:`.jacobian`'s. Imports
the rotation maths, :mod:`.geometry`, :mod:`.limits` and :mod:`.floatik`; must not import the
path, timing or planner modules (they import this one) nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.errors import InputError, LimitError
from gimbalctl.planning.floatik import (
    IK_LOCK_TOL,
    ik_one_or_none,
    lock_constants,
    split_moving_outer,
)
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.limits import ANGLE_TOL, outside_range
from gimbalctl.rotation.arrays import BoolArray, FloatArray, IntArray
from gimbalctl.rotation.euler import euler_to_quat, quat_to_euler
from gimbalctl.rotation.quaternion import Quaternion, wrap_trusted
from gimbalctl.rotation.validate import fmt, quat_array, stack_array

__all__ = [
    "IK_LOCK_TOL",
    "euler_branches",
    "fk",
    "fk_array",
    "ik",
    "ik_at_lock",
    "ik_nearest",
    "ik_one",
    "ik_one_or_none",
    "ik_path",
    "no_solution_error",
    "refusals_unread",
]

_TWO_PI = 2.0 * math.pi

#: :func:`euler_branches` of a stack of orientations: (principal, other, locked, sigma).
Branches = tuple[FloatArray, FloatArray, BoolArray, FloatArray]

#: False inside :func:`refusals_unread`: :func:`no_solution_error` skips its details.
_REFUSAL_DETAIL: ContextVar[bool] = ContextVar("refusal_detail", default=True)


@contextmanager
def refusals_unread() -> Iterator[None]:
    """Within it, a refused orientation's LimitError carries a short message: for callers that
    only need to know that a path is blocked (the path choice's discarded options), since the
    full message costs an IK without angle limits and array formatting."""
    token = _REFUSAL_DETAIL.set(False)
    try:
        yield
    finally:
        _REFUSAL_DETAIL.reset(token)


# --- forward --------------------------------------------------------------------------------


def fk(geom: GimbalGeometry, joints: ArrayLike) -> Quaternion:
    """Camera orientation of joint angles (3,) or a stack (N, 3), rad."""
    arr = stack_array(joints, "joints", 3, "joint angles (rad)")
    return wrap_trusted(euler_to_quat(geom.sequence, arr))


def fk_array(geom: GimbalGeometry, joints: FloatArray) -> FloatArray:
    """Array kernel of :func:`fk`: (..., 3) rad -> (..., 4) xyzw, no validation."""
    return euler_to_quat(geom.sequence, joints)


# --- inverse --------------------------------------------------------------------------------


def euler_branches(geom: GimbalGeometry, q: FloatArray) -> Branches:
    """The two Euler branches of orientations (N, 4) xyzw, as joint angles of ``geom``.

    Returns
    -------
    (principal, other, locked, sigma) : the principal angles (N, 3) rad, the second branch
    (N, 3) rad (see the module docstring), the mask (N,) of rows within :data:`IK_LOCK_TOL`
    of gimbal lock, and σ (N,) of each row's lock (C = a2 + σ·a0 is what is defined there).
    """
    seq = geom.sequence
    ang, locked = quat_to_euler(q, seq, lock_tol=IK_LOCK_TOL)
    lo, hi, s_lo, s_hi = lock_constants(seq)
    other = ang.copy()
    other[..., 0] += math.pi
    other[..., 2] += math.pi
    other[..., 1] = -ang[..., 1] if geom.proper else math.pi - ang[..., 1]
    mid = 0.5 * (lo + hi)
    sigma = np.where(ang[..., 1] < mid, s_lo, s_hi)
    return ang, other, locked, sigma


def _nearest_turn(
    value: FloatArray, prev: FloatArray, lower: FloatArray, upper: FloatArray
) -> tuple[FloatArray, BoolArray]:
    """value + 2πk nearest ``prev`` with lower <= value + 2πk <= upper; (best, admissible)."""
    k0 = np.round((prev - value) / _TWO_PI)
    kmin, kmax = _turns_inside(value, lower, upper)
    ok = kmin <= kmax
    k = np.clip(k0, kmin, kmax)
    k = np.where(np.isfinite(k), k, k0)
    return value + _TWO_PI * k, ok


def _turns_inside(
    value: FloatArray, lower: FloatArray, upper: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The least and the greatest k with lower <= value + 2πk <= upper (within ANGLE_TOL),
    elementwise; none where kmin > kmax (±inf for a continuous joint)."""
    with np.errstate(invalid="ignore"):
        kmin = np.ceil((lower - ANGLE_TOL - value) / _TWO_PI)
        kmax = np.floor((upper + ANGLE_TOL - value) / _TWO_PI)
    return kmin, kmax


def _in_some_turn(geom: GimbalGeometry, angles: FloatArray) -> BoolArray:
    """Mask (N,) of the rows (N, 3) rad whose every joint, in some whole turn, is inside its
    range: :func:`_nearest_turn`'s admissibility, which does not depend on the previous
    joints."""
    kmin, kmax = _turns_inside(angles, geom.lower, geom.upper)
    return np.all(kmin <= kmax, axis=1)


def ik_nearest(
    geom: GimbalGeometry, q: FloatArray, prev: FloatArray
) -> tuple[FloatArray, BoolArray]:
    """Vectorised IK kernel (no validation, no raise): for every orientation row (N, 4) xyzw
    the admissible joints (N, 3) rad nearest ``prev`` (N, 3) rad, and the mask (N,) of the rows
    that have one (the other rows hold garbage). :func:`ik` is the checked form."""
    lower, upper = geom.lower, geom.upper
    weight = 1.0 / geom.max_speeds**2
    ang, other, locked, sigma = euler_branches(geom, q)
    best = np.empty_like(ang)
    cost = np.full(ang.shape[0], np.inf)
    for branch in (ang, other):
        cand, ok = _nearest_turn(branch, prev, lower, upper)
        c = np.where(ok.all(axis=1), (((cand - prev) ** 2) * weight).sum(axis=1), np.inf)
        better = c < cost
        best[better] = cand[better]
        cost = np.minimum(cost, c)
    admissible = np.isfinite(cost)
    if locked.any():
        rows = np.flatnonzero(locked)
        for r in rows:
            sol = ik_at_lock(geom, ang[r], float(sigma[r]), prev[r])
            if sol is None:
                admissible[r] = False
            else:
                best[r] = sol
                admissible[r] = True
    return best, admissible


def ik_at_lock(
    geom: GimbalGeometry, ang: FloatArray, sigma: float, prev: FloatArray
) -> FloatArray | None:
    """The singularity policy for one orientation at gimbal lock (see the module docstring).

    Parameters
    ----------
    ang : (3,) its principal angles, rad (from :func:`euler_branches`).
    sigma : its σ (from :func:`euler_branches`).
    prev : (3,) the previous joints, rad.

    Returns
    -------
    (3,) the joints, rad, or None when no split of the aligned joints is admissible.
    """
    lower, upper = geom.lower, geom.upper
    o, n = geom.outer, geom.inner
    combo = float(ang[2] + sigma * ang[0])  # the only defined combination
    out = np.empty(3)
    mid, ok = _nearest_turn(np.array([ang[1]]), prev[1:2], lower[1:2], upper[1:2])
    if not ok[0]:
        return None
    out[1] = mid[0]

    def inner_of(outer: float) -> float:
        # a2 = C − σ a0, or a0 = σ (C − a2)
        return combo - sigma * outer if o == 0 else sigma * (combo - outer)

    # hold the outer joint (inside its range)
    held = min(max(float(prev[o]), float(lower[o])), float(upper[o]))
    inner, ok = _nearest_turn(
        np.array([inner_of(held)]), prev[n : n + 1], lower[n : n + 1], upper[n : n + 1]
    )
    if ok[0]:
        out[o], out[n] = held, inner[0]
        return out
    # the inner joint cannot take it all: move the outer joint as little as possible
    best = split_moving_outer(
        inner_of,
        float(prev[o]),
        (float(lower[o]), float(upper[o])),
        (float(lower[n]), float(upper[n])),
    )
    if best is None:
        return None
    out[o], out[n] = best
    return out


def no_solution_error(
    geom: GimbalGeometry, q: FloatArray, prev: FloatArray, where: str = ""
) -> LimitError:
    """The LimitError for an orientation (4,) xyzw with no admissible joints near ``prev`` (3,)
    rad: it names the joint that blocks the nearest solution without angle limits, the angle
    it would need and the orientation; ``where`` prefixes the message (e.g. ``"quaternion 2: "``).
    Inside :func:`refusals_unread` the message is a short one (nobody reads it).
    """
    if not _REFUSAL_DETAIL.get():
        return LimitError(f"{where}no admissible joint solution (details not kept)")
    sol, _ = ik_nearest(geom.without_angle_limits(), q[None, :], prev[None, :])
    sol = sol[0]
    joint = None
    detail = ""
    for j, spec in enumerate(geom.joints):
        _value, _ok = _nearest_turn(
            sol[j : j + 1], sol[j : j + 1], geom.lower[j : j + 1], geom.upper[j : j + 1]
        )
        if not _ok[0]:
            joint = spec.name
            detail = (
                f"it would need {math.degrees(sol[j]):.3f} deg (any turn), outside "
                f"[{math.degrees(spec.min_angle):.3f}, {math.degrees(spec.max_angle):.3f}] deg"
            )
            break
    if joint is None:  # every joint fits alone, but no branch fits them all at once
        j = int(np.argmax(np.maximum(geom.lower - sol, sol - geom.upper)))
        joint = geom.joints[j].name
        detail = (
            f"no branch keeps all three joints in range (nearest needs "
            f"{np.degrees(sol).round(3).tolist()} deg)"
        )
    ypr = np.degrees(quat_to_euler(q, geom.sequence)).round(3).tolist()
    return LimitError(
        f"{where}no admissible joint solution for orientation xyzw={fmt(q)} "
        f"({geom.sequence} {ypr} deg): {detail}",
        joint=joint,
    )


def ik(
    geom: GimbalGeometry, quaternion: Quaternion | ArrayLike, previous_joints: ArrayLike
) -> FloatArray:
    """Joint angles (rad) for a camera orientation, nearest the previous joints.

    Parameters
    ----------
    quaternion : a :class:`Quaternion` (one or a stack) or xyzw components (4,) / (N, 4).
    previous_joints : (3,) or (N, 3) rad: the reference joints (one per row for a stack).

    Returns
    -------
    (3,) or (N, 3) joint angles, rad. Each row is solved on its own; use :func:`ik_path` for a
    sequence where each row continues from the one before.

    Raises
    ------
    LimitError naming the joint and the orientation when no admissible solution exists.
    """
    q = _quat_rows(quaternion)
    single = q.ndim == 1
    prev = stack_array(previous_joints, "previous_joints", 3, "joint angles (rad)")
    if single and prev.ndim == 1:
        # one orientation: in floats, no array set-up (the live API and MAVLink call this per
        # setpoint); the same numbers as the array kernel, which raises the refusals
        fast = ik_one_or_none(geom, q.tolist(), prev.tolist())
        if fast is not None:
            return np.array(fast)
    q2 = q.reshape(-1, 4)
    prev2 = (
        np.broadcast_to(prev.reshape(-1, 3), (q2.shape[0], 3))
        if prev.ndim == 1 or prev.shape[0] == q2.shape[0]
        else None
    )
    if prev2 is None:
        raise InputError(
            f"previous_joints: expected (3,) or ({q2.shape[0]}, 3), got shape {prev.shape}"
        )
    prev2 = np.ascontiguousarray(prev2, dtype=np.float64)
    return _ik_rows(geom, q2, prev2, single)


def _ik_rows(geom: GimbalGeometry, q2: FloatArray, prev2: FloatArray, single: bool) -> FloatArray:
    """:func:`ik` on rows (N, 4), (N, 3): the solutions, or LimitError for the first row
    without one."""
    sol, ok = ik_nearest(geom, q2, prev2)
    if not ok.all():
        r = int(np.flatnonzero(~ok)[0])
        where = "" if single else f"quaternion {r}: "
        raise no_solution_error(geom, q2[r], prev2[r], where)
    return sol[0] if single else sol


def _ik_as_is(geom: GimbalGeometry, xyzw: Sequence[float], prev: Sequence[float]) -> list[float]:
    # through the array kernel with the components as given (a raw array would be
    # renormalised by ik)
    q = np.array(xyzw, dtype=np.float64)
    p = np.array(prev, dtype=np.float64)
    joints: list[float] = _ik_rows(geom, q[None, :], p[None, :], True).tolist()
    return joints


def ik_one(geom: GimbalGeometry, xyzw: Sequence[float], prev: Sequence[float]) -> list[float]:
    """:func:`ik` of one unit quaternion ``xyzw`` (x, y, z, w) nearest the joints ``prev``
    (3 floats, rad): joint angles (3 floats, rad), the same numbers as :func:`ik`, gimbal lock
    included. Without an admissible solution it hands over to the array kernel (which raises
    LimitError there). No validation: ``xyzw`` must be a unit quaternion, ``prev`` finite."""
    best = ik_one_or_none(geom, xyzw, prev)
    if best is None:
        return _ik_as_is(geom, xyzw, prev)
    return best


def ik_path(
    geom: GimbalGeometry,
    quaternions: FloatArray,
    start: FloatArray,
    restarts: dict[int, FloatArray] | None = None,
    branches: Branches | None = None,
) -> FloatArray:
    """IK along a sequence (N, 4) xyzw, each row nearest the row before (row 0 nearest
    ``start`` (3,) rad). ``restarts`` maps a row index to the joints (3,) that row continues
    from instead (several runs solved in one call); ``branches``: :func:`euler_branches` of
    the rows, when the caller has them. Array kernel: no validation. Raises LimitError naming
    the orientation.

    Vectorised: each run follows the branch chosen at its first row, unwrapped; every row is
    then verified to be what the row-by-row rule would choose (admissible, not at the lock,
    nearer than the other branch). The first row that is not is solved by that rule
    (:func:`_ik_loop`) and the run goes on vectorised from it; where such rows come close
    together (a path along the lock) the rest of the run is solved row by row. The result is
    exactly the sequential rule's.
    """
    q = np.asarray(quaternions, dtype=np.float64)
    n = q.shape[0]
    ang, other, locked, sigma = euler_branches(geom, q) if branches is None else branches
    if not _REFUSAL_DETAIL.get():
        # nobody reads the refusal: a row that neither branch reaches from any joints (not at
        # the lock, where the split of the aligned joints decides) refuses the path at once,
        # as the row rule would on reaching it, with the same short message
        hopeless = ~locked & ~(_in_some_turn(geom, ang) | _in_some_turn(geom, other))
        if hopeless.any():
            r = int(np.argmax(hopeless))
            raise no_solution_error(geom, q[r], np.asarray(start), "along the path: ")
    starts = {0: np.asarray(start, dtype=np.float64)}
    if restarts:
        starts.update({int(r): np.asarray(p, dtype=np.float64) for r, p in restarts.items()})
    firsts = np.array(sorted(starts))
    prev0 = np.stack([starts[int(f)] for f in firsts])
    out, good = _ik_runs(geom, ang, other, locked, firsts, prev0)
    if good.all():
        return out
    ends = np.append(firsts[1:], n)
    for run, (f, e) in enumerate(zip(firsts.tolist(), ends.tolist(), strict=True)):
        bad = np.flatnonzero(~good[f:e])
        r = f + int(bad[0]) if bad.size else e
        while r < e:
            p = prev0[run] if r == f else out[r - 1]
            one = slice(r, r + 1)
            out[one] = _ik_loop(geom, q[one], ang[one], other[one], locked[one], sigma[one], p)
            if r + 1 == e:
                break
            rest = slice(r + 1, e)
            track, ok = _ik_runs(geom, ang[rest], other[rest], locked[rest], _FIRST, out[r][None])
            bad = np.flatnonzero(~ok)
            if bad.size and bad[0] < _LOOP_RUN:  # rows to fix close together: one by one
                out[rest] = _ik_loop(
                    geom, q[rest], ang[rest], other[rest], locked[rest], sigma[rest], out[r]
                )
                break
            out[rest] = track
            r = r + 1 + int(bad[0]) if bad.size else e
    return out


#: The vectorised pass of :func:`ik_path` restarts after a row solved by the row rule only if
#: the next row to fix is at least this many rows on; else the rest goes row by row.
_LOOP_RUN = 32
_FIRST = np.zeros(1, dtype=np.int64)


def _ik_runs(
    geom: GimbalGeometry,
    ang: FloatArray,
    other: FloatArray,
    locked: BoolArray,
    firsts: IntArray,
    prev0: FloatArray,
) -> tuple[FloatArray, BoolArray]:
    """The vectorised pass of :func:`ik_path` over the rows (N, 3) of both branches: runs
    starting at rows ``firsts`` (R,) from joints ``prev0`` (R, 3) rad. Returns the joints
    (N, 3) and the mask (N,) of the rows verified to be the row-by-row rule's (the rows after
    a row that is not are not meaningful)."""
    n = ang.shape[0]
    run = np.searchsorted(firsts, np.arange(n), side="right") - 1
    lower, upper = geom.lower, geom.upper
    weight = 1.0 / geom.max_speeds**2

    # branch and turns at each run's first row, by the full rule
    ca, oka = _nearest_turn(ang[firsts], prev0, lower, upper)
    cb, okb = _nearest_turn(other[firsts], prev0, lower, upper)
    cost_a = np.where(oka.all(axis=1), (((ca - prev0) ** 2) * weight).sum(axis=1), np.inf)
    cost_b = np.where(okb.all(axis=1), (((cb - prev0) ** 2) * weight).sum(axis=1), np.inf)
    use_b_run = cost_b < cost_a
    first_sol = np.where(use_b_run[:, None], cb, ca)
    use_b = use_b_run[run]
    raw = np.where(use_b[:, None], other, ang)
    alt = np.where(use_b[:, None], ang, other)
    step = np.zeros_like(raw)
    step[1:] = raw[1:] - raw[:-1]
    step -= _TWO_PI * np.round(step / _TWO_PI)
    step[firsts] = 0.0
    cum = np.cumsum(step, axis=0)
    track = first_sol[run] + cum - cum[firsts][run]
    track = raw + _TWO_PI * np.round((track - raw) / _TWO_PI)  # exact turns, no drift

    # verify the row-by-row rule
    prev = np.empty_like(track)
    prev[1:] = track[:-1]
    prev[firsts] = prev0
    stay = ((track - prev) ** 2 * weight).sum(axis=1)
    cand, ok = _nearest_turn(alt, prev, lower, upper)
    switch = np.where(ok.all(axis=1), (((cand - prev) ** 2) * weight).sum(axis=1), np.inf)
    inside = ~outside_range(geom, track).any(axis=1)
    good = inside & ~locked & (stay < switch)
    good[firsts] = np.isfinite(np.minimum(cost_a, cost_b)) & ~locked[firsts]
    return track, good


def _ik_loop(
    geom: GimbalGeometry,
    q: FloatArray,
    ang: FloatArray,
    other: FloatArray,
    locked: NDArray[np.bool_],
    sigma: FloatArray,
    start: FloatArray,
) -> FloatArray:
    """The row-by-row rule of :func:`ik_path`: each row nearest the one before."""
    n = q.shape[0]
    lower = geom.lower.tolist()
    upper = geom.upper.tolist()
    w = (1.0 / geom.max_speeds**2).tolist()
    a_l = ang.tolist()
    b_l = other.tolist()
    lock_l = locked.tolist()
    out = np.empty((n, 3))
    prev = [float(v) for v in start]
    tp = _TWO_PI
    tol = ANGLE_TOL
    for r in range(n):
        if lock_l[r]:
            sol = ik_at_lock(geom, ang[r], float(sigma[r]), np.array(prev))
            if sol is None:
                raise no_solution_error(geom, q[r], np.array(prev), "along the path: ")
            prev = sol.tolist()
            out[r] = sol
            continue
        best = None
        best_cost = math.inf
        for branch in (a_l[r], b_l[r]):
            cost = 0.0
            cand = [0.0, 0.0, 0.0]
            for j in range(3):
                v = branch[j]
                p = prev[j]
                k = round((p - v) / tp)
                lo = lower[j]
                hi = upper[j]
                if lo != -math.inf:
                    kmin = math.ceil((lo - tol - v) / tp)
                    kmax = math.floor((hi + tol - v) / tp)
                    if kmin > kmax:
                        cost = math.inf
                        break
                    k = min(max(k, kmin), kmax)
                c = v + tp * k
                cand[j] = c
                cost += (c - p) * (c - p) * w[j]
            if cost < best_cost:
                best_cost = cost
                best = cand
        if best is None:
            raise no_solution_error(geom, q[r], np.array(prev), "along the path: ")
        out[r] = best
        prev = best
    return out


def _quat_rows(value: Quaternion | ArrayLike) -> FloatArray:
    if isinstance(value, Quaternion):
        return np.asarray(value.as_xyzw(), dtype=np.float64)
    arr, nrm = quat_array(value, "quaternion")
    if np.any(np.abs(nrm - 1.0) > 1e-6):
        raise InputError(
            f"quaternion: expected unit norm (xyzw), got norm {fmt(nrm)} for {fmt(arr)}"
        )
    return arr / nrm[..., None]
