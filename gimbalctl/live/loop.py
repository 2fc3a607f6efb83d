"""The live control loop: targets and rates that change at any time, followed from the present
state under every joint's speed, acceleration and jerk limit.

::

    with gimbal.live() as live:                       # a background loop owns the bus
        live.set_target((0.5, -0.2, 0.0))             # yaw, pitch, roll rad; returns at once
        live.set_target((30, -10, 0), degrees=True)   # latest wins, retargets mid-move
        live.wait(5.0)                                # True once within the position tolerance
        live.set_rate((0, 0, 0.3), frame="base")      # rad/s; stops 0.2 s after the last call
        print(live.state().joints)

One thread owns the bus while live control is on. Callers talk to it through a latest-wins
slot (validated at the call: a bad or unreachable target raises there and the motion carries on
to the last valid one) and read a snapshot (:meth:`LiveControl.state`). Every cycle the loop
takes the newest command, advances :class:`~gimbalctl.live.motion.JointMotion` (Ruckig) by one
period from the commanded state, Sync Writes the goals, Sync Reads the present positions, reads
the servos' health at the status rate and publishes to the gimbal's telemetry (``source =
"live"``; events ``retarget``, ``stop``, ``limit``, ``fault``). With ``thread=False`` the caller
runs the cycles with :meth:`LiveControl.step` (tests, on the simulator's virtual clock).

Faults: an error in a cycle (bus, servo alarm, anything) stops every servo where it is, disarms
the Bus Watchdog, ends the loop and is raised to the caller on its next call (``set_*``,
``stop``, ``wait``, ``step``, ``close``); :meth:`LiveControl.state` carries its text. A process
that dies in live mode stops writing, so the armed Bus Watchdog stops the servos.

Owns :class:`LiveControl`. Imports the driver's bus, the servo map, the planning geometry and
IK, the clock, telemetry, the error tree and the live wing's modules; must not import
``Gimbal``, the controller, the file formats, the CLI or the simulator.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.bus import DynamixelBus, ServoHealth, raise_for_alarms
from gimbalctl.errors import InputError, LimitError
from gimbalctl.live import inputs
from gimbalctl.live.inputs import FRAMES, as_xyzw, joint_rates
from gimbalctl.live.motion import JointMotion, MotionStep
from gimbalctl.live.state import LiveState
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import fk, ik_one
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.servo_map import ServoMap
from gimbalctl.telemetry import CycleSample, Telemetry

__all__ = ["DEAD_MAN_S", "LiveControl"]

log = logging.getLogger(__name__)

DEAD_MAN_S = 0.2
"""Default dead-man timeout of rate mode, s: no new rate for this long -> brake to rest."""

_EDGE_TICKS = 0.45
"""Commanded positions stay within the servos' tick ranges widened by this (< half a tick,
so that every rounded goal is inside the range)."""


class LiveControl:
    """Live (online) control of a connected gimbal; make one with ``Gimbal.live()``.

    Parameters
    ----------
    bus : DynamixelBus
        The connected driver; the loop owns it until :meth:`close`.
    servo_map : ServoMap
        Joint angles <-> ticks (its tick ranges are the ranges the motion stays in).
    geometry : GimbalGeometry
        Axis chain and the speed (rad/s), acceleration (rad/s²) and jerk (rad/s³) limits.
    clock : Clock
        The clock the cycles are paced on.
    telemetry : Telemetry
        Where every cycle, health read and event is published.
    rate_hz : float
        Control rate, Hz.
    status_rate_hz : float
        Rate of the health reads, Hz.
    tolerance : float
        Arrival tolerance of :meth:`wait`, rad.
    thread : bool
        Run the cycles in a background thread (default); False: the caller calls :meth:`step`.
    on_close : callable or None
        Called once when the loop has been closed (``Gimbal`` forgets it then).
    """

    def __init__(
        self,
        bus: DynamixelBus,
        servo_map: ServoMap,
        geometry: GimbalGeometry,
        clock: Clock,
        telemetry: Telemetry,
        *,
        rate_hz: float,
        status_rate_hz: float,
        tolerance: float,
        thread: bool = True,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.bus, self.servo_map, self.geometry = bus, servo_map, geometry
        self.clock, self.telemetry = clock, telemetry
        self.period = 1.0 / rate_hz
        self.tolerance = tolerance
        self.status_every = max(1, round(rate_hz / status_rate_hz))
        self._on_close = on_close
        edges = [
            (servo_map.tick_min - _EDGE_TICKS - servo_map.zero_tick) * servo_map.direction,
            (servo_map.tick_max + _EDGE_TICKS - servo_map.zero_tick) * servo_map.direction,
        ]
        ends = np.sort(np.array(edges) / servo_map.ticks_per_rad, axis=0)
        self.lower, self.upper = ends[0].tolist(), ends[1].tolist()
        self._motion = JointMotion(
            self.period,
            geometry.max_speeds.tolist(),
            geometry.max_accels.tolist(),
            geometry.jerk_limits.tolist(),
            self.lower,
            self.upper,
        )
        self._mutex = threading.RLock()  # taken directly where no wait/notify is needed
        self._lock = threading.Condition(self._mutex)
        self._pending: tuple[str, Any, float] | None = None  # latest command: kind, value, t
        self.generation = 0
        """Counts the targets accepted by :meth:`set_target` / :meth:`set_joint_target`."""
        self._applied = 0  # the generation the loop follows
        self._mode = "idle"
        self._target: list[float] = []
        self._rate: tuple[np.ndarray, str] = (np.zeros(3), "camera")
        self._rate_deadline = 0.0
        self._limited = (False, False, False)
        self._fault: BaseException | None = None
        self._fault_delivered = False
        self._closed = False
        self._halt = False
        self._posted = 0  # commands posted so far (any kind)
        self._arrived_at = 0  # the value of _posted the latest arrival was seen with, else -1
        self._health: dict[int, ServoHealth] = {}
        self._cycles = 0
        self.late_cycles = 0
        """Cycles that started more than one period after they were due."""
        self.watchdog_rearms = 0
        """Re-arms of the Bus Watchdog after a stall inside a cycle (see :meth:`_rearm`)."""
        # 3/4 of the watchdog period (as the bus's own re-arm rule), s; inf without watchdog
        self._rearm_s = 0.75e-3 * bus.watchdog_ms if bus.watchdog_ms else math.inf
        self._zero = servo_map.zero_tick.astype(float).tolist()
        self._scale = (servo_map.direction * servo_map.ticks_per_rad).tolist()  # ticks/rad
        self._tolerance_ticks = (tolerance * servo_map.ticks_per_rad).tolist()
        ticks = bus.read_positions()
        start = servo_map.to_rad(ticks).tolist()
        self._motion.reset(start)
        self._snapshot = (clock.now(), ticks.tolist(), [0.0] * 3, start, False)
        self._stack = contextlib.ExitStack()
        self._stack.enter_context(bus.streaming())
        self._next_t = clock.now()
        self._thread: threading.Thread | None = None
        if thread:
            self._thread = threading.Thread(target=self._run, name="gimbalctl-live", daemon=True)
            self._thread.start()

    # -- commands (any thread) -----------------------------------------------------------------

    def set_target(self, orientation: Quaternion | ArrayLike, *, degrees: bool = False) -> None:
        """Go to ``orientation`` (a Quaternion, or yaw, pitch, roll of intrinsic ZYX in rad, or
        degrees with ``degrees=True``) from wherever the gimbal is, as fast as the limits
        allow; returns at once. Latest wins. Raises InputError (bad value) or LimitError (no
        joint solution in range) here, and the motion carries on to the last valid target."""
        self._check()
        xyzw = as_xyzw(orientation, degrees=degrees, where="set_target")
        joints = ik_one(self.geometry, xyzw, self._motion.position)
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
        without a new call within ``timeout_s`` (default 0.2 s) the gimbal brakes to rest. The
        joint rates are scaled down uniformly to the speed limits; a joint about to reach its
        range's end brakes there (``state().at_limit``, a ``limit`` event)."""
        self._check()
        omega = inputs.angular_velocity(angular_velocity, degrees=degrees, where="set_rate")
        if frame not in FRAMES:
            raise InputError(f"set_rate: frame must be one of {FRAMES}, got {frame!r}")
        timeout = DEAD_MAN_S if timeout_s is None else timeout_s
        if not (isinstance(timeout, int | float) and math.isfinite(timeout) and timeout > 0):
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
        deadline = math.inf if timeout is None else self.clock.now() + timeout
        if self._thread is None:
            while not self._is_arrived():
                if self.clock.now() >= deadline:
                    return False
                self.step()
            return True
        with self._lock:
            while not self._is_arrived():
                self._check()
                if self.clock.now() >= deadline or not self._thread.is_alive():
                    return False
                self._lock.wait(0.05)
        self._check()
        return True

    def state(self) -> LiveState:
        """The latest readback, as a frozen snapshot (thread-safe)."""
        with self._lock:
            t, present, velocity, goal, moving = self._snapshot
            mode, limited, health = self._mode, self._limited, dict(self._health)
            fault = None if self._fault is None else str(self._fault)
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
            fault=fault,
        )

    # -- the loop ------------------------------------------------------------------------------

    def step(self) -> None:
        """Run one control cycle at its due time (sleeping on the clock until then: instant
        on a virtual clock); only with ``thread=False``. Raises the loop's fault."""
        self._check()
        if self._thread is not None:
            raise InputError(
                "step(): this live loop runs in its own thread (use live(thread=False))"
            )
        if self._closed:
            raise InputError("step(): live control is closed")
        self._pace()
        try:
            self._cycle()
        except Exception as exc:
            self._fail(exc)
            self._fault_delivered = True
            raise

    def _run(self) -> None:
        try:
            while not self._halt:
                self._pace()
                self._cycle()
        except BaseException as exc:
            self._fail(exc)

    def _pace(self) -> None:
        due, now = self._next_t, self.clock.now()
        if due > now:
            self.clock.sleep(due - now)
        elif now - due > self.period:
            self.late_cycles += 1
            due = now
        self._next_t = due + self.period

    def _cycle(self) -> None:
        now = self.clock.now()
        with self._mutex:
            command, self._pending = self._pending, None
            seen = self._posted
        if command is not None:
            self._apply(command, now)
        if self._mode == "rate" and now > self._rate_deadline:
            self._mode = "stopping"
            self.telemetry.event(now, "stop", "rate input stopped (dead-man): braking to rest")
        step = self._advance()
        goal = step.position
        (z0, z1, z2), (k0, k1, k2), (g0, g1, g2) = self._zero, self._scale, goal  # 3 joints
        e0, e1, e2 = z0 + k0 * g0, z1 + k1 * g1, z2 + k2 * g2  # the exact goals, ticks
        ticks = [round(e0), round(e1), round(e2)]  # half to even, as numpy's rint in to_ticks
        self.bus.write_goals(ticks)  # raises LimitError outside a range (the motion stays in)
        sent = self.clock.now()
        present = self.bus.read_position_list()
        if self.clock.now() - sent > self._rearm_s:
            self._rearm(ticks)
        if self._cycles % self.status_every == 0:
            self._read_health(now)
        self._cycles += 1
        telemetry = self.telemetry
        if telemetry.active:
            sample = CycleSample(
                now, np.array(goal), np.array(ticks), self.servo_map.to_rad(present), "live"
            )
            telemetry.cycle(sample)
        (p0, p1, p2), (t0, t1, t2) = present, self._tolerance_ticks
        settled = abs(p0 - e0) <= t0 and abs(p1 - e1) <= t1 and abs(p2 - e2) <= t2
        rest = self._motion.at_rest
        moving = not (rest and settled)
        with self._lock:
            self._snapshot = (now, present, step.velocity, goal, moving)
            done = self._mode in ("idle", "target") and step.finished and rest
            self._arrived_at = seen if done and settled else -1
            self._lock.notify_all()

    def _rearm(self, ticks: list[int]) -> None:
        """The process stalled between the Sync Write and the Sync Read (a loaded host): the
        Bus Watchdog may have tripped, and a tripped servo ignores every later goal while the
        bus only re-arms after a pause *before* a write. Re-arm (clears a trip) and rewrite."""
        self._stack.close()
        self._stack = contextlib.ExitStack()
        self._stack.enter_context(self.bus.streaming())
        self.bus.write_goals(ticks)
        self.watchdog_rearms += 1
        self.telemetry.event(
            self.clock.now(), "watchdog", "stalled mid-cycle: Bus Watchdog re-armed", ticks=ticks
        )

    def _apply(self, command: tuple[str, Any, float], now: float) -> None:
        kind, value, t_call = command
        if kind == "target":
            target, generation = value
            self._target, self._applied = target, generation
            self._mode = "target"
            if not self.telemetry.active:  # a retarget may come every cycle: build it only then
                return
            self.telemetry.event(
                now,
                "retarget",
                "new target " + ", ".join(f"{math.degrees(a):.2f}" for a in target) + " deg",
                joints_deg=[math.degrees(a) for a in target],
                called_at=t_call,
                generation=generation,
            )
        elif kind == "rate":
            omega, frame, timeout = value
            self._rate, self._rate_deadline = (omega, frame), t_call + timeout
            self._mode = "rate"
        else:
            if self._mode != "idle":
                self._mode = "stopping"
            self.telemetry.event(now, "stop", f"{value}: braking to rest and holding")

    def _advance(self) -> MotionStep:
        motion, mode = self._motion, self._mode
        if mode == "target":
            return motion.to_position(self._target)
        if mode == "rate":
            omega, frame = self._rate
            rates = joint_rates(self.geometry, np.array(motion.position), omega, frame)
            step = motion.at_rate(rates.tolist())
        else:
            step = motion.at_rate([0.0, 0.0, 0.0])
            if mode == "stopping" and motion.at_rest:
                self._mode = "idle"
        if step.limited != self._limited:
            newly = [
                n
                for n, a, b in zip(self.servo_map.names, step.limited, self._limited, strict=True)
                if a and not b
            ]
            if newly:
                self.telemetry.event(
                    self.clock.now(),
                    "limit",
                    f"joint {', '.join(newly)} braked at the end of its range",
                    joints=newly,
                )
            self._limited = step.limited
        return step

    def _read_health(self, now: float) -> None:
        health = self.bus.read_health()
        with self._lock:
            self._health = health
        self.telemetry.health(now, health)
        raise_for_alarms(health)

    def _fail(self, exc: BaseException) -> None:
        """Stop every servo where it is, disarm the watchdog, keep ``exc`` for the caller."""
        failed = self.bus.stop()
        with contextlib.suppress(Exception):
            self._stack.close()
        if failed:
            exc.add_note(f"servos not held after the fault: {sorted(failed)}")
        exc.add_note(f"in the live loop, at t = {self.clock.now():.3f} s")
        log.error("live loop stopped: %s", exc)
        with self._lock:
            self._fault = exc
            self._mode = "idle"
            self._lock.notify_all()
        with contextlib.suppress(Exception):
            self.telemetry.event(self.clock.now(), "fault", str(exc), error=type(exc).__name__)

    # -- helpers -------------------------------------------------------------------------------

    def _check(self) -> None:
        fault = self._fault
        if fault is not None:
            self._fault_delivered = True
            raise fault

    def _post(self, kind: str, value: Any) -> None:
        if self._closed:
            raise InputError("live control is closed")
        with self._mutex:
            if kind == "target":
                self.generation += 1
                value = (value, self.generation)
            self._pending = (kind, value, self.clock.now())
            self._posted += 1

    def _is_arrived(self) -> bool:
        """Arrived, as seen by a cycle that had taken the latest command."""
        return self._arrived_at == self._posted

    def _in_range(self, joints: list[float], where: str) -> list[float]:
        """``joints`` (3 floats, rad) as a new list, or LimitError naming the joint outside."""
        (a0, a1, a2), (l0, l1, l2), (u0, u1, u2) = joints, self.lower, self.upper
        if l0 <= a0 <= u0 and l1 <= a1 <= u1 and l2 <= a2 <= u2:  # the usual case, unrolled
            return [a0, a1, a2]
        for k, (a, low, up) in enumerate(zip(joints, self.lower, self.upper, strict=True)):
            if not low <= a <= up:
                name = self.servo_map.names[k]
                raise LimitError(
                    f"{where}: it would need {math.degrees(joints[k]):.3f} deg, outside the "
                    f"servo's range [{math.degrees(self.lower[k]):.3f}, "
                    f"{math.degrees(self.upper[k]):.3f}] deg",
                    joint=name,
                )
        return list(joints)

    # -- lifecycle -----------------------------------------------------------------------------

    @property
    def cycles(self) -> int:
        """Control cycles run so far."""
        return self._cycles

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run or the loop has stopped on a fault."""
        return self._closed or self._fault is not None

    def close(self) -> None:
        """Brake to rest (jerk-limited), hold, end the loop and its thread, disarm the Bus
        Watchdog and hand the bus back. Raises a fault of the loop not yet raised to the
        caller; a second Ctrl-C while braking stops the servos at once."""
        if self._closed:
            return
        try:
            if self._fault is None:
                self._brake_for_close()
        except KeyboardInterrupt:
            self._halt_thread()
            self.bus.stop()
            raise
        finally:
            self._closed = True
            self._halt_thread()
            with contextlib.suppress(Exception):
                self._stack.close()
            if self._on_close is not None:
                self._on_close()
        if self._fault is not None and not self._fault_delivered:
            self._check()

    def _brake_for_close(self) -> None:
        self._post("stop", "close()")
        speeds, accels = self.geometry.max_speeds, self.geometry.max_accels
        bound = float(np.max(speeds / accels + accels / self.geometry.jerk_limits)) + 1.0
        deadline = self.clock.now() + bound
        while self.clock.now() < deadline and self._fault is None:
            with self._lock:
                if self._pending is None and self._mode == "idle" and self._motion.at_rest:
                    return
                if self._thread is not None:
                    if not self._thread.is_alive():
                        return
                    self._lock.wait(0.05)
                    continue
            self.step()

    def _halt_thread(self) -> None:
        self._halt = True
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(5.0)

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
