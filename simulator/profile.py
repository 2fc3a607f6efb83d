"""The servo's own motion profiles (e-Manual Profile Velocity / Profile Acceleration / Drive Mode).

Pure maths in the servo's units: positions in ticks (pulses), times in milliseconds, velocity in
ticks/ms, acceleration in ticks/ms². One Profile Velocity unit (0.229 rev/min) is taken as
1/64 tick/ms and one Profile Acceleration unit (214.577 rev/min²) as 1/4096 tick/ms², which is
exactly what makes the e-Manual's formulas hold:

* velocity-based (Drive Mode bit 2 = 0): ``t1 = 64·V/A``, ``t2 = 64·ΔPos/V``, ``t3 = t1 + t2``;
  triangular when ``t2 <= t1`` (then ``t3 = 128·sqrt(ΔPos/A)``); rectangular when A = 0;
* time-based (bit 2 = 1): V is the travel time t3 (ms) and A the acceleration time t1 (ms),
  t1 limited to t3/2.

A new goal mid-move re-plans from the present position *and velocity* (velocity override).

Owns: :class:`Profile` and the planners. Pure maths: imports nothing of the simulator.
"""

from __future__ import annotations

import math

__all__ = [
    "ACCEL_UNIT",
    "VELOCITY_UNIT",
    "Profile",
    "plan_time_based",
    "plan_velocity_based",
    "rectangular",
    "still",
]

VELOCITY_UNIT = 1.0 / 64.0  # ticks/ms per Profile Velocity unit (0.229 rev/min)
ACCEL_UNIT = 1.0 / 4096.0  # ticks/ms² per Profile Acceleration unit (214.577 rev/min²)

# Moving Status bits 5-4 (profile type)
NONE, RECTANGULAR, TRIANGULAR, TRAPEZOIDAL = 0x00, 0x10, 0x20, 0x30


class Profile:
    """A planned move: constant-acceleration segments starting at ``t0``.

    Parameters
    ----------
    t0 : float
        Start, ms (servo time).
    p0 : float
        Start position, ticks.
    segments : tuple of (duration_ms, v_start, accel)
        Consecutive segments; velocity in ticks/ms, acceleration in ticks/ms².
    goal : float
        Final position, ticks (exactly reached at the end).
    kind : int
        Moving Status profile-type bits (0x30 trapezoid, 0x20 triangle, 0x10 rectangle, 0 none).
    """

    __slots__ = ("duration", "goal", "kind", "p0", "segments", "t0", "t_end")

    def __init__(self, t0: float, p0: float, segments: tuple[tuple[float, float, float], ...],
                 goal: float, kind: int) -> None:
        self.t0 = t0
        self.p0 = p0
        self.segments = segments
        self.goal = goal
        self.kind = kind
        duration = 0.0
        if len(segments) == 1:  # a rectangular move (a re-plan every cycle): no loop
            duration += segments[0][0]
        else:
            for seg in segments:
                duration += seg[0]
        self.duration = duration  # travel time t3, ms
        self.t_end = t0 + duration  # time the goal is reached, ms

    def at(self, t: float) -> tuple[float, float, bool]:
        """(position ticks, velocity ticks/ms, finished) at time ``t`` (ms)."""
        if t >= self.t_end:
            return self.goal, 0.0, True
        tau = t - self.t0
        if tau <= 0.0:
            return self.p0, self.segments[0][1], False  # t < t_end: there is a segment
        p = self.p0
        for dur, v0, a in self.segments:
            if tau < dur:
                return p + v0 * tau + 0.5 * a * tau * tau, v0 + a * tau, False
            p += v0 * dur + 0.5 * a * dur * dur
            tau -= dur
        return self.goal, 0.0, True

    def __repr__(self) -> str:
        return (f"Profile(t0={self.t0}, p0={self.p0}, goal={self.goal}, kind={self.kind:#x}, "
                f"duration={self.duration})")


_new_profile = object.__new__


def rectangular(t0: float, p0: float, duration: float, v: float, goal: float) -> Profile:
    """``Profile(t0, p0, ((duration, v, 0.0),), goal, RECTANGULAR)``, the same object built
    without the call to ``__init__`` (a Sync Write re-plans every servo with one of these)."""
    p = _new_profile(Profile)
    p.t0, p.p0, p.segments, p.goal, p.kind = t0, p0, ((duration, v, 0.0),), goal, RECTANGULAR
    p.duration = d = 0.0 + duration  # as __init__ sums it
    p.t_end = t0 + d
    return p


def still(t0: float, p: float) -> Profile:
    """A profile that holds position ``p`` (ticks) from ``t0`` (ms)."""
    return Profile(t0, p, (), p, NONE)


def _sign(x: float) -> float:
    return 1.0 if x >= 0.0 else -1.0


def plan_velocity_based(t0: float, p0: float, v0: float, goal: float, vmax: float,
                        acc: float) -> Profile:
    """Velocity-based profile from (p0 ticks, v0 ticks/ms) at t0 (ms) to rest at ``goal`` (ticks).

    ``vmax`` (ticks/ms, > 0) is the profile velocity, ``acc`` (ticks/ms², >= 0) the profile
    acceleration; ``acc == 0`` is a rectangular profile (infinite acceleration).
    """
    segs: list[tuple[float, float, float]] = []
    p = p0
    if acc <= 0.0:
        d = goal - p0
        if d == 0.0:
            return still(t0, goal)
        return Profile(t0, p0, ((abs(d) / vmax, _sign(d) * vmax, 0.0),), goal, RECTANGULAR)
    d = goal - p
    stop = v0 * abs(v0) / (2.0 * acc)  # signed distance to stop from v0
    if v0 != 0.0 and (_sign(v0) != _sign(d) or abs(stop) > abs(d) or d == 0.0):
        # cannot head for the goal yet: stop first, then plan from rest
        dur = abs(v0) / acc
        segs.append((dur, v0, -_sign(v0) * acc))
        p += stop
        v0 = 0.0
        d = goal - p
    if d == 0.0 and v0 == 0.0:
        if not segs:
            return still(t0, goal)
        return Profile(t0, p0, tuple(segs), goal, TRIANGULAR)
    s = _sign(d)
    dist = abs(d)
    u0 = abs(v0)
    if u0 > vmax:
        # above the (new) profile velocity: slow down to it first
        dur = (u0 - vmax) / acc
        segs.append((dur, s * u0, -s * acc))
        dist -= (u0 * u0 - vmax * vmax) / (2.0 * acc)
        u0 = vmax
    vp2 = acc * dist + 0.5 * u0 * u0
    if vp2 >= vmax * vmax:
        vp, kind = vmax, TRAPEZOIDAL
    else:
        vp, kind = math.sqrt(vp2), TRIANGULAR
    if vp > u0:
        segs.append(((vp - u0) / acc, s * u0, s * acc))
    cruise = dist - (vp * vp - u0 * u0) / (2.0 * acc) - vp * vp / (2.0 * acc)
    if kind == TRAPEZOIDAL and cruise > 0.0:
        segs.append((cruise / vp, s * vp, 0.0))
    segs.append((vp / acc, s * vp, -s * acc))
    return Profile(t0, p0, tuple(segs), goal, kind)


def plan_time_based(t0: float, p0: float, v0: float, goal: float, t3: float,
                    t1: float) -> Profile:
    """Time-based profile: reach ``goal`` (ticks) at rest ``t3`` ms after ``t0`` (ms).

    ``t1`` (ms) is the acceleration (and deceleration) time, limited to ``t3 / 2``; the start
    velocity ``v0`` (ticks/ms) is kept continuous. ``t1 == 0`` gives a rectangular profile.
    """
    t1 = min(t1, 0.5 * t3)
    d = goal - p0
    if t1 <= 0.0:
        if d == 0.0:
            return still(t0, goal)
        return Profile(t0, p0, ((t3, d / t3, 0.0),), goal, RECTANGULAR)
    vp = (d - 0.5 * v0 * t1) / (t3 - t1)
    segs = [(t1, v0, (vp - v0) / t1)]
    if t3 - 2.0 * t1 > 0.0:
        segs.append((t3 - 2.0 * t1, vp, 0.0))
    segs.append((t1, vp, -vp / t1))
    kind = TRIANGULAR if t3 - 2.0 * t1 <= 0.0 else TRAPEZOIDAL
    return Profile(t0, p0, tuple(segs), goal, kind)
