"""Online, jerk-limited motion of the three joints with Ruckig, one control cycle at a time.

Every cycle Ruckig (the community version, PyPI ``ruckig``) takes each joint's present
commanded state (position rad, velocity rad/s, acceleration rad/s²) to the wanted one under
each joint's speed, acceleration and jerk limit:

- **position** (:meth:`JointMotion.to_position`): to joint targets at rest, time-optimal and
  time-synchronised (the joints arrive together); a target change mid-motion starts from the
  present state, so velocity and acceleration never jump;
- **velocity** (:meth:`JointMotion.at_rate`): to joint rates (rate mode, stop, dead-man), each
  joint on its own (no synchronisation, so a braking joint is never slowed down by another).

The community version has no position limits, so the ranges are kept here. A position
trajectory that would leave a range (possible when a fast move is retargeted behind it) is not
started: the joints brake that cycle and the trajectory is tried again the next one.
Ruckig's own ``Trajectory.position_extrema`` misses extrema inside a segment (pantor/ruckig#215;
it reports 0.457 for a trajectory that reaches 0.499), so :func:`extrema` computes them from
the profiles' segments. In velocity mode each joint is braked one cycle before its braking
distance (under its jerk and acceleration limits, from the state after this cycle) would
reach its range's end, and that joint is reported as limited.

Owns :class:`JointMotion`, :class:`MotionStep` and :func:`extrema`. Imports numpy, ruckig and
the error tree only (no bus, no rotations); the online sources (:mod:`.sources`) drive it.

Camera speed: with a cap (``camera_cap``, rad/s) the joints' speed limits of each position
cycle are shared out of the cap (:func:`speed_shares`): every joint keeps at least its present
speed and the rest of the cap goes to the joints in proportion to the distance each still has
to go, so the joint speeds never add up to more than the cap, and since the camera's angular
velocity is the sum of the joints' unit axes times their speeds, |ω| ≤ Σ|q̇ᵢ| ≤ cap in every
cycle, across retargets too. Velocity cycles (rates) change all joints' speeds in proportion
(phase synchronisation), so a rate between two capped rates stays capped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
    Trajectory,
)

from gimbalctl.errors import PlanError

__all__ = ["Commanded", "JointMotion", "MotionStep", "extrema", "speed_shares"]

REST_TOL = 1e-9
"""A joint is at rest when |velocity| (rad/s) and |acceleration| (rad/s²) are below this."""

_DOFS = 3


class Commanded(NamedTuple):
    """The commanded state of the three joints: ``position`` (rad), ``velocity`` (rad/s),
    ``acceleration`` (rad/s²), each a list of 3 floats."""

    position: list[float]
    velocity: list[float]
    acceleration: list[float]

    @property
    def at_rest(self) -> bool:
        """Velocity and acceleration are (numerically) zero."""
        return not any(abs(x) > 1e-9 for x in (*self.velocity, *self.acceleration))


@dataclass(frozen=True, slots=True)
class MotionStep:
    """The commanded state after one cycle.

    Attributes: ``position`` (rad), ``velocity`` (rad/s), ``acceleration`` (rad/s²), each a
    list of 3 floats; ``finished`` (the wanted state is reached: at the target at rest, or at
    the wanted rates); ``limited`` (per joint: braked at its range's end in velocity mode);
    ``held_back`` (a position trajectory would have left a range, so the joints braked).
    """

    position: list[float]
    velocity: list[float]
    acceleration: list[float]
    finished: bool
    limited: tuple[bool, bool, bool] = (False, False, False)
    held_back: bool = False


SHARE_FLOOR = 1e-6
"""Smallest speed limit a joint is given out of the camera cap, as a fraction of the cap
(Ruckig needs a positive limit); the floors are kept out of the shared rest of the cap."""

SHARE_HORIZON_S = 600.0
"""A joint with a distance d (rad) still to go gets at least d / this (rad/s) out of the cap,
so that no trajectory is longer than Ruckig allows. When the other joints' present speeds
already fill the cap, this floor is what the sum of the joints' speeds may exceed it by: at
most 3π / 600 rad/s (0.9 °/s), under the limit guard's 1 % slack of a cap above 90 °/s."""


def speed_shares(
    cap: float,
    max_speeds: list[float],
    max_jerks: list[float],
    velocity: list[float],
    acceleration: list[float],
    position: list[float],
    target: list[float],
) -> list[float]:
    """Per-joint speed limits (rad/s) whose sum is at most ``cap`` (rad/s): each joint keeps
    the speed it reaches anyway (its |``velocity``| carried on by its ``acceleration`` until
    the jerk limit ``max_jerks`` has brought that to zero), the rest of the cap is shared in
    proportion to |``target`` - ``position``| (rad), and no joint exceeds ``max_speeds``."""
    # unrolled for 3 joints: this runs every position cycle with a cap
    (v0, v1, v2), (a0, a1, a2), (j0, j1, j2) = velocity, acceleration, max_jerks
    (t0, t1, t2), (p0, p1, p2) = target, position
    n0, n1, n2 = abs(t0 - p0), abs(t1 - p1), abs(t2 - p2)
    # a joint with somewhere to go gets at least a speed that gets it there within
    # SHARE_HORIZON_S (Ruckig refuses trajectories longer than about two hours)
    least = SHARE_FLOOR * cap
    f0 = max(least, n0 / SHARE_HORIZON_S)
    f1 = max(least, n1 / SHARE_HORIZON_S)
    f2 = max(least, n2 / SHARE_HORIZON_S)
    r0 = max(abs(v0), abs(v0 + a0 * abs(a0) / (2.0 * j0)))
    r1 = max(abs(v1), abs(v1 + a1 * abs(a1) / (2.0 * j1)))
    r2 = max(abs(v2), abs(v2 + a2 * abs(a2) / (2.0 * j2)))
    s0, s1, s2 = max_speeds
    spare = cap - f0 - f1 - f2 - r0 - r1 - r2
    if spare > 0.0:  # the shares add up to the cap: reserve + floor + a part of the rest
        total = n0 + n1 + n2
        if total > 1e-12:  # rad; below it spare / total could overflow (inf * 0 is NaN)
            k = spare / total
            return [min(s0, r0 + f0 + k * n0), min(s1, r1 + f1 + k * n1), min(s2, r2 + f2 + k * n2)]
        third = spare / 3.0
        return [min(s0, r0 + f0 + third), min(s1, r1 + f1 + third), min(s2, r2 + f2 + third)]
    # the present speeds fill the cap: no joint may go faster than it does now
    return [min(s0, max(f0, r0)), min(s1, max(f1, r1)), min(s2, max(f2, r2))]


def _segment_extrema(
    p0: float, v0: float, a0: float, jerk: float, duration: float, lo: float, hi: float
) -> tuple[float, float]:
    """(lo, hi) widened by the positions of one constant-jerk segment at its ends and where
    its velocity v0 + a0 t + jerk t²/2 crosses zero inside (0, duration)."""
    times = [duration]
    if abs(jerk) > 1e-12:
        disc = a0 * a0 - 2.0 * jerk * v0
        if disc >= 0.0:
            root = math.sqrt(disc)
            times += [(-a0 + root) / jerk, (-a0 - root) / jerk]
    elif abs(a0) > 1e-12:
        times.append(-v0 / a0)
    for t in times:
        if 0.0 < t <= duration:
            p = p0 + t * (v0 + t * (a0 / 2.0 + t * jerk / 6.0))
            lo, hi = min(lo, p), max(hi, p)
    return lo, hi


def extrema(traj: Trajectory) -> tuple[list[float], list[float]]:
    """Lowest and highest position (rad) each joint reaches along a Ruckig ``traj``, from its
    profiles' segments (brake pre-trajectory and the seven jerk-constant phases)."""
    lows: list[float] = []
    highs: list[float] = []
    for profile in traj.profiles[0]:  # each attribute read copies: read every list once
        brake = profile.brake
        parts = [(profile.t, profile.j, profile.p, profile.v, profile.a)]
        if brake.duration > 0:
            parts.insert(0, (brake.t, brake.j, brake.p, brake.v, brake.a))
        lo = hi = parts[0][2][0]
        for times, jerks, ps, vs, accs in parts:
            for k, (t, j) in enumerate(zip(times, jerks, strict=False)):
                if t > 0:
                    lo, hi = _segment_extrema(ps[k], vs[k], accs[k], j, t, lo, hi)
        lows.append(lo)
        highs.append(hi)
    return lows, highs


class JointMotion:
    """The online trajectory generator of the three joints.

    Parameters
    ----------
    period : float
        Control cycle, s.
    max_speeds, max_accels, max_jerks : sequence of 3 floats
        Per-joint limits, rad/s, rad/s², rad/s³.
    lower, upper : sequence of 3 floats
        The range each commanded position must stay in, rad (±inf for a continuous joint).
    camera_cap : float or None
        Cap on the sum of the joints' speeds in position cycles, rad/s (see the module
        docstring), or None.
    """

    def __init__(
        self,
        period: float,
        max_speeds: list[float],
        max_accels: list[float],
        max_jerks: list[float],
        lower: list[float],
        upper: list[float],
        camera_cap: float | None = None,
    ) -> None:
        self.period = period
        self.camera_cap = camera_cap
        self.lower, self.upper = list(lower), list(upper)
        self.max_speeds = list(max_speeds)
        self.max_jerks = list(max_jerks)
        self._otg = Ruckig(_DOFS, period)
        self._offline = Ruckig(_DOFS)
        self._inp = self._input(max_speeds, max_accels, max_jerks)
        self._brake_inp = self._input(max_speeds, max_accels, max_jerks)
        self._brake_inp.control_interface = ControlInterface.Velocity
        self._brake_inp.synchronization = Synchronization.No
        self._brake_inp.target_velocity = [0.0] * _DOFS
        self._out = OutputParameter(_DOFS)
        self._brake_traj = Trajectory(_DOFS)
        self.position = [0.0] * _DOFS
        self.velocity = [0.0] * _DOFS
        self.acceleration = [0.0] * _DOFS
        self._position_mode = False  # _inp holds the position-mode settings of to_position

    @staticmethod
    def _input(speeds: list[float], accels: list[float], jerks: list[float]) -> InputParameter:
        inp = InputParameter(_DOFS)
        inp.max_velocity = list(speeds)
        inp.max_acceleration = list(accels)
        inp.max_jerk = list(jerks)
        return inp

    def reset(self, position: list[float]) -> None:
        """Start from rest at ``position``, rad."""
        self.position = [float(p) for p in position]
        self.velocity = [0.0] * _DOFS
        self.acceleration = [0.0] * _DOFS

    def set_state(
        self, position: list[float], velocity: list[float], acceleration: list[float]
    ) -> None:
        """Continue from this commanded state (rad, rad/s, rad/s²), e.g. where a planned move
        was when a target replaced it."""
        self.position = [float(p) for p in position]
        self.velocity = [float(v) for v in velocity]
        self.acceleration = [float(a) for a in acceleration]

    @property
    def at_rest(self) -> bool:
        """Every joint's commanded velocity and acceleration are (numerically) zero."""
        (v0, v1, v2), (a0, a1, a2) = self.velocity, self.acceleration
        return (
            abs(v0) < REST_TOL
            and abs(v1) < REST_TOL
            and abs(v2) < REST_TOL
            and abs(a0) < REST_TOL
            and abs(a1) < REST_TOL
            and abs(a2) < REST_TOL
        )

    def _update(self) -> Result:
        inp, out = self._inp, self._out
        inp.current_position = self.position
        inp.current_velocity = self.velocity
        inp.current_acceleration = self.acceleration
        try:
            result = self._otg.update(inp, out)
        except (RuckigError, ValueError):  # ValueError: a code the binding has no name for
            result = Result.Error
        if result not in (Result.Working, Result.Finished) and (
            inp.synchronization != Synchronization.No
        ):
            # Ruckig's time synchronisation can fail numerically on some states (seen with
            # the camera cap's per-cycle limits): each joint on its own, inside the same
            # limits, instead; they then arrive at slightly different times
            synchronization, inp.synchronization = inp.synchronization, Synchronization.No
            try:
                result = self._otg.update(inp, out)
            except (RuckigError, ValueError):
                result = Result.Error
            finally:
                inp.synchronization = synchronization
        if result not in (Result.Working, Result.Finished):
            raise PlanError(
                f"online trajectory generation failed ({result.name}) from joints "
                f"{np.round(self.position, 6).tolist()} rad, velocities "
                f"{np.round(self.velocity, 6).tolist()} rad/s"
            )
        return result

    def _commit(self, finished: bool, **flags: object) -> MotionStep:
        out = self._out
        self.position = list(out.new_position)
        self.velocity = list(out.new_velocity)
        self.acceleration = list(out.new_acceleration)
        return MotionStep(self.position, self.velocity, self.acceleration, finished, **flags)  # type: ignore[arg-type]

    def to_position(self, target: list[float]) -> MotionStep:
        """One cycle toward joint ``target`` (rad, at rest), synchronised, inside the ranges
        (see the module docstring for a retarget that would overshoot a range)."""
        inp = self._inp
        if not self._position_mode:  # set once, until at_rate changes them
            inp.control_interface = ControlInterface.Position
            inp.synchronization = Synchronization.Time
            inp.target_velocity = [0.0] * _DOFS
            inp.target_acceleration = [0.0] * _DOFS
            self._position_mode = True
        inp.target_position = target
        if self.camera_cap is not None:
            inp.max_velocity = speed_shares(
                self.camera_cap,
                self.max_speeds,
                self.max_jerks,
                self.velocity,
                self.acceleration,
                self.position,
                target,
            )
        result = self._update()
        out = self._out
        if out.new_calculation and self._leaves_range(out.trajectory):
            brake = self.at_rate([0.0] * _DOFS)
            return replace(brake, finished=False, held_back=True)  # not at the target
        return self._commit(result == Result.Finished)

    def _leaves_range(self, traj: Trajectory) -> bool:
        # no joint can move further than its top speed times the duration: when that keeps
        # every joint inside, the exact extrema are not needed (the usual case when tracking)
        reach = traj.duration
        for p, v, vmax, low, up in zip(
            self.position, self.velocity, self.max_speeds, self.lower, self.upper, strict=True
        ):
            far = max(vmax, abs(v)) * reach
            if not (low <= p - far and p + far <= up):
                break
        else:
            return False
        lows, highs = extrema(traj)
        return any(self._further_out(lows, highs, self.position, 1e-12))

    def _further_out(
        self, lows: list[float], highs: list[float], at: list[float], tol: float = 0.0
    ) -> list[bool]:
        """Per joint: does a motion from ``at`` (rad) that reaches ``lows`` .. ``highs`` (rad)
        pass its range's end by more than ``tol`` (rad)? A joint already beyond an end
        (braked there from a state that could not stop inside) may come back: only going
        further out than it is counts."""
        return [
            lo < min(low, p) - tol or hi > max(up, p) + tol
            for lo, hi, low, up, p in zip(lows, highs, self.lower, self.upper, at, strict=True)
        ]

    def at_rate(self, rates: list[float], *, held_back: bool = False) -> MotionStep:
        """One cycle toward joint ``rates`` (rad/s, each within its speed limit), braking any
        joint whose stopping point would otherwise pass its range's end."""
        for k, (rate, limit) in enumerate(zip(rates, self.max_speeds, strict=True)):
            if not abs(rate) <= limit * (1.0 + 1e-9):  # Ruckig would go beyond max_velocity
                raise PlanError(f"joint {k}: rate {rate!r} rad/s beyond its speed limit {limit!r}")
        wanted = list(rates)
        braking = not any(wanted)
        if braking and self.at_rest:  # holding still: nothing to compute
            return MotionStep(self.position, self.velocity, self.acceleration, True)
        inp = self._inp
        self._position_mode = False
        inp.control_interface = ControlInterface.Velocity
        # capped: the joints' rates change in proportion, so the camera's stays under the cap;
        # a brake to rest is each joint's own time-optimal stop (never stretched by another
        # joint, so that a stop planned to land on a range's end does)
        phase = self.camera_cap is not None and not braking
        inp.synchronization = Synchronization.Phase if phase else Synchronization.No
        inp.target_acceleration = [0.0] * _DOFS
        limited = [False] * _DOFS
        while True:
            inp.target_velocity = wanted
            result = self._update()
            late = [] if braking else self._overrun(limited)  # a brake is the stop itself
            if not late:
                break
            for k in late:
                wanted[k] = 0.0
                limited[k] = True
            # a joint braking for its range's end brakes on its own, as _overrun planned it
            # (phase synchronisation would stretch its stop to the other joints' changes)
            inp.synchronization = Synchronization.No
        finished = result == Result.Finished
        return self._commit(finished, limited=tuple(limited), held_back=held_back)

    def _overrun(self, limited: list[bool]) -> list[int]:
        """Joints (not yet braked) whose time-optimal stop from the state after this cycle
        would end outside their range, further out than they are."""
        out, brake = self._out, self._brake_inp
        if all(math.isinf(lo) for lo in self.lower) and all(math.isinf(u) for u in self.upper):
            return []
        brake.current_position = list(out.new_position)
        brake.current_velocity = list(out.new_velocity)
        brake.current_acceleration = list(out.new_acceleration)
        if self._offline.calculate(brake, self._brake_traj) not in (
            Result.Working,
            Result.Finished,
        ):
            return [k for k in range(_DOFS) if not limited[k]]
        lows, highs = extrema(self._brake_traj)
        out_of_range = self._further_out(lows, highs, list(out.new_position))
        return [k for k in range(_DOFS) if not limited[k] and out_of_range[k]]
