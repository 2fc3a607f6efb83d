"""Inverse kinematics of one orientation in Python floats: what :func:`.kinematics.ik` and
:func:`.kinematics.ik_one` run for one orientation (the live API and MAVLink call them per
setpoint), without the array set-up. The same operations as the array kernel
(:func:`.kinematics.ik_nearest` and its singularity policy :func:`.kinematics.ik_at_lock`), so
the same numbers, bit for bit (pinned by tests). Also owns :data:`IK_LOCK_TOL` and the lock
constants both paths share.

Units: radians. Imports the rotation maths, :mod:`.geometry` and :mod:`.limits`; must not
import :mod:`.kinematics` (it imports this module) nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.limits import ANGLE_TOL
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.euler import euler_to_quat, quat_to_euler_lock_one

__all__ = ["IK_LOCK_TOL", "ik_one_or_none", "lock_constants", "turn_one"]

#: Window (rad) of the middle angle around gimbal lock inside which IK applies the singularity
#: policy (the outer joint holds, the inner one takes the rest). Far narrower than the Euler
#: kernel's :data:`gimbalctl.rotation.euler.DEGENERATE_EULER_TOL`: outside it the exact solution
#: is used.
IK_LOCK_TOL = 1e-13

_TWO_PI = 2.0 * math.pi


@lru_cache(maxsize=32)
def lock_constants(seq: str) -> tuple[float, float, float, float]:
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


def turn_one(value: float, prev: float, lower: float, upper: float) -> float | None:
    """:func:`.kinematics._nearest_turn` of one angle (rad) in floats; None when no turn is
    admissible."""
    k0 = float(round((prev - value) / _TWO_PI))  # half to even, as np.round
    low = (lower - ANGLE_TOL - value) / _TWO_PI
    high = (upper + ANGLE_TOL - value) / _TWO_PI
    kmin = float(math.ceil(low)) if math.isfinite(low) else low
    kmax = float(math.floor(high)) if math.isfinite(high) else high
    if not kmin <= kmax:
        return None
    k = min(max(k0, kmin), kmax)  # np.clip
    if not math.isfinite(k):
        k = k0
    return value + _TWO_PI * k


_OneConstants = tuple[list[float], list[float], list[float]]
#: Constants of the last few geometries the float path saw, by id (the geometry is kept with
#: them, so an id is never reused while its entry lives).
_one_cache: dict[int, tuple[GimbalGeometry, _OneConstants]] = {}


def _one_constants(geom: GimbalGeometry) -> _OneConstants:
    """(lower, upper, speed weights) of ``geom`` as lists of floats (read-only), kept for the
    last few geometries (hashing a geometry costs more than computing them; a front end may
    alternate between a geometry and its :meth:`~GimbalGeometry.without_angle_limits`)."""
    hit = _one_cache.get(id(geom))
    if hit is not None and hit[0] is geom:
        return hit[1]
    weight = 1.0 / geom.max_speeds**2
    constants = (geom.lower.tolist(), geom.upper.tolist(), weight.tolist())
    if len(_one_cache) >= 8:
        _one_cache.clear()
    _one_cache[id(geom)] = (geom, constants)
    return constants


def ik_one_or_none(
    geom: GimbalGeometry, xyzw: Sequence[float], prev: Sequence[float]
) -> list[float] | None:
    """:func:`.kinematics.ik_one` in floats, gimbal lock included, or None without an
    admissible solution (the array kernel then raises the LimitError)."""
    ang, locked = quat_to_euler_lock_one(xyzw, geom.sequence, IK_LOCK_TOL)
    if locked:
        return _at_lock_one(geom, ang, prev)
    (l0, l1, l2), (u0, u1, u2), (w0, w1, w2) = _one_constants(geom)
    p0, p1, p2 = prev
    a0, a1, a2 = ang
    other = (a0 + math.pi, -a1 if geom.proper else math.pi - a1, a2 + math.pi)
    best: list[float] | None = None
    cost = math.inf
    for b0, b1, b2 in (ang, other):  # unrolled over the joints: this runs at every set_target
        c0 = turn_one(b0, p0, l0, u0)
        c1 = turn_one(b1, p1, l1, u1)
        c2 = turn_one(b2, p2, l2, u2)
        if c0 is None or c1 is None or c2 is None:
            continue
        d0, d1, d2 = c0 - p0, c1 - p1, c2 - p2
        c = 0.0 + d0 * d0 * w0
        c += d1 * d1 * w1
        c += d2 * d2 * w2
        if c < cost:
            best, cost = [c0, c1, c2], c
    if best is None or not math.isfinite(cost):
        return None
    return best


def _at_lock_one(
    geom: GimbalGeometry, ang: tuple[float, float, float], prev: Sequence[float]
) -> list[float] | None:
    """:func:`.kinematics.ik_at_lock` in floats (the same operations), σ as
    :func:`.kinematics.euler_branches` picks it; None when no split is admissible."""
    lo_m, hi_m, s_lo, s_hi = lock_constants(geom.sequence)
    sigma = s_lo if ang[1] < 0.5 * (lo_m + hi_m) else s_hi
    lower, upper, _ = _one_constants(geom)
    o, n = geom.outer, geom.inner
    combo = ang[2] + sigma * ang[0]
    mid = turn_one(ang[1], prev[1], lower[1], upper[1])
    if mid is None:
        return None
    out = [0.0, mid, 0.0]

    def inner_of(outer: float) -> float:
        return combo - sigma * outer if o == 0 else sigma * (combo - outer)

    held = min(max(float(prev[o]), lower[o]), upper[o])
    inner = turn_one(inner_of(held), prev[n], lower[n], upper[n])
    if inner is not None:
        out[o], out[n] = held, inner
        return out
    best = split_moving_outer(
        inner_of, float(prev[o]), (lower[o], upper[o]), (lower[n], upper[n])
    )
    if best is None:
        return None
    out[o], out[n] = best
    return out


def split_moving_outer(
    inner_of: Callable[[float], float],
    prev_outer: float,
    outer_range: tuple[float, float],
    inner_range: tuple[float, float],
) -> tuple[float, float] | None:
    """At gimbal lock, when the inner joint cannot take the whole combination: the split
    (outer, inner), rad, that moves the outer joint least from ``prev_outer`` (rad) with both
    inside their ranges ((low, high), rad), inner = ``inner_of(outer)`` + 2πk (``inner_of`` is
    ±outer + a constant); None when no split is admissible."""
    (lo_o_range, hi_o_range), (lo_n, hi_n) = outer_range, inner_range
    best: tuple[float, float] | None = None
    for k in range(-3, 4):
        a = inner_of(0.0) + _TWO_PI * k
        slope = inner_of(1.0) - inner_of(0.0)  # ±1
        ends = sorted(((lo_n - a) / slope, (hi_n - a) / slope))
        lo_o, hi_o = max(ends[0], lo_o_range), min(ends[1], hi_o_range)
        if lo_o > hi_o:
            continue
        outer = min(max(prev_outer, lo_o), hi_o)
        if best is None or abs(outer - prev_outer) < abs(best[0] - prev_outer):
            best = (outer, a + slope * outer)
    return best
