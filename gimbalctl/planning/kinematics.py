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

**Singularity policy.** At gimbal lock (middle angle within :data:`LOCK_TOL` rad of ±90°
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
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.errors import InputError, LimitError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.euler import euler_to_quat, quat_to_euler
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.rotation.validate import fmt, quat_array, stack_array

__all__ = ["LOCK_TOL", "axes", "fk", "ik", "ik_path", "joint_rates", "path_derivatives"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Window (rad) of the middle angle around gimbal lock where the singularity policy applies.
LOCK_TOL = 1e-13
#: Tolerance (rad) on the joint angle limits (rounding of a waypoint placed on a limit).
ANGLE_TOL = 1e-10

_TWO_PI = 2.0 * math.pi
_AXIS = {"x": 0, "y": 1, "z": 2}


# --- forward --------------------------------------------------------------------------------


def fk(geom: GimbalGeometry, joints: ArrayLike) -> Quaternion:
    """Camera orientation of joint angles (3,) or a stack (N, 3), rad."""
    arr = stack_array(joints, "joints", 3, "joint angles (rad)")
    return Quaternion._wrap(euler_to_quat(geom.sequence, arr))


def fk_array(geom: GimbalGeometry, joints: FloatArray) -> FloatArray:
    """Array kernel of :func:`fk`: (..., 3) rad -> (..., 4) xyzw, no validation."""
    return euler_to_quat(geom.sequence, joints)


def axes(geom: GimbalGeometry, joints: FloatArray) -> FloatArray:
    """World-frame unit axes of the three joints at ``joints`` (..., 3): (..., 3, 3), column j
    is joint j's axis, so the camera's world angular velocity is ω = axes @ q̇ (rad/s).

    The base joint's axis is fixed; each later axis is the previous rotations applied to its
    basis vector (elementary rotation matrices, built from cos and sin)."""
    j = np.asarray(joints, dtype=np.float64)
    letters = geom.sequence.lower()
    order = (0, 1, 2) if geom.intrinsic else (2, 1, 0)  # base -> camera
    out = np.empty((*j.shape[:-1], 3, 3))
    rot: FloatArray | None = None
    for pos, idx in enumerate(order):
        axis = _AXIS[letters[idx]]
        if rot is None:
            out[..., :, idx] = 0.0
            out[..., axis, idx] = 1.0
        else:
            out[..., :, idx] = rot[..., :, axis]
        if pos < 2:
            step = _elementary(axis, j[..., idx])
            rot = step if rot is None else rot @ step
    return out


def _elementary(axis: int, angle: FloatArray) -> FloatArray:
    """Rotation matrices (..., 3, 3) about basis axis 0, 1 or 2 by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros((*np.shape(angle), 3, 3))
    i, k = (axis + 1) % 3, (axis + 2) % 3
    m[..., axis, axis] = 1.0
    m[..., i, i] = c
    m[..., k, k] = c
    m[..., i, k] = -s
    m[..., k, i] = s
    return m


def path_derivatives(
    geom: GimbalGeometry, joints: FloatArray, omega: FloatArray, second: bool = True
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The IK Jacobian along a path whose world angular velocity per unit s is ``omega``.

    With A(q) the joint axes (:func:`axes`), ω = A q' gives q' = A⁻¹ ω, and differentiating
    (ω constant, as on a slerp) q'' = −A⁻¹ (dA/ds) q', where column i of dA/ds is
    Σ_j (a_j × a_i) q'_j over the joints j between the base and joint i.

    Parameters
    ----------
    joints : (M, 3) rad.
    omega : (3,) rad per unit s, world frame.
    second : also compute d²q/ds² (zeros otherwise).

    Returns
    -------
    (dq/ds, d²q/ds², regular) : (M, 3), (M, 3) and a bool mask (M,) of the rows where A is
    invertible (|det A| > 1e-13); the other rows (at gimbal lock) hold zeros.
    """
    a = axes(geom, joints)
    det = np.linalg.det(a)
    regular = np.abs(det) > 1e-13
    eye = np.broadcast_to(np.eye(3), a.shape)
    a_safe = np.where(regular[:, None, None], a, eye)
    w = np.broadcast_to(np.asarray(omega, dtype=np.float64), joints.shape)
    # linalg.solve of float64 is float64 (the stubs say floating[Any]); asarray returns it as is
    dq = np.asarray(np.linalg.solve(a_safe, w[..., None])[..., 0], dtype=np.float64)
    if not second:
        dq[~regular] = 0.0
        return dq, np.zeros_like(dq), regular
    order = (0, 1, 2) if geom.intrinsic else (2, 1, 0)
    da = np.zeros_like(a)
    for pos, i in enumerate(order):
        for j in order[:pos]:
            da[:, :, i] += np.cross(a[:, :, j], a[:, :, i]) * dq[:, j : j + 1]
    rhs = -np.einsum("mij,mj->mi", da, dq)
    ddq = np.asarray(np.linalg.solve(a_safe, rhs[..., None])[..., 0], dtype=np.float64)
    dq[~regular] = 0.0
    ddq[~regular] = 0.0
    return dq, ddq, regular


def joint_rates(geom: GimbalGeometry, joints: FloatArray, omega: FloatArray) -> FloatArray:
    """The IK Jacobian applied to a world angular velocity: q̇ = axes(q)⁻¹ ω (rad/s).

    Parameters
    ----------
    joints : (..., 3) rad, away from gimbal lock (the matrix is singular there).
    omega : (..., 3) camera angular velocity in the world frame, rad/s.
    """
    rates = np.linalg.solve(axes(geom, joints), np.asarray(omega)[..., None])[..., 0]
    return np.asarray(rates, dtype=np.float64)  # no copy: solve's stubs say floating[Any]


# --- inverse --------------------------------------------------------------------------------


@lru_cache(maxsize=32)
def _lock_constants(seq: str) -> tuple[float, float, float, float]:
    """(lower lock m, upper lock m, σ at lower, σ at upper).

    σ is such that R(a0 + δ, m, a2 − σδ) = R(a0, m, a2) at the lock m.
    """
    proper = seq[0].lower() == seq[2].lower()
    lo, hi = (0.0, math.pi) if proper else (-math.pi / 2, math.pi / 2)
    sig = []
    for m in (lo, hi):
        base = euler_to_quat(seq, np.array([0.2, m, 0.5]))
        moved = euler_to_quat(seq, np.array([0.5, m, 0.2]))  # δ = 0.3, σ = +1
        sig.append(1.0 if float(qk.angle_between(base, moved)) < 1e-9 else -1.0)
    return lo, hi, sig[0], sig[1]


def _decompose(
    geom: GimbalGeometry, q: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
    """Principal angles (N, 3), second branch (N, 3), lock mask (N,), σ per row (N,)."""
    seq = geom.sequence
    ang, locked = quat_to_euler(q, seq, lock_tol=LOCK_TOL)
    lo, hi, s_lo, s_hi = _lock_constants(seq)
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
    with np.errstate(invalid="ignore"):
        kmin = np.ceil((lower - ANGLE_TOL - value) / _TWO_PI)
        kmax = np.floor((upper + ANGLE_TOL - value) / _TWO_PI)
    ok = kmin <= kmax
    k = np.clip(k0, kmin, kmax)
    k = np.where(np.isfinite(k), k, k0)
    return value + _TWO_PI * k, ok


def _select(geom: GimbalGeometry, q: FloatArray, prev: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Vectorised IK: rows (N, 4), prev (N, 3) -> joints (N, 3), admissible mask (N,)."""
    lower, upper = geom.lower, geom.upper
    weight = 1.0 / geom.max_speeds**2
    ang, other, locked, sigma = _decompose(geom, q)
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
            sol = _locked_one(geom, ang[r], float(sigma[r]), prev[r])
            if sol is None:
                admissible[r] = False
            else:
                best[r] = sol
                admissible[r] = True
    return best, admissible


def _locked_one(
    geom: GimbalGeometry, ang: FloatArray, sigma: float, prev: FloatArray
) -> FloatArray | None:
    """The singularity policy for one row at gimbal lock (see the module docstring)."""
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
    lo_n, hi_n = float(lower[n]), float(upper[n])
    best: tuple[float, float] | None = None
    for k in range(-3, 4):
        # inner = inner_of(outer) + 2πk in [lo_n, hi_n]; inner_of is ±outer + const
        a = inner_of(0.0) + _TWO_PI * k
        slope = inner_of(1.0) - inner_of(0.0)  # ±1
        ends = sorted(((lo_n - a) / slope, (hi_n - a) / slope))
        lo_o, hi_o = max(ends[0], float(lower[o])), min(ends[1], float(upper[o]))
        if lo_o > hi_o:
            continue
        outer = min(max(float(prev[o]), lo_o), hi_o)
        if best is None or abs(outer - prev[o]) < abs(best[0] - prev[o]):
            best = (outer, a + slope * outer)
    if best is None:
        return None
    out[o], out[n] = best
    return out


def _limit_error(
    geom: GimbalGeometry, q: FloatArray, prev: FloatArray, where: str = ""
) -> LimitError:
    """A LimitError naming the joint that blocks the nearest unconstrained solution."""
    free = GimbalGeometry.from_values(
        geom.sequence,
        max_speeds=geom.max_speeds.tolist(),
        max_accels=geom.max_accels.tolist(),
        continuous=(True, True, True),
        names=geom.names,
    )
    sol, _ = _select(free, q[None, :], prev[None, :])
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
    q2 = q.reshape(-1, 4)
    prev = stack_array(previous_joints, "previous_joints", 3, "joint angles (rad)")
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
    sol, ok = _select(geom, q2, prev2)
    if not ok.all():
        r = int(np.flatnonzero(~ok)[0])
        where = "" if single else f"quaternion {r}: "
        raise _limit_error(geom, q2[r], prev2[r], where)
    return sol[0] if single else sol


def ik_path(
    geom: GimbalGeometry,
    quaternions: FloatArray,
    start: FloatArray,
    restarts: dict[int, FloatArray] | None = None,
) -> FloatArray:
    """IK along a sequence (N, 4) xyzw, each row nearest the row before (row 0 nearest
    ``start`` (3,) rad). ``restarts`` maps a row index to the joints (3,) that row continues
    from instead (several runs solved in one call). Array kernel: no validation. Raises
    LimitError naming the orientation.

    Vectorised: each run follows the branch chosen at its first row, unwrapped; every row is
    then verified to be what the row-by-row rule would choose (admissible, not at the lock,
    nearer than the other branch). From the first row that is not, the run is solved row by
    row (:func:`_ik_loop`), so the result is exactly the sequential rule's.
    """
    q = np.asarray(quaternions, dtype=np.float64)
    n = q.shape[0]
    ang, other, locked, sigma = _decompose(geom, q)
    starts = {0: np.asarray(start, dtype=np.float64)}
    if restarts:
        starts.update({int(r): np.asarray(p, dtype=np.float64) for r, p in restarts.items()})
    firsts = np.array(sorted(starts))
    prev0 = np.stack([starts[int(f)] for f in firsts])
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
    inside = ((track >= lower - ANGLE_TOL) & (track <= upper + ANGLE_TOL)).all(axis=1)
    good = inside & ~locked & (stay < switch)
    good[firsts] = np.isfinite(np.minimum(cost_a, cost_b)) & ~locked[firsts]
    if good.all():
        return track
    out = track
    ends = np.append(firsts[1:], n)
    for f, e in zip(firsts.tolist(), ends.tolist(), strict=True):
        bad = np.flatnonzero(~good[f:e])
        if bad.size == 0:
            continue
        r = f + int(bad[0])
        p = prev0[np.searchsorted(firsts, f)] if r == f else out[r - 1]
        out[r:e] = _ik_loop(geom, q[r:e], ang[r:e], other[r:e], locked[r:e], sigma[r:e], p)
    return out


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
            sol = _locked_one(geom, ang[r], float(sigma[r]), np.array(prev))
            if sol is None:
                raise _limit_error(geom, q[r], np.array(prev), "along the path: ")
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
            raise _limit_error(geom, q[r], np.array(prev), "along the path: ")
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
