"""Motion sources: what the control cycle plays, one period at a time, behind one protocol.

- :class:`PlannedSource`: a planned :class:`~gimbalctl.planning.trajectory.Trajectory`,
  sample by sample from ticks validated before the first byte, then its final pose held until
  the servos are within the tolerance (or the settle timeout raises);
- :class:`TargetSource`: an online target (Ruckig, latest wins), to joint angles at rest;
- :class:`RateSource`: joint rates of a camera angular velocity, with a dead-man time after
  which it brakes to rest;
- :class:`HoldSource`: braking to rest and holding (``stop()``, the end of every other source).

A switch starts the new source from the commanded state of the old one (position, velocity,
acceleration: :class:`Commanded`), so nothing stops or jolts at a switch. The online sources
share one :class:`~.motion.JointMotion` (its state *is* the commanded state); a planned move
started while the joints move is entered through a jerk-limited join (:mod:`.join`).

Owns :class:`Commanded`, :class:`MotionSource`, :class:`TickScale`, the four sources and
:class:`PlannedMove` (a planned source posted to the cycle, with its report).
Imports numpy, the planning geometry and trajectory, the error tree and the control wing's
motion, join and rates modules; no bus, no clock, no threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from gimbalctl.control.join import join_path
from gimbalctl.control.motion import Commanded, JointMotion, MotionStep
from gimbalctl.control.rates import joint_rates
from gimbalctl.control.report import MoveReport
from gimbalctl.errors import ServoError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.trajectory import Trajectory

__all__ = [
    "Commanded",
    "HoldSource",
    "MotionSource",
    "PlannedMove",
    "PlannedSource",
    "RateSource",
    "TargetSource",
    "TickScale",
]

#: Called after every streamed sample of a planned move with (sample index, its time s,
#: present ticks as an int64 array).
StepCallback = Callable[[int, float, NDArray[np.int64]], None]


class TickScale:
    """Joint angles (rad) -> goal ticks of the three servos, unrolled (the tick formula,
    tick = zero_tick + direction · angle · ticks/rad, rounded half to even)."""

    def __init__(self, zero: list[float], scale: list[float]) -> None:
        self.zero, self.scale = zero, scale  # ticks, ticks/rad (direction included)

    def exact(self, q: list[float]) -> list[float]:
        """The unrounded ticks of joint angles ``q`` (rad)."""
        (z0, z1, z2), (k0, k1, k2), (g0, g1, g2) = self.zero, self.scale, q
        return [z0 + k0 * g0, z1 + k1 * g1, z2 + k2 * g2]

    def ticks(self, q: list[float]) -> list[int]:
        """The goal ticks of joint angles ``q`` (rad)."""
        e0, e1, e2 = self.exact(q)
        return [round(e0), round(e1), round(e2)]


class MotionSource(Protocol):
    """What the cycle asks of a source each period.

    ``mode`` names it (``planned``, ``target``, ``rate``, ``stopping``, ``idle``); ``goal`` is
    the commanded joint angles (rad) of the last :meth:`advance`; ``finished`` says it reached
    what it was asked (the cycle then holds); ``limited`` flags joints braked at a range end.
    """

    finished: bool
    limited: tuple[bool, bool, bool]
    notice: tuple[str, str] | None  # an event (kind, text) to publish once, else None

    @property
    def mode(self) -> str:
        """What the source does now (read by other threads at any time)."""

    @property
    def goal(self) -> list[float]:
        """The commanded joint angles of the last :meth:`advance`, rad."""

    @property
    def prechecked(self) -> bool:
        """The last sample was checked before the move began (a planned sample)."""

    @property
    def velocity(self) -> list[float]:
        """The commanded joint velocities of the last sample, rad/s."""

    def start(self, state: Commanded, now: float) -> None:
        """Begin from the commanded ``state`` at time ``now`` (s)."""

    def advance(self, now: float) -> list[int]:
        """The goal ticks of this cycle (and :attr:`goal`, rad), at time ``now`` (s)."""

    def observe(self, present: list[int], now: float) -> None:
        """The present ticks read back this cycle (raises on a settle timeout)."""

    def state(self) -> Commanded:
        """The commanded state after the last :meth:`advance`."""


class OnlineSource:
    """Shared parts of the sources driven by the online generator: its state *is* the
    commanded state (:attr:`goal`, :attr:`velocity` are the motion's)."""

    prechecked = False
    finished = False  # (a rate or a hold never finishes; a target says when it has)

    def __init__(self, motion: JointMotion, scale: TickScale) -> None:
        self.motion, self.scale = motion, scale
        self.limited: tuple[bool, bool, bool] = (False, False, False)
        self.notice: tuple[str, str] | None = None
        """An event (kind, text) the last advance wants published, else None."""

    def start(self, state: Commanded, now: float) -> None:
        motion = self.motion
        if state.position is not motion.position:  # from a planned move: continue its state
            motion.set_state(state.position, state.velocity, state.acceleration)

    @property
    def goal(self) -> list[float]:
        return self.motion.position  # (each step's position: MotionStep.position)

    @property
    def velocity(self) -> list[float]:
        return self.motion.velocity

    def _take(self, step: MotionStep) -> list[int]:
        self.limited = step.limited
        return self.scale.ticks(step.position)

    def observe(self, present: list[int], now: float) -> None:
        return None

    def state(self) -> Commanded:
        m = self.motion
        return Commanded(m.position, m.velocity, m.acceleration)


class TargetSource(OnlineSource):
    """Go to joint angles ``target`` (rad, at rest), time-optimal under every limit."""

    mode = "target"

    def __init__(
        self, motion: JointMotion, scale: TickScale, target: list[float], generation: int
    ) -> None:
        super().__init__(motion, scale)
        self.target, self.generation = target, generation

    def retarget(self, target: list[float], generation: int) -> None:
        """Go to ``target`` (joint angles, rad) instead, from where the motion is (the cycle
        advances at once: :attr:`finished` is that advance's)."""
        self.target, self.generation = target, generation

    def advance(self, now: float) -> list[int]:
        step = self.motion.to_position(self.target)
        self.finished = step.finished and self.motion.at_rest
        return self._take(step)


class RateSource(OnlineSource):
    """Turn the camera at ``omega`` (rad/s) about ``frame``'s axes until ``deadline`` (s, the
    dead-man time), then brake to rest (:attr:`mode` becomes ``stopping``)."""

    mode = "rate"

    def __init__(
        self,
        motion: JointMotion,
        scale: TickScale,
        geometry: GimbalGeometry,
        omega: NDArray[np.float64],
        frame: str,
        deadline: float,
    ) -> None:
        super().__init__(motion, scale)
        self.geometry, self.omega, self.frame, self.deadline = geometry, omega, frame, deadline

    def advance(self, now: float) -> list[int]:
        motion = self.motion
        if self.mode == "rate" and now > self.deadline:  # (the mode: rate until expired)
            self.mode = "stopping"
            self.notice = ("stop", "rate input stopped (dead-man): braking to rest")
        if self.mode != "rate":
            step = motion.at_rate([0.0, 0.0, 0.0])
            if motion.at_rest:
                self.mode = "idle"
            return self._take(step)
        rates = joint_rates(self.geometry, np.array(motion.position), self.omega, self.frame)
        return self._take(motion.at_rate(rates.tolist()))


class HoldSource(OnlineSource):
    """Brake to rest (jerk-limited) and hold there: ``stopping``, then ``idle`` once at rest."""

    @property
    def mode(self) -> str:
        return "idle" if self.motion.at_rest else "stopping"

    def advance(self, now: float) -> list[int]:
        return self._take(self.motion.at_rate([0.0, 0.0, 0.0]))


class PlannedSource:
    """Play a planned trajectory sample by sample, then hold its final pose until every joint
    is within ``tolerance_ticks`` (raises ServoError ``settle_timeout_s`` after the last
    sample).

    Parameters
    ----------
    traj : Trajectory
        The planned move (sampled at the cycle's period).
    ticks : (N, 3) int64 array
        Its goal ticks, validated against the servos' ranges before anything moved.
    scale : TickScale
        For the samples of a join (entering the move while the joints move).
    geometry : GimbalGeometry
        Limits and ranges of the join.
    tolerance_ticks : list of 3 floats
        Arrival tolerance per joint, ticks.
    settle_timeout_s : float
        Wait for the final pose after the last sample, s.
    ranges : (lower, upper) lists of 3 floats
        The joints' ranges a join must stay in, rad.
    servo_ids : tuple of int
        The servos of the joints, for the settle timeout's message.
    camera_cap : float or None
        Camera speed cap of a join, rad/s.
    on_step : callable or None
        Called after every streamed sample with (index, time s, present ticks array).
    """

    mode = "planned"
    velocity: list[float]
    """The commanded joint velocities of the last sample, rad/s (set by :meth:`advance`)."""
    _previous: list[int] | None
    """The goal ticks written the cycle before the last :meth:`advance`, if any (set by it)."""

    def __init__(
        self,
        traj: Trajectory,
        ticks: NDArray[np.int64],
        scale: TickScale,
        geometry: GimbalGeometry,
        *,
        tolerance_ticks: list[float],
        settle_timeout_s: float,
        ranges: tuple[list[float], list[float]],
        servo_ids: tuple[int, ...],
        camera_cap: float | None = None,
        on_step: StepCallback | None = None,
    ) -> None:
        self.traj, self.scale, self.geometry = traj, scale, geometry
        self.goals: list[list[int]] = ticks.tolist()
        self.joints: list[list[float]] = traj.joints.tolist()
        self.velocities: list[list[float]] = traj.velocities.tolist()
        self.last = len(self.goals) - 1  # the index of the final sample
        self.times: list[float] = traj.t.tolist()
        self.tolerance_ticks, self.settle_timeout_s = tolerance_ticks, settle_timeout_s
        self.ranges, self.camera_cap, self.servo_ids = ranges, camera_cap, servo_ids
        self.on_step = on_step
        self.report = MoveReport(planned_duration_s=traj.duration)
        # (read by other threads from the switch to the first advance: cycle.source.goal)
        self.goal: list[float] = self.joints[0]
        self.finished = False
        self.limited: tuple[bool, bool, bool] = (False, False, False)
        self.index = -1  # the trajectory sample last played (-1: none yet)
        self.join: list[Commanded] = []  # join samples still to play (set by start)
        # the join sample the last advance played; None when it played a sample of the
        # trajectory, checked before the move began (and before the first advance: a Ctrl-C
        # between the switch and it asks state() of the plan's start)
        self.join_state: Commanded | None = None
        self.deadline = math.inf
        self._lag = [0, 0, 0]
        self._sent: list[int] | None = None  # the goal ticks written last cycle, if any
        self.notice: tuple[str, str] | None = None

    @property
    def step(self) -> int:
        """The trajectory sample the move is at (0 before the first)."""
        return max(self.index, 0)

    @property
    def prechecked(self) -> bool:
        """The last sample was checked before the move began (not a join sample)."""
        return self.join_state is None

    def start(self, state: Commanded, now: float) -> None:
        here, start = self.scale.exact(state.position), self.scale.exact(self.joints[0])
        (p0, p1, p2), (q0, q1, q2) = here, start  # unrounded ticks
        if state.at_rest and max(abs(p0 - q0), abs(p1 - q1), abs(p2 - q2)) <= 1.0:
            return  # at rest within a tick of where the plan starts: played as it is
        # moving, or at rest elsewhere (the plan was made from a commanded pose the cycle has
        # since left): joined from where the joints are, never a jump
        self.join, first = join_path(self.traj, state, self.geometry, self.ranges, self.camera_cap)
        self.index = first  # the join ends at this sample; the next one is played after it

    def advance(self, now: float) -> list[int]:
        self.join_state = row = self.join.pop(0) if self.join else None
        if row is not None:
            self.goal, self.velocity = row.position, row.velocity
            goal = self.scale.ticks(row.position)
        elif self.index < self.last:
            self.index = index = self.index + 1
            goal, self.goal = self.goals[index], self.joints[index]
            self.velocity = self.velocities[index]
        else:
            goal = self.goals[-1]
            self.goal, self.velocity = self.joints[-1], [0.0, 0.0, 0.0]
            if self.deadline == math.inf:
                self.deadline = now + self.settle_timeout_s
        self._previous, self._sent = self._sent, goal
        return goal

    def observe(self, present: list[int], now: float) -> None:
        if self.join_state is not None:
            return
        index, previous = self.index, self._previous
        if self.deadline == math.inf:  # streaming (not yet holding the final pose)
            self.report.steps = index + 1  # streamed and read back
            # |present - previous goal| per joint, unrolled for 3 joints; none at the first
            # sample of a move played as it is (no goal of this move was written before it)
            if previous is not None:
                (p0, p1, p2), (g0, g1, g2), lag = present, previous, self._lag
                d0, d1, d2 = abs(p0 - g0), abs(p1 - g1), abs(p2 - g2)
                lag[0], lag[1], lag[2] = max(lag[0], d0), max(lag[1], d1), max(lag[2], d2)
            if self.on_step is not None:
                self.on_step(index, self.times[index], np.array(present, dtype=np.int64))
        if index == self.last:
            self._settle(present, now)

    def _settle(self, present: list[int], now: float) -> None:
        # per joint (numpy arrays of 3): |present - final goal| ticks, and in rad
        errors = np.abs(np.subtract(present, self.goals[-1]))
        self.report.final_error = (errors / np.abs(self.scale.scale)).tolist()
        if np.all(errors <= self.tolerance_ticks):
            self.finished = True
            return
        if self.deadline != math.inf and now >= self.deadline:
            worst = int(np.argmax(errors / self.tolerance_ticks))
            raise ServoError(
                f"joint {self.geometry.names[worst]!r} is "
                f"{math.degrees(self.report.final_error[worst]):.2f} deg from its goal "
                f"{self.settle_timeout_s:.1f} s after the move ended",
                servo_id=self.servo_ids[worst],
            )

    @property
    def max_tracking_error(self) -> float:
        """Largest |present - previous goal| seen while streaming, rad."""
        (l0, l1, l2), (k0, k1, k2) = self._lag, self.scale.scale
        return max(l0 / abs(k0), l1 / abs(k1), l2 / abs(k2))

    def state(self) -> Commanded:
        if self.join_state is not None:
            return self.join_state
        k = self.step
        if self.finished or self.deadline != math.inf:
            return Commanded(list(self.joints[-1]), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        v = self.velocities[k]
        if k == 0:
            return Commanded(list(self.joints[0]), list(v), [0.0, 0.0, 0.0])
        period = self.times[k] - self.times[k - 1]
        (v0, v1, v2), (u0, u1, u2) = v, self.velocities[k - 1]
        a = [(v0 - u0) / period, (v1 - u1) / period, (v2 - u2) / period]
        return Commanded(list(self.joints[k]), list(v), a)


class PlannedMove:
    """A planned move handed to the cycle: ``report`` fills as it plays; ``done`` once it
    ended (at its goal, stopped, replaced or on a fault: ``error``)."""

    def __init__(self, source: PlannedSource) -> None:
        self.source, self.report = source, source.report
        self.done = False
        self.error: BaseException | None = None
