"""Jerk-limited time scaling of a path q(s), rest to rest: zero speed and acceleration at both
ends, the camera still on the path (the great arc): only its timing changes.

With ``max_jerk_deg_s3`` configured for every joint, each stop-to-stop piece of a planned move
is timed by the faster of two profiles of s(t):

- an **S-curve** (:func:`path_bounds`): the seven-phase profile (jerk +J, 0, −J, cruise, −J,
  0, +J), time-optimal for bounds V, A, J on ṡ, s̈, s⃛. With q̇ = q' ṡ, q̈ = q' s̈ + q'' ṡ² and
  q⃛ = q' s⃛ + 3 q'' ṡ s̈ + q⁽³⁾ ṡ³, and P, Q, R the largest |q'|, |q''|, |q⁽³⁾| of each
  joint along the path, the limits hold everywhere when

      P V <= v,    P A + Q V² <= a,    P J + 3 Q V A + R V³ <= j    (every joint)

  (and rate · V <= the camera speed cap); the (V, A, J) of that set with the shortest S-curve
  is searched for. For a single-joint move (Q = R = 0) that is exactly the jerk-limited
  optimum (Ruckig's); on a curved path the bounds hold over the whole path and cost more.
- a **smoothed time-optimal profile** (:func:`smoothed_profile`): the speed/acceleration
  time-optimal profile (:func:`.timing.time_optimal`) with its position averaged over a
  moving window (s̈ then ramps instead of jumping), slowed down uniformly until the joints'
  speed, acceleration and jerk, measured at :data:`_PROBES` times, keep their limits. Close
  to optimal where the path curves in joint space, but not the jerk-limited time optimum
  (``tests/bench/planner.py`` reports how far from Ruckig's joint-space duration it is).

:meth:`.trajectory.Trajectory.check` verifies the sampled result (finite-difference jerk);
the planner re-plans at slightly lower limits if the probes missed a peak.

Owns :class:`SCurve`, :func:`scurve`, :func:`path_bounds`, :class:`SmoothedProfile`,
:func:`smoothed_profile` and :func:`smoothing_floor`. Pure numpy on arrays: imports
only the error tree and the array aliases; must not import the other planning modules nor
anything outside ``rotation/`` and ``planning/``. Units: s is the path parameter (any range),
t in s, joints in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gimbalctl.errors import PlanError
from gimbalctl.rotation.arrays import FloatArray

__all__ = [
    "SCurve",
    "SmoothedProfile",
    "path_bounds",
    "scurve",
    "smoothed_profile",
    "smoothing_floor",
    "third_derivative",
]


@dataclass(frozen=True)
class SCurve:
    """A rest-to-rest S-curve over ``distance`` (path units): jerk ``jerk`` (units/s³) for
    ``tj`` s, constant acceleration for ``tc`` s, jerk −``jerk`` for ``tj`` s, cruise at
    ``peak`` (units/s) for ``tv`` s, then the mirror image."""

    distance: float
    jerk: float
    tj: float
    tc: float
    tv: float
    peak: float

    @property
    def duration(self) -> float:
        """Total time, s."""
        return 2.0 * (2.0 * self.tj + self.tc) + self.tv

    def _first_half(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, speed and acceleration at times ``tau`` (s) from the start, up to the
        middle of the cruise."""
        j, tj, tc = self.jerk, self.tj, self.tc
        acc_peak = j * tj
        s1, v1 = j * tj**3 / 6.0, j * tj**2 / 2.0
        s2 = s1 + v1 * tc + acc_peak * tc**2 / 2.0
        v2 = v1 + acc_peak * tc
        ta = 2.0 * tj + tc
        s3 = self.peak * ta / 2.0  # symmetric acceleration phase: mean speed peak / 2
        p1 = np.minimum(tau, tj)
        u2 = np.clip(tau - tj, 0.0, tc)
        u3 = np.clip(tau - tj - tc, 0.0, tj)
        u4 = np.maximum(tau - ta, 0.0)
        pos = np.where(
            tau <= tj,
            j * p1**3 / 6.0,
            np.where(
                tau <= tj + tc,
                s1 + v1 * u2 + acc_peak * u2**2 / 2.0,
                np.where(
                    tau <= ta,
                    s2 + v2 * u3 + acc_peak * u3**2 / 2.0 - j * u3**3 / 6.0,
                    s3 + self.peak * u4,
                ),
            ),
        )
        vel = np.where(
            tau <= tj,
            j * p1**2 / 2.0,
            np.where(
                tau <= tj + tc,
                v1 + acc_peak * u2,
                np.where(tau <= ta, v2 + acc_peak * u3 - j * u3**2 / 2.0, self.peak),
            ),
        )
        acc = np.where(
            tau <= tj,
            j * p1,
            np.where(tau <= tj + tc, acc_peak, np.where(tau <= ta, acc_peak - j * u3, 0.0)),
        )
        return pos, vel, acc

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position (from 0), speed and acceleration at times ``t`` (s, clipped to the
        profile): (n,) arrays each."""
        total = self.duration
        t = np.clip(np.asarray(t, dtype=np.float64), 0.0, total)
        late = t > 0.5 * total
        tau = np.where(late, total - t, t)
        pos, vel, acc = self._first_half(tau)
        pos = np.where(late, self.distance - pos, pos)
        acc = np.where(late, -acc, acc)
        return np.clip(pos, 0.0, self.distance), vel, acc


def _accel_time(peak: FloatArray, a: FloatArray, j: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(tj, tc) of the acceleration phase from rest to speed ``peak`` under a and j."""
    ramp = peak >= a * a / j
    tj = np.where(ramp, a / j, np.sqrt(peak / j))
    tc = np.where(ramp, peak / a - a / j, 0.0)
    return tj, tc


def _peak(distance: float, v: FloatArray, a: FloatArray, j: FloatArray) -> FloatArray:
    """The highest speed a rest-to-rest S-curve over ``distance`` reaches under v, a, j."""
    tj, tc = _accel_time(v, a, j)
    fits = v * (2.0 * tj + tc) <= distance  # accelerating and braking at v cover <= distance
    # the peak p with p · T_acc(p) = distance: with a constant-acceleration phase
    # p²/a + p a/j = distance; without one 2 p^1.5 / sqrt(j) = distance
    with_ramp = 0.5 * (-a * a / j + np.sqrt((a * a / j) ** 2 + 4.0 * a * distance))
    without = (0.5 * distance * np.sqrt(j)) ** (2.0 / 3.0)
    short = np.where(with_ramp >= a * a / j, with_ramp, without)
    return np.where(fits, v, np.minimum(short, v))


def _durations(distance: float, v: FloatArray, a: FloatArray, j: FloatArray) -> FloatArray:
    peak = _peak(distance, v, a, j)
    tj, tc = _accel_time(peak, a, j)
    ta = 2.0 * tj + tc
    cruise = np.maximum(distance - peak * ta, 0.0) / peak
    return 2.0 * ta + cruise


def scurve(distance: float, v: float, a: float, j: float) -> SCurve:
    """The time-optimal rest-to-rest S-curve over ``distance`` (> 0) under speed ``v``,
    acceleration ``a`` and jerk ``j`` (> 0, in distance units per s, s², s³)."""
    if not (distance > 0 and v > 0 and a > 0 and j > 0) or not math.isfinite(distance * v * a * j):
        raise PlanError(
            f"internal: S-curve needs finite positive bounds, got distance {distance!r}, "
            f"v {v!r}, a {a!r}, j {j!r}"
        )
    peak = float(_peak(distance, np.array(v), np.array(a), np.array(j)))
    tj, tc = (float(x) for x in _accel_time(np.array(peak), np.array(a), np.array(j)))
    ta = 2.0 * tj + tc
    cruise = max(distance - peak * ta, 0.0) / peak
    return SCurve(distance, j, tj, tc, cruise, peak)


#: Grid of the search over V (fractions of its largest admissible value) and A.
_FRACTIONS = np.linspace(0.02, 1.0, 20)


def third_derivative(s: FloatArray, ddq: FloatArray) -> FloatArray:
    """d³q/ds³ (M, 3) by central differences of d²q/ds² on the grid ``s`` (M,)."""
    return np.gradient(ddq, s, axis=0) if s.shape[0] > 2 else np.zeros_like(ddq)


def path_bounds(
    s: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    max_jerk: FloatArray,
    rate: FloatArray | None = None,
    max_rate: float | None = None,
    dddq: FloatArray | None = None,
) -> SCurve:
    """The shortest S-curve along the path grid ``s`` (M,) whose (V, A, J) keep every joint's
    speed, acceleration and jerk limit (rad/s, rad/s², rad/s³; (3,) each) with the path's
    dq/ds and d²q/ds² (M, 3) and their derivative d³q/ds³ (central differences), and the
    camera rate (M,) rad per unit s under ``max_rate`` rad/s (``dddq``: d³q/ds³ when the
    caller has it from :func:`third_derivative`). See the module docstring."""
    if dddq is None:
        dddq = third_derivative(s, ddq)
    p = np.maximum(np.abs(dq).max(axis=0), 1e-300)
    q = np.abs(ddq).max(axis=0)
    r = np.abs(dddq).max(axis=0)
    v_top = float((max_speed / p).min())
    # P A + Q V² <= a needs Q V² < a; P J + R V³ + ... <= j needs R V³ < j
    with np.errstate(divide="ignore"):
        v_top = min(
            v_top,
            float(np.sqrt(max_accel / np.maximum(q, 1e-300)).min()),
            float(np.cbrt(max_jerk / np.maximum(r, 1e-300)).min()),
        )
    if rate is not None and max_rate is not None and float(rate.max()) > 0:
        v_top = min(v_top, max_rate / float(rate.max()))
    distance = float(s[-1] - s[0])
    if not (v_top > 0 and math.isfinite(v_top) and distance > 0):
        raise PlanError("jerk-limited scaling failed: the path has no finite speed bound")
    vv = (v_top * _FRACTIONS)[:, None, None]  # (nv, 1, 1)
    a_top = ((max_accel - q * vv**2) / p).min(axis=-1, keepdims=True)  # (nv, 1, 1)
    aa = a_top * _FRACTIONS[None, :, None]  # (nv, na, 1)
    jj = ((max_jerk - 3.0 * q * vv * aa - r * vv**3) / p).min(axis=-1)  # (nv, na)
    vv, aa = np.broadcast_to(vv[..., 0], jj.shape), aa[..., 0]
    ok = (aa > 0) & (jj > 0)
    if not ok.any():
        raise PlanError("jerk-limited scaling failed: no speed keeps the jerk limits")
    safe_a, safe_j = np.where(ok, aa, 1.0), np.where(ok, jj, 1.0)
    times = np.where(ok, _durations(distance, vv, safe_a, safe_j), np.inf)
    k = np.unravel_index(int(np.argmin(times)), times.shape)
    return scurve(distance, float(vv[k]), float(aa[k]), float(jj[k]))


# --- the time-optimal profile, smoothed ---------------------------------------------------------


@dataclass(frozen=True)
class SmoothedProfile:
    """The speed/acceleration time-optimal profile of a path, made jerk-limited: its position
    s(t) averaged over a moving window of ``width`` s (a box filter: ṡ, s̈ become differences
    over the window, so s̈ ramps instead of jumping and starts and ends at zero), then slowed
    down uniformly by ``stretch`` (>= 1) until every joint keeps its limits.

    ``s_rel`` (M,) is the path grid from 0, ``x`` (M,) ṡ² on it and ``t_grid`` (M,) its times
    (:func:`.timing.time_optimal`, :func:`.timing.grid_times`); ``integral`` (M,) the running
    integral of s(t) at the grid times (s · path units)."""

    s_rel: FloatArray
    x: FloatArray
    t_grid: FloatArray
    integral: FloatArray
    width: float
    stretch: float

    @property
    def duration(self) -> float:
        """Total time, s."""
        return (float(self.t_grid[-1]) + self.width) * self.stretch

    def _raw(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """s − s0, ṡ, s̈ and ∫ s dt of the unsmoothed profile at times ``t`` (s, any value:
        at rest before 0 and after the end)."""
        s, tg, x = self.s_rel, self.t_grid, self.x
        end = float(tg[-1])
        tc = np.clip(t, 0.0, end)
        i = np.clip(np.searchsorted(tg, tc, side="right") - 1, 0, len(s) - 2)
        ds = s[i + 1] - s[i]
        u = (x[i + 1] - x[i]) / (2.0 * ds)
        v0 = np.sqrt(np.maximum(x[i], 0.0))
        h = tc - tg[i]
        pos = np.minimum(s[i] + v0 * h + 0.5 * u * h * h, s[i + 1])
        vel = np.maximum(v0 + u * h, 0.0)
        area = self.integral[i] + s[i] * h + v0 * h * h / 2.0 + u * h**3 / 6.0
        area = area + s[-1] * np.maximum(t - end, 0.0)
        inside = (t >= 0.0) & (t <= end)
        return pos, np.where(inside, vel, 0.0), np.where(inside, u, 0.0), area

    def _smoothed(
        self, t: FloatArray, width: float | FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """s − s0, ṡ, s̈, s⃛ of the box-filtered (unstretched) profile at times ``t`` (s), over
        the window ``width`` (s; default the profile's own, or one per row of ``t``)."""
        w = self.width if width is None else width
        t = np.asarray(t, dtype=np.float64)
        both = self._raw(np.stack(np.broadcast_arrays(t, t - w)))  # one pass for both ends
        (p1, p0), (v1, v0), (a1, a0), (i1, i0) = both
        pos = np.clip((i1 - i0) / w, 0.0, float(self.s_rel[-1]))
        return pos, (p1 - p0) / w, (v1 - v0) / w, (a1 - a0) / w

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position (from 0), speed and acceleration at times ``t`` (s): (n,) arrays each."""
        k = self.stretch
        pos, vel, acc, _ = self._smoothed(np.asarray(t, dtype=np.float64) / k)
        return pos, vel / k, acc / (k * k)


def _integral(s_rel: FloatArray, x: FloatArray, t_grid: FloatArray) -> FloatArray:
    h = np.diff(t_grid)
    u = np.diff(x) / (2.0 * np.diff(s_rel))
    v0 = np.sqrt(np.maximum(x[:-1], 0.0))
    pieces = s_rel[:-1] * h + v0 * h * h / 2.0 + u * h**3 / 6.0
    return np.concatenate(([0.0], np.cumsum(pieces)))


#: Window widths tried, as multiples of the largest a/j of the joints (the S-curve's ramp).
_WIDTHS = (0.7, 1.0, 1.5)
#: Points per profile at which the smoothed profile's joint limits are measured.
_PROBES = 400


def smoothing_floor(max_accel: FloatArray, max_jerk: FloatArray) -> float:
    """The least time (s) :func:`smoothed_profile` adds to the time-optimal profile: its
    narrowest window (the stretch is >= 1)."""
    return float((max_accel / max_jerk).max()) * _WIDTHS[0]


def smoothed_profile(
    s: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    x: FloatArray,
    t_grid: FloatArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    max_jerk: FloatArray,
    rate: FloatArray | None = None,
    max_rate: float | None = None,
    dddq: FloatArray | None = None,
) -> SmoothedProfile:
    """The fastest :class:`SmoothedProfile` of a time-optimal profile (x, t_grid on the path
    grid s with dq/ds, d²q/ds²; d³q/ds³ by central differences) over the window widths
    :data:`_WIDTHS`: for each, the joints' speed, acceleration and jerk (and the camera rate)
    are measured at :data:`_PROBES` times and the stretch k that brings them inside the limits
    is max(1, speed ratio, √accel ratio, ∛jerk ratio)."""
    s_rel = s - s[0]
    if dddq is None:
        dddq = third_derivative(s, ddq)
    integral = _integral(s_rel, x, t_grid)
    base = float((max_accel / max_jerk).max())
    widths = base * np.array(_WIDTHS)[:, None]  # (W, 1)
    probe = SmoothedProfile(s_rel, x, t_grid, integral, 1.0, 1.0)
    t = np.linspace(0.0, 1.0, _PROBES)[None, :] * (float(t_grid[-1]) + widths)  # (W, P)
    pos, sd, sdd, sddd = probe._smoothed(t, widths)
    i = np.clip(np.searchsorted(s_rel, pos, side="right") - 1, 0, len(s) - 2)
    f = ((pos - s_rel[i]) / (s_rel[i + 1] - s_rel[i]))[..., None]
    table = np.concatenate([dq, ddq, dddq], axis=1)  # (M, 9): one gather for the three
    left = table[i]
    p = left + f * (table[i + 1] - left)
    p1, p2, p3 = p[..., 0:3], p[..., 3:6], p[..., 6:9]
    sd_, sdd_, sddd_ = sd[..., None], sdd[..., None], sddd[..., None]
    vel = (np.abs(p1 * sd_) / max_speed).max(axis=(1, 2))
    acc = (np.abs(p1 * sdd_ + p2 * sd_**2) / max_accel).max(axis=(1, 2))
    jerk = p1 * sddd_ + 3.0 * p2 * sd_ * sdd_ + p3 * sd_**3
    jrk = (np.abs(jerk) / max_jerk).max(axis=(1, 2))
    k = np.maximum.reduce([np.ones_like(vel), vel, np.sqrt(acc), np.cbrt(jrk)])
    if rate is not None and max_rate is not None:
        cam = np.interp(pos, s_rel, rate) * sd
        k = np.maximum(k, cam.max(axis=1) / max_rate)
    durations = np.where(np.isfinite(k), (float(t_grid[-1]) + widths[:, 0]) * k, np.inf)
    best = None
    if np.isfinite(durations).any():
        w = int(np.argmin(durations))
        best = SmoothedProfile(s_rel, x, t_grid, integral, float(widths[w, 0]), float(k[w]))
    if best is None:
        raise PlanError("jerk-limited scaling failed: non-finite path derivatives")
    return best
