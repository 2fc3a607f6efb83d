"""Live control: targets and rates that change at any time, played by the control cycle.

::

    with gimbal.live() as live:                       # the cycle runs in a background thread
        live.set_target((0.5, -0.2, 0.0))             # yaw, pitch, roll rad; returns at once
        live.set_target((30, -10, 0), degrees=True)   # latest wins, retargets mid-move
        live.wait(5.0)                                # True once within the position tolerance
        live.set_rate((0, 0, 0.3), frame="base")      # rad/s; stops 0.2 s after the last call
        live.look_at([2.0, 1.0, 0.5])                 # a target: camera x axis at the point
        gimbal.move_to((0.3, 0, 0), duration=2)       # a planned move replaces the live target
        print(live.state().joints)

:class:`LiveControl` is a client of the gimbal's :class:`~.cycle.ControlCycle`, like every
other front end: it validates each call (a bad or unreachable target raises here and the
motion carries on to the last valid one), posts it to the cycle's latest-wins slot and reads
the cycle's snapshot (:meth:`LiveControl.state`). With ``thread=False`` the caller runs the
cycles with :meth:`LiveControl.step` (tests, on the simulator's virtual clock).

Faults: an error in a cycle stops every servo where it is, disarms the Bus Watchdog, ends the
loop and is raised to the caller on its next call (``set_*``, ``stop``, ``wait``, ``step``,
``close``); :meth:`LiveControl.state` carries its text. A process that dies in live mode
stops writing, so the armed Bus Watchdog stops the servos.

Owns :class:`LiveControl` and :data:`DEAD_MAN_S`. Imports the cycle, the planning geometry,
IK, FK and look-at, the orientation inputs, the error tree and the live state; must not import
``Gimbal``, the file formats, the CLI or the simulator.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.control.cycle import ControlCycle
from gimbalctl.control.rates import FRAMES
from gimbalctl.control.state import LiveState
from gimbalctl.errors import InputError, LimitError
from gimbalctl.planning.kinematics import fk, ik_one
from gimbalctl.planning.lookat import look_at as look_at_quaternion
from gimbalctl.rotation.inputs import angular_velocity as rate_input
from gimbalctl.rotation.inputs import as_xyzw
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["DEAD_MAN_S", "LiveControl"]

log = logging.getLogger(__name__)

DEAD_MAN_S = 0.2
"""Default dead-man timeout of rate mode, s: no new rate for this long -> brake to rest."""


class LiveControl:
    """Live (online) control of a connected gimbal; make one with ``Gimbal.live()``.

    Parameters
    ----------
    cycle : ControlCycle
        The gimbal's control cycle; a session is opened on it (watchdog armed, commanded
        state at the present positions) and closed by :meth:`close`.
    thread : bool
        Run the cycles in a background thread (default); False: the caller calls :meth:`step`.
    on_close : callable or None
        Called once when live control has been closed (``Gimbal`` forgets it then).
    """

    def __init__(
        self,
        cycle: ControlCycle,
        *,
        thread: bool = True,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.cycle = cycle
        self.geometry, self.servo_map, self.clock = cycle.geometry, cycle.servo_map, cycle.clock
        self.lower, self.upper = cycle.lower, cycle.upper
        self._on_close = on_close
        self._closed = False
        cycle.begin()
        cycle.live = True
        if thread:
            cycle.start_thread()

    # -- commands (any thread) -----------------------------------------------------------------

    @property
    def generation(self) -> int:
        """Counts the targets accepted by :meth:`set_target` / :meth:`set_joint_target`."""
        return self.cycle.generation

    def set_target(self, orientation: Quaternion | ArrayLike, *, degrees: bool = False) -> None:
        """Go to ``orientation`` (a Quaternion, or yaw, pitch, roll of intrinsic ZYX in rad, or
        degrees with ``degrees=True``) from wherever the gimbal is, as fast as the limits
        allow; returns at once. Latest wins. Raises InputError (bad value) or LimitError (no
        joint solution in range) here, and the motion carries on to the last valid target."""
        self._check()
        xyzw = as_xyzw(orientation, degrees=degrees, where="set_target")
        joints = ik_one(self.geometry, xyzw, self.cycle.source.goal)  # nearest the commanded
        self._post("target", self._in_range(joints, "set_target"))

    def set_joint_target(self, joints_rad: ArrayLike) -> None:
        """Go to the joint angles ``joints_rad`` (3,) rad; as :meth:`set_target`."""
        self._check()
        joints = np.asarray(joints_rad, dtype=float)
        values = joints.tolist()  # floats: cheaper than numpy scalars from here on
        if joints.shape != (3,) or not all(math.isfinite(a) for a in values):
            raise InputError(
                f"set_joint_target: expected 3 finite joint angles (rad), got {joints_rad!r}"
            )
        self._post("target", self._in_range(values, "set_joint_target"))

    def look_at(self, point: ArrayLike) -> None:
        """Point the camera's x axis at ``point`` (m, base frame), horizon level, as a target
        (:meth:`set_target`). Raises InputError for a bad point (not 3 finite numbers, or the
        origin), LimitError when no joint solution is in range."""
        self._check()
        target = look_at_quaternion(point)
        if not target.single:
            raise InputError(f"look_at: expected one point (x, y, z) in m, got {point!r}")
        self.set_target(target)

    def set_rate(
        self,
        angular_velocity: ArrayLike,
        *,
        frame: str = "camera",
        degrees: bool = False,
        timeout_s: float | None = None,
    ) -> None:
        """Turn the camera at ``angular_velocity`` (rad/s, deg/s with ``degrees``) about the
        ``frame``'s axes (``"camera"``: x forward, z up in the camera; ``"base"``). Dead-man:
        without a new call within ``timeout_s`` (default 0.2 s) the gimbal brakes to rest. A
        rate above ``control.max_camera_speed_deg_s`` is scaled to it (a ``limit`` event);
        the joint rates are scaled down uniformly to the speed limits; a joint about to reach
        its range's end brakes there (``state().at_limit``, a ``limit`` event)."""
        self._check()
        omega = rate_input(angular_velocity, degrees=degrees, where="set_rate")
        if frame not in FRAMES:
            raise InputError(f"set_rate: frame must be one of {FRAMES}, got {frame!r}")
        timeout = DEAD_MAN_S if timeout_s is None else timeout_s
        if not (
            isinstance(timeout, int | float)
            and not isinstance(timeout, bool)
            and math.isfinite(timeout)
            and timeout > 0
        ):
            raise InputError(
                f"set_rate: timeout_s must be a positive number of s, got {timeout_s!r}"
            )
        self._post("rate", (omega, frame, float(timeout)))

    def stop(self) -> None:
        """Brake every joint to rest (jerk-limited) and hold there."""
        self._check()
        self._post("stop", "stop()")

    def wait(self, timeout: float | None = None) -> bool:
        """Wait (on the loop's clock) until the gimbal is at its target at rest, within the
        position tolerance; True if it arrived, False after ``timeout`` s. With
        ``thread=False`` this runs the cycles itself."""
        self._check()
        return self.cycle_until(self._is_arrived, timeout)

    def cycle_until(self, done: Callable[[], bool], timeout: float | None) -> bool:
        """Until ``done()`` (checked after each cycle): True, or False after ``timeout`` s on
        the loop's clock (None: no limit). Runs the cycles itself with ``thread=False``.
        Raises the loop's fault."""
        cycle = self.cycle
        deadline = math.inf if timeout is None else self.clock.now() + timeout
        if not cycle.threaded:
            while not done():
                if self.clock.now() >= deadline:
                    return False
                self.step()
            return True
        with cycle.condition:
            cycle.waiters += 1
            try:
                while not done():
                    self._check()
                    if self.clock.now() >= deadline or not cycle.alive:
                        self._check()
                        return done()
                    cycle.condition.wait(0.05)
            finally:
                cycle.waiters -= 1
        self._check()
        return True

    def state(self) -> LiveState:
        """The latest readback, as a frozen snapshot (thread-safe)."""
        cycle = self.cycle
        with cycle.condition:
            snapshot = cycle.snapshot
            mode, limited = cycle.source.mode, cycle.source.limited
            health, fault = dict(cycle.health), cycle.fault
        assert snapshot is not None  # set by begin()
        t, present, velocity, goal, moving = snapshot
        joints = self.servo_map.to_rad(present)
        return LiveState(
            t=t,
            joints=joints,
            velocities=np.array(velocity),
            goal=np.array(goal),
            orientation=fk(self.geometry, joints),
            moving=moving,
            mode=mode,
            at_limit=limited,
            health=health,
            fault=None if fault is None else str(fault),
            cycles=cycle.cycles,
            late_cycles=cycle.late_cycles,
        )

    # -- the loop ------------------------------------------------------------------------------

    def step(self) -> None:
        """Run one control cycle at its due time (sleeping on the clock until then: instant
        on a virtual clock); only with ``thread=False``. Raises the loop's fault."""
        self._check()
        if self.cycle.threaded:
            raise InputError(
                "step(): this live loop runs in its own thread (use live(thread=False))"
            )
        if self._closed:
            raise InputError("step(): live control is closed")
        try:
            self.cycle.step()
        except Exception:
            self.cycle.fault_delivered = True
            raise

    @property
    def cycles(self) -> int:
        """Control cycles run so far."""
        return self.cycle.cycles

    @property
    def late_cycles(self) -> int:
        """Cycles that started more than one period after they were due."""
        return self.cycle.late_cycles

    @property
    def watchdog_rearms(self) -> int:
        """Re-arms of the Bus Watchdog after a stall inside a cycle."""
        return self.cycle.watchdog_rearms

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run or the loop has stopped on a fault."""
        return self._closed or self.cycle.fault is not None

    def close(self) -> None:
        """Brake to rest (jerk-limited), hold, end the loop and its thread, disarm the Bus
        Watchdog and hand the bus back. Raises a fault of the loop not yet raised to the
        caller; a second Ctrl-C while braking stops the servos at once."""
        if self._closed:
            return
        cycle = self.cycle
        try:
            if cycle.fault is None:
                self._brake_for_close()
        except KeyboardInterrupt:
            cycle.stop_thread()
            cycle.bus.stop()
            raise
        finally:
            self._closed = True
            cycle.stop_thread()
            cycle.live = False
            try:
                cycle.end()
            except Exception:
                if cycle.fault is None:
                    raise
                log.warning("live control: could not disarm the watchdog after a fault")
            if self._on_close is not None:
                self._on_close()
        if cycle.fault is not None and not cycle.fault_delivered:
            self._check()

    def _brake_for_close(self) -> None:
        cycle = self.cycle
        self._post("stop", "close()")
        deadline = self.clock.now() + cycle.braking_cycles() * cycle.period
        self.cycle_until(
            lambda: not cycle.pending and cycle.source.mode == "idle" and cycle.motion.at_rest,
            max(0.0, deadline - self.clock.now()),
        )

    # -- helpers -------------------------------------------------------------------------------

    def _check(self) -> None:
        fault = self.cycle.fault
        if fault is not None:
            self.cycle.fault_delivered = True
            raise fault

    def _post(self, kind: str, value: object) -> None:
        if self._closed:
            raise InputError("live control is closed")
        self.cycle.post(kind, value)

    def _is_arrived(self) -> bool:
        """Arrived, as seen by a cycle that had taken the latest command."""
        return self.cycle.arrived_at == self.cycle.posted

    def _in_range(self, joints: list[float], where: str) -> list[float]:
        """``joints`` (3 floats, rad) as a new list, or LimitError naming the joint outside."""
        (a0, a1, a2), (l0, l1, l2), (u0, u1, u2) = joints, self.lower, self.upper
        if l0 <= a0 <= u0 and l1 <= a1 <= u1 and l2 <= a2 <= u2:  # the usual case, unrolled
            return [a0, a1, a2]
        for k, (a, low, up) in enumerate(zip(joints, self.lower, self.upper, strict=True)):
            if not low <= a <= up:
                raise LimitError(
                    f"{where}: it would need {math.degrees(joints[k]):.3f} deg, outside the "
                    f"servo's range [{math.degrees(self.lower[k]):.3f}, "
                    f"{math.degrees(self.upper[k]):.3f}] deg",
                    joint=self.servo_map.names[k],
                )
        return list(joints)

    def __enter__(self) -> LiveControl:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
            return
        try:
            self.close()
        except Exception:
            log.warning("live control: fault while closing after an error", exc_info=True)
