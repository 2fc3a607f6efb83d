"""Time scaling of a path q(s), s in [s0, s1], under joint speed and acceleration limits.

The path is given on a grid ``s`` (M,) with the joints' first and second derivatives
``dq = dq/ds`` and ``ddq = d²q/ds²`` (M, 3). With x = ṡ² (path speed squared) and u = s̈:

    joint speed          q̇ = q'(s) ṡ               |q̇_j| <= v_j
    joint acceleration   q̈ = q'(s) u + q''(s) x     |q̈_j| <= a_j
    grid step            x_{i+1} = x_i + 2 Δs_i u_i   (u constant on each interval)

The constraints are imposed at each grid point with that interval's u (TOPP-RA's collocation
scheme). :func:`time_optimal` solves this exactly by reachability: a backward pass computes, for
every grid point, the largest x from which the end state is still reachable; a forward pass then
takes the largest acceleration that stays inside those sets. For a single interval the feasible
(x_i, x_{i+1}) set is a polygon of linear inequalities, so both passes are closed form (no LP).
Near gimbal lock |q'| grows as 1/cos(pitch) and the path slows down by itself.

:func:`min_jerk` is the minimum-jerk scaling s = 10τ³ − 15τ⁴ + 6τ⁵ of a user-given duration, and
:func:`min_jerk_shortest` the shortest such duration that keeps every limit.

Units: s dimensionless (any range), time in s, joints in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gimbalctl.errors import PlanError

__all__ = [
    "Binding",
    "grid_times",
    "min_jerk",
    "min_jerk_shortest",
    "sample_profile",
    "time_optimal",
]

FloatArray = NDArray[np.float64]

_TINY_DERIVATIVE = 1e-12  # |dq/ds| below this (rad per unit s) counts as zero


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
    ds = np.diff(s)
    p = dq[:-1]  # (M-1, 3) at each interval's left point
    r = ddq[:-1]
    a = np.asarray(max_accel, dtype=np.float64)[None, :]
    v = np.asarray(max_speed, dtype=np.float64)[None, :]
    absp = np.abs(p)
    moving = absp > _TINY_DERIVATIVE
    safe_p = np.where(moving, p, 1.0)
    safe_absp = np.where(moving, absp, 1.0)
    two_da = 2.0 * ds[:, None] * a
    # y = x_{i+1} in [l0 + l1 x, u0 + u1 x] per moving joint; l1 = u1.
    slope = np.where(moving, 1.0 - 2.0 * ds[:, None] * r / safe_p, 0.0)
    half_width = np.where(moving, two_da / safe_absp, np.inf)  # u0 = +hw, l0 = -hw

    static = np.full(m - 1, np.inf)
    # velocity limits at the grid point
    with np.errstate(divide="ignore"):
        vel = np.where(moving, (v / safe_absp) ** 2, np.inf).min(axis=1)
    static = np.minimum(static, vel)
    # a joint that does not move along the path still accelerates with q'' x
    absr = np.abs(r)
    still = ~moving & (absr > 0)
    still_bound = np.where(still, a / np.where(still, absr, 1.0), np.inf).min(axis=1)
    static = np.minimum(static, still_bound)
    # pairs (lower_k, upper_m): (slope_k - slope_m) x <= hw_m + hw_k
    for k in range(3):
        for j in range(3):
            if k == j:
                continue
            coef = slope[:, k] - slope[:, j]
            both = moving[:, k] & moving[:, j] & (coef > 0)
            rhs = half_width[:, k] + half_width[:, j]
            bound = np.where(both, rhs / np.where(both, coef, 1.0), np.inf)
            static = np.minimum(static, bound)
    # pair (lower 0, upper_m): 0 <= hw_m + slope_m x
    for j in range(3):
        neg = moving[:, j] & (slope[:, j] < 0)
        bound = np.where(neg, half_width[:, j] / np.where(neg, -slope[:, j], 1.0), np.inf)
        static = np.minimum(static, bound)
    if max_x is not None:
        static = np.minimum(static, np.asarray(max_x, dtype=np.float64)[:-1])

    # backward pass: K_i = min(static_i, (K_{i+1} + hw_k) / slope_k for slope_k > 0)
    slope_l = slope.tolist()
    hw_l = np.where(moving, half_width, 0.0).tolist()
    mov_l = moving.tolist()
    static_l = static.tolist()
    big = [0.0] * m
    k_next = 0.0
    big[m - 1] = 0.0
    for i in range(m - 2, -1, -1):
        bound = static_l[i]
        sl = slope_l[i]
        hw = hw_l[i]
        mv = mov_l[i]
        for j in range(3):
            if mv[j] and sl[j] > 0.0:
                cand = (k_next + hw[j]) / sl[j]
                if cand < bound:
                    bound = cand
        k_next = bound
        big[i] = bound
    # forward pass: x_{i+1} = min(K_{i+1}, min_j hw_j + slope_j x_i)
    x = [0.0] * m
    xi = 0.0
    for i in range(m - 1):
        nxt = big[i + 1]
        sl = slope_l[i]
        hw = hw_l[i]
        mv = mov_l[i]
        for j in range(3):
            if mv[j]:
                cand = hw[j] + sl[j] * xi
                if cand < nxt:
                    nxt = cand
        if nxt < 0.0:
            nxt = 0.0
        x[i + 1] = nxt
        xi = nxt
    out = np.array(x)
    if not np.all(np.isfinite(out)):
        raise PlanError("time-optimal scaling failed: a joint has no speed limit along the path")
    return out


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
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Path parameter, speed and acceleration at times ``t`` (s) of a timed grid.

    Each interval has constant s̈ = (x_{i+1} − x_i) / (2 Δs_i), as in :func:`time_optimal`.

    Returns
    -------
    (s, ṡ, s̈) at ``t``, each shaped like ``t``.
    """
    t = np.clip(np.asarray(t, dtype=np.float64), t_grid[0], t_grid[-1])
    i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(s) - 2)
    ds = s[i + 1] - s[i]
    u = (x[i + 1] - x[i]) / (2.0 * ds)
    v0 = np.sqrt(np.maximum(x[i], 0.0))
    tau = t - t_grid[i]
    s_t = np.minimum(s[i] + v0 * tau + 0.5 * u * tau * tau, s[i + 1])
    sd = np.maximum(v0 + u * tau, 0.0)
    return s_t, sd, u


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
    ``kind`` (``"speed"``, ``"acceleration"`` or ``"camera speed"``)."""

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
    for j in range(3):
        if vel[j] > best:
            best, binding = float(vel[j]), Binding(j, "speed")
        if acc[j] > best:
            best, binding = float(acc[j]), Binding(j, "acceleration")
    if rate is not None and max_rate is not None:
        w = np.interp(s_tau, s, rate)
        cam = float(np.max(np.abs(w * span * d1))) / max_rate
        if cam > best:
            best, binding = cam, Binding(None, "camera speed")
    if not math.isfinite(best):
        raise PlanError("minimum-jerk scaling failed: non-finite path derivatives")
    return best, binding
