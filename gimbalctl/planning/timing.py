"""Time scaling of a path q(s), s in [s0, s1], under joint speed and acceleration limits.

The path is given on a grid ``s`` (M,) with the joints' first and second derivatives
``dq = dq/ds`` and ``ddq = d²q/ds²`` (M, 3). With x = ṡ² (path speed squared) and u = s̈:

    joint speed          q̇ = q'(s) ṡ               |q̇_j| <= v_j
    joint acceleration   q̈ = q'(s) u + q''(s) x     |q̈_j| <= a_j
    grid step            x_{i+1} = x_i + 2 Δs_i u_i   (u constant on each interval)

The acceleration constraints are imposed at both ends of every interval with that interval's u
(TOPP-RA's "interpolation" discretisation; imposing them only at the left end lets q''·x
grow unchecked across an interval where x rises fast, e.g. leaving gimbal lock).

:func:`time_optimal` solves this exactly by reachability: a backward pass computes, for every
grid point, the largest x from which the end state is still reachable; a forward pass then
takes the largest acceleration that stays inside those sets. For a single interval the feasible
(x_i, x_{i+1}) set is a polygon of linear inequalities, so both passes are closed form (no LP).
Near gimbal lock |q'| grows as 1/cos(pitch) and the path slows down by itself.

:func:`min_jerk` is the minimum-jerk scaling s = 10τ³ − 15τ⁴ + 6τ⁵ of a user-given duration, and
:func:`min_jerk_shortest` the shortest such duration that keeps every limit.

Units: s dimensionless (any range), time in s, joints in rad.

Owns the time scalings (:func:`time_optimal`, :func:`grid_times`, :func:`sample_profile`, the
minimum-jerk ones). Pure numpy on arrays: imports only the error tree and the array aliases;
must not import the other planning modules nor anything outside ``rotation/`` and
``planning/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gimbalctl.errors import PlanError
from gimbalctl.rotation.arrays import FloatArray

__all__ = [
    "Binding",
    "grid_times",
    "min_jerk",
    "min_jerk_shortest",
    "sample_profile",
    "time_optimal",
]

_TINY_DERIVATIVE = 1e-12  # |dq/ds| below this (rad per unit s) counts as zero
_PAIR_K, _PAIR_J = np.triu_indices(6, 1)  # the 15 unordered pairs of the 6 strips


@np.errstate(over="ignore", divide="ignore")  # huge |dq/ds| near the lock: bounds go to inf
def time_optimal(
    s: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    max_x: FloatArray | None = None,
) -> FloatArray:
    """Time-optimal squared path speed x = ṡ² on the grid, at rest at both ends.

    Parameters
    ----------
    s : (M,) strictly increasing path parameter, M >= 2.
    dq, ddq : (M, 3) dq/ds (rad per unit s) and d²q/ds² at the grid points.
    max_speed, max_accel : (3,) joint limits, rad/s and rad/s² (> 0).
    max_x : optional (M,) extra upper bound on ṡ² (e.g. a camera speed cap), (unit s / s)².

    Returns
    -------
    x : (M,) ṡ², x[0] = x[-1] = 0.
    """
    s = np.asarray(s, dtype=np.float64)
    m = s.shape[0]
    if m < 2 or not np.all(np.diff(s) > 0):
        raise PlanError(f"path grid must be strictly increasing with >= 2 points, got {s!r}")
    ds = np.diff(s)[:, None]
    a = np.asarray(max_accel, dtype=np.float64)[None, :]
    v = np.asarray(max_speed, dtype=np.float64)[None, :]
    two_da = 2.0 * ds * a
    # Each joint gives two strips per interval, |α y − β x| <= 2Δs a with y = x_{i+1}:
    # at the left point (α, β) = (p_i, p_i − 2Δs r_i), at the right point
    # (α, β) = (p_{i+1} + 2Δs r_{i+1}, p_{i+1}). With α != 0 the strip is
    # y in [slope x − hw, slope x + hw], slope = β / α, hw = 2Δs a / |α|; with α = 0 it bounds x.
    p0, r0, p1, r1 = dq[:-1], ddq[:-1], dq[1:], ddq[1:]
    alpha = np.concatenate([p0, p1 + 2.0 * ds * r1], axis=1)  # (M-1, 6)
    beta = np.concatenate([p0 - 2.0 * ds * r0, p1], axis=1)
    limit = np.concatenate([two_da, two_da], axis=1)
    moving = np.abs(alpha) > _TINY_DERIVATIVE * np.maximum(1.0, np.abs(beta))
    safe_alpha = np.where(moving, alpha, 1.0)
    slope = np.where(moving, beta / safe_alpha, 0.0)
    half_width = np.where(moving, limit / np.abs(safe_alpha), 0.0)

    # velocity limits at the left grid point (the right one is the next interval's left)
    absp = np.abs(p0)
    static = _ratio(v, absp, absp > 0).min(axis=1) ** 2
    # degenerate strips (α = 0): |β| x <= 2Δs a
    absb = np.abs(beta)
    static = np.minimum(static, _ratio(limit, absb, ~moving & (absb > 0)).min(axis=1))
    # pairs (lower of strip k, upper of strip j): (slope_k − slope_j) x <= hw_k + hw_j where
    # slope_k > slope_j; of each unordered pair only the ordering with the larger slope first
    # bounds x, so the 15 pairs k < j give x <= (hw_k + hw_j) / |slope_k − slope_j| (M-1, 15)
    coef = np.abs(slope[:, _PAIR_K] - slope[:, _PAIR_J])
    both = moving[:, _PAIR_K] & moving[:, _PAIR_J] & (coef > 0)
    rhs = half_width[:, _PAIR_K] + half_width[:, _PAIR_J]
    static = np.minimum(static, _ratio(rhs, coef, both).min(axis=1))
    # pair (lower 0, upper of strip j): 0 <= hw_j + slope_j x
    static = np.minimum(static, _ratio(half_width, -slope, moving & (slope < 0)).min(axis=1))
    if max_x is not None:
        static = np.minimum(static, np.asarray(max_x, dtype=np.float64)[:-1])

    # backward pass: K_i = min(static_i, (K_{i+1} + hw_k) / slope_k for slope_k > 0), written
    # as min(static_i, a_k K_{i+1} + b_k) with a = 1/slope, b = hw/slope (a = 0, b = inf
    # for strips that do not bound it); then the forward pass
    # x_{i+1} = min(K_{i+1}, hw_k + slope_k x_i) over the moving strips.
    static = np.minimum(static, 1e300)  # finite, so that 0 * K stays 0 below
    rising = moving & (slope > 0)
    safe = np.where(rising, slope, 1.0)
    a_b = np.where(rising, 1.0 / safe, 0.0)
    b_b = np.where(rising, half_width / safe, np.inf)
    c_f = np.where(moving, slope, 0.0)
    d_f = np.where(moving, half_width, np.inf)
    big = _backward(static, a_b, b_b)
    x = _forward(np.array(big), c_f, d_f)
    out = np.array(x)
    if not np.all(np.isfinite(out)):
        raise PlanError("time-optimal scaling failed: a joint has no speed limit along the path")
    return out


def _ratio(num: FloatArray, den: FloatArray, where: NDArray[np.bool_]) -> FloatArray:
    """num / den where ``where``, inf elsewhere (elementwise, broadcast)."""
    shape = np.broadcast_shapes(np.shape(num), np.shape(den))
    return np.divide(num, den, out=np.full(shape, np.inf), where=where)


def _backward(static: FloatArray, a_b: FloatArray, b_b: FloatArray) -> list[float]:
    """The backward pass K_i = min(static_i, min_k a_ik K_{i+1} + b_ik), K_{M-1} = 0, as a list
    (M,) of floats.

    Where K_{i+1} = static_{i+1} and static_i <= min_k a_ik static_{i+1} + b_ik (checked for
    every row at once) K_i = static_i exactly, the value the recursion itself returns there
    (min returns its first argument on a tie); only the runs where the limits propagate (the
    decelerations) are walked row by row, with the same float operations, so the result is
    bit for bit the plain recursion's."""
    m = static.shape[0] + 1
    big = [*static.tolist(), 0.0]
    nxt = np.array(big[1:])
    with np.errstate(over="ignore"):
        holds = static <= (a_b * nxt[:, None] + b_b).min(axis=1)
    rows = np.column_stack([a_b, b_b])
    walk = np.flatnonzero(~holds).tolist()
    i = m - 2  # the next row to settle (the rows after it are final)
    while walk:
        start = walk.pop()
        if start > i:  # settled by the walk before
            continue
        i = start
        k_next = big[i + 1]
        while i >= 0:  # row by row until the recursion returns to the static bound
            a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5 = rows[i].tolist()
            st = big[i]
            k_next = min(
                st,
                a0 * k_next + b0,
                a1 * k_next + b1,
                a2 * k_next + b2,
                a3 * k_next + b3,
                a4 * k_next + b4,
                a5 * k_next + b5,
            )
            big[i] = k_next
            i -= 1
            if k_next == st:
                break
        if i < 0:
            break
    return big


def _forward(big: FloatArray, c_f: FloatArray, d_f: FloatArray) -> list[float]:
    """The forward pass x_{i+1} = max(0, min(K_{i+1}, min_k d_ik + c_ik x_i)), x_0 = 0, as a
    list (M,) of floats; like :func:`_backward`, rows where x_i = K_i and K_{i+1} is the least
    bound are taken at once, the rest (the accelerations) row by row, bit for bit."""
    m = big.shape[0]
    x = big.tolist()
    x[0] = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        reach = (d_f + c_f * big[:-1, None]).min(axis=1)
    holds = (big[1:] <= reach) & (big[1:] >= 0.0)
    rows = np.column_stack([c_f, d_f])
    walk = np.flatnonzero(~holds).tolist()
    walk.reverse()
    if x[0] != big[0]:
        walk.append(0)
    i = 0  # the last settled row (x[i] is final, and so are the rows before it)
    while walk:
        start = walk.pop()
        if start < i:  # settled by the walk before
            continue
        i = start
        xi = x[i]
        while i < m - 1:  # row by row until the profile returns to the backward bound
            c0, c1, c2, c3, c4, c5, d0, d1, d2, d3, d4, d5 = rows[i].tolist()
            bound = big[i + 1]
            xi = min(
                bound,
                d0 + c0 * xi,
                d1 + c1 * xi,
                d2 + c2 * xi,
                d3 + c3 * xi,
                d4 + c4 * xi,
                d5 + c5 * xi,
            )
            if xi < 0.0:
                xi = 0.0
            i += 1
            x[i] = xi
            if xi == bound:
                break
        if i >= m - 1:
            break
    return x


def grid_times(s: FloatArray, x: FloatArray) -> FloatArray:
    """Times (M,) at the grid points, from t[0] = 0, for squared path speeds ``x``, s."""
    ds = np.diff(s)
    root = np.sqrt(np.maximum(x, 0.0))
    denom = root[:-1] + root[1:]
    if np.any(denom <= 0):
        index = int(np.flatnonzero(denom <= 0)[0])
        raise PlanError(f"path speed is zero on grid interval {index}: the path cannot be timed")
    return np.concatenate(([0.0], np.cumsum(2.0 * ds / denom)))


def sample_profile(
    s: FloatArray, x: FloatArray, t_grid: FloatArray, t: FloatArray
) -> tuple[NDArray[np.intp], FloatArray, FloatArray, FloatArray]:
    """Where a timed grid is at times ``t`` (s).

    Each interval has constant s̈ = (x_{i+1} − x_i) / (2 Δs_i), as in :func:`time_optimal`.

    Returns
    -------
    (i, δ, ṡ, s̈) at ``t``: the interval index, the offset s − s_i inside it (kept apart from
    s_i so that it stays exact when the grid is refined to 1e-13 near gimbal lock), the path
    speed and acceleration.
    """
    t = np.clip(np.asarray(t, dtype=np.float64), t_grid[0], t_grid[-1])
    i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(s) - 2)
    ds = s[i + 1] - s[i]
    u = (x[i + 1] - x[i]) / (2.0 * ds)
    v0 = np.sqrt(np.maximum(x[i], 0.0))
    tau = t - t_grid[i]
    delta = np.clip(v0 * tau + 0.5 * u * tau * tau, 0.0, ds)
    sd = np.maximum(v0 + u * tau, 0.0)
    return i, delta, sd, u


def min_jerk(tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Minimum-jerk scaling σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ in [0, 1] with dσ/dτ and d²σ/dτ²."""
    tau = np.asarray(tau, dtype=np.float64)
    t2 = tau * tau
    sigma = t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    d1 = 30.0 * t2 * (1.0 - tau) ** 2
    d2 = 60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau))
    return sigma, d1, d2


@dataclass(frozen=True)
class Binding:
    """Which limit sets a shortest duration: ``joint`` index (None for the camera cap) and
    ``kind`` (``"speed"``, ``"acceleration"``, ``"jerk"`` or ``"camera speed"``)."""

    joint: int | None
    kind: str


def min_jerk_shortest(
    s: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    rate: FloatArray | None = None,
    max_rate: float | None = None,
    max_jerk: FloatArray | None = None,
) -> tuple[float, Binding]:
    """Shortest duration T (s) of a minimum-jerk move along the path that keeps every limit.

    With s = s0 + (s1 − s0)·σ(t/T): q̇ = q'·(s1−s0)σ'/T and q̈ = (q'·(s1−s0)σ'' + q''·(s1−s0)²σ'²)/T²,
    so each constraint gives a lower bound on T. They are evaluated at the path grid points and
    on a fine τ grid, with q' and q'' interpolated linearly.

    Parameters
    ----------
    s, dq, ddq : the path grid (M,) and its derivatives (M, 3), as in :func:`time_optimal`.
    max_speed, max_accel : (3,) joint limits, rad/s and rad/s².
    rate : optional (M,) camera angular rate dθ/ds (rad per unit s), with ``max_rate`` (rad/s).
    max_jerk : optional (3,) joint jerk limits, rad/s³: the jerk is
        (q' Δ σ⁽³⁾ + 3 q'' Δ² σ' σ'' + q⁽³⁾ Δ³ σ'³) / T³ with Δ = s1 − s0 (q⁽³⁾ by central
        differences of q'').

    Returns
    -------
    (T, binding).
    """
    span = float(s[-1] - s[0])
    table_tau = np.linspace(0.0, 1.0, 2049)
    table_sigma = min_jerk(table_tau)[0]
    tau_at_grid = np.interp((s - s[0]) / span, table_sigma, table_tau)
    tau = np.union1d(np.linspace(0.0, 1.0, 513), tau_at_grid)
    sigma, d1, d2 = min_jerk(tau)
    s_tau = s[0] + span * sigma
    p = np.stack([np.interp(s_tau, s, dq[:, j]) for j in range(3)], axis=1)
    r = np.stack([np.interp(s_tau, s, ddq[:, j]) for j in range(3)], axis=1)
    vel = np.abs(p * (span * d1)[:, None]).max(axis=0) / max_speed
    acc = np.abs(p * (span * d2)[:, None] + r * ((span * d1) ** 2)[:, None]).max(axis=0)
    acc = np.sqrt(acc / max_accel)
    best, binding = 0.0, Binding(None, "speed")
    jerk = np.zeros(3)
    if max_jerk is not None:
        dddq = np.gradient(ddq, s, axis=0) if s.shape[0] > 2 else np.zeros_like(ddq)
        w = np.stack([np.interp(s_tau, s, dddq[:, j]) for j in range(3)], axis=1)
        d3 = 60.0 + tau * (-360.0 + 360.0 * tau)
        total = (
            p * (span * d3)[:, None]
            + 3.0 * r * (span * span * d1 * d2)[:, None]
            + w * ((span * d1) ** 3)[:, None]
        )
        jerk = np.cbrt(np.abs(total).max(axis=0) / max_jerk)
    for j in range(3):
        if vel[j] > best:
            best, binding = float(vel[j]), Binding(j, "speed")
        if acc[j] > best:
            best, binding = float(acc[j]), Binding(j, "acceleration")
        if jerk[j] > best:
            best, binding = float(jerk[j]), Binding(j, "jerk")
    if rate is not None and max_rate is not None:
        w = np.interp(s_tau, s, rate)
        cam = float(np.max(np.abs(w * span * d1))) / max_rate
        if cam > best:
            best, binding = cam, Binding(None, "camera speed")
    if not math.isfinite(best):
        raise PlanError("minimum-jerk scaling failed: non-finite path derivatives")
    return best, binding
