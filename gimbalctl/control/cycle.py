"""The one control cycle of a connected gimbal: the only code that paces the bus.

Every period, :meth:`ControlCycle.step`: paces -> takes the newest command (latest wins) ->
advances the active motion source one period (:mod:`.sources`: planned, target, rate, hold) ->
checks the online sample's limits (:mod:`.guard`; a planned move was checked whole before its
first byte) -> Sync Writes the goals -> (Fast) Sync Reads the present positions -> re-arms the
Bus Watchdog after a stall -> reads health at the status rate -> publishes telemetry. On any
fault: stops every servo where it is, notes the servos it could not hold, disarms the
watchdog and keeps the error for the caller's next call. Every front end (``Gimbal``'s moves,
:class:`~.live.LiveControl`, ``track``, ``jog``, MAVLink) is a client of this cycle; none
paces, converts ticks or handles a fault on its own.

Pacing, one rule: keep the schedule (each cycle is due one period after the previous one was
due); a cycle that starts more than one period after it was due is *late*, counted, and the
schedule restarts from now (no burst of catch-up cycles).

Who runs the cycles: the caller's thread while a planned move is played outside live control
(:meth:`play`), or a background thread while live control is on (:meth:`start_thread`); with
``thread=False`` a test steps it on a virtual clock. Commands and the status snapshot are the
only ways other threads talk to it.

Owns :class:`ControlCycle` (and re-exports :class:`~.sources.PlannedMove`). Imports the
driver's bus, the servo map, the planning geometry and trajectory, the clock, telemetry,
the error tree and the control wing's modules; must not import ``Gimbal``, the file formats,
the CLI or the simulator.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from gimbalctl.clock import Clock
from gimbalctl.control.guard import LimitGuard
from gimbalctl.control.motion import JointMotion
from gimbalctl.control.report import MoveReport, publish_end, publish_start
from gimbalctl.control.settings import LoopSettings
from gimbalctl.control.sources import (
    HoldSource,
    MotionSource,
    PlannedMove,
    PlannedSource,
    RateSource,
    StepCallback,
    TargetSource,
    TickScale,
)
from gimbalctl.dynamixel.bus import DynamixelBus, ServoHealth, raise_for_alarms
from gimbalctl.errors import GimbalError, InputError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.servo_map import ServoMap
from gimbalctl.telemetry import CycleSample, Telemetry

__all__ = ["EDGE_TICKS", "LATE_WARNING", "ControlCycle", "PlannedMove"]

log = logging.getLogger(__name__)

EDGE_TICKS = 0.45
"""Online commanded positions stay within the servos' tick ranges widened by this (< half a
tick, so that every rounded goal is inside the range)."""

LATE_WARNING = 0.01
"""A session with more than this fraction of late cycles says so (a warning in the log)."""


class ControlCycle:
    """The control cycle of one connected gimbal.

    Parameters
    ----------
    bus : DynamixelBus
        The connected driver (servos in joint order); the cycle owns it while it runs.
    servo_map : ServoMap
        Joint angles <-> ticks.
    geometry : GimbalGeometry
        Axis chain and the joints' speed, acceleration and jerk limits.
    clock : Clock
        The clock the cycles are paced on (the simulator's virtual clock in tests).
    telemetry : Telemetry
        Where every cycle, health read and event is published.
    settings : LoopSettings
        Rate, status rate, tolerance, settle timeout and camera speed cap.
    """

    def __init__(
        self,
        bus: DynamixelBus,
        servo_map: ServoMap,
        geometry: GimbalGeometry,
        clock: Clock,
        telemetry: Telemetry,
        settings: LoopSettings,
    ) -> None:
        self.bus, self.servo_map, self.geometry = bus, servo_map, geometry
        self.clock, self.telemetry, self.settings = clock, telemetry, settings
        self.period = settings.period
        self.status_every = settings.status_every
        edges = [
            (servo_map.tick_min - EDGE_TICKS - servo_map.zero_tick) * servo_map.direction,
            (servo_map.tick_max + EDGE_TICKS - servo_map.zero_tick) * servo_map.direction,
        ]
        ends = np.sort(np.array(edges) / servo_map.ticks_per_rad, axis=0)
        self.lower: list[float] = ends[0].tolist()
        self.upper: list[float] = ends[1].tolist()
        self.scale = TickScale(
            servo_map.zero_tick.astype(float).tolist(),
            (servo_map.direction * servo_map.ticks_per_rad).tolist(),
        )
        self.tolerance_ticks: list[float] = (settings.tolerance * servo_map.ticks_per_rad).tolist()
        self.motion = JointMotion(
            self.period,
            geometry.max_speeds.tolist(),
            geometry.max_accels.tolist(),
            geometry.jerk_limits.tolist(),
            self.lower,
            self.upper,
            camera_cap=settings.max_camera_speed,
        )
        self.guard = LimitGuard(geometry, self.period, settings.max_camera_speed)
        self.source: MotionSource = HoldSource(self.motion, self.scale)
        self.move: PlannedMove | None = None
        self.last_report: MoveReport | None = None
        """The report of the last planned move, also when it ended in an exception."""
        self._mutex = threading.RLock()
        self.condition = threading.Condition(self._mutex)
        """Notified after every cycle and on a fault (waiters use it with a timeout)."""
        self._pending: tuple[str, Any, float] | None = None
        self.generation = 0
        """Counts the targets accepted by :meth:`post_target`."""
        self.posted = 0
        """Commands posted so far (any kind)."""
        self.arrived_at = -1
        """The value of :attr:`posted` the latest arrival at rest was seen with, else -1."""
        self.cycles = 0
        """Control cycles run since connect."""
        self.late_cycles = 0
        """Cycles that started more than one period after they were due."""
        self.watchdog_rearms = 0
        """Re-arms of the Bus Watchdog after a stall inside a cycle."""
        self.health: dict[int, ServoHealth] = {}
        self.waiters = 0
        """Threads waiting on :attr:`condition` (the cycle only notifies when there are)."""
        self.fault: BaseException | None = None
        self.fault_delivered = False
        self.snapshot: tuple[float, list[int], list[float], list[float], bool] | None = None
        self.live = False
        """Live control is on (its cycles are published with ``source="live"``, a planned
        move's with ``"move"``)."""
        self._session: contextlib.ExitStack | None = None
        self._session_cycles = 0
        self._session_late = 0
        self._next_t = 0.0
        self._rearm_s = 0.75e-3 * bus.watchdog_ms if bus.watchdog_ms else math.inf
        self._thread: threading.Thread | None = None
        self._halt = False
        self._limited = (False, False, False)
        self._health_reads = 0
        self._move_started = 0.0  # clock time and health reads when the move began
        self._move_health = 0
        self._move_late = 0  # late cycles when the move began

    # -- sessions: the watchdog is armed while the cycle runs ------------------------------

    @property
    def running(self) -> bool:
        """A session is open (the Bus Watchdog armed, the cycle owning the bus)."""
        return self._session is not None

    def begin(self, start: Sequence[float] | None = None) -> None:
        """Open a session: arm the Bus Watchdog and start the commanded state at rest at
        ``start`` (joint angles, rad), or at the servos' present positions (one read)."""
        if self._session is not None:
            return
        self.fault, self.fault_delivered = None, False
        if start is None:
            ticks = self.bus.read_position_list()
            self.motion.reset(self.servo_map.to_rad(ticks).tolist())
            self.snapshot = (self.clock.now(), ticks, [0.0] * 3, self.motion.position, False)
        else:
            self.motion.reset([float(q) for q in start])
        self.source = HoldSource(self.motion, self.scale)
        stack = contextlib.ExitStack()
        stack.enter_context(self.bus.streaming())
        self._session, self._session_cycles, self._session_late = stack, 0, 0
        self._next_t = self.clock.now()

    def end(self, *exc_info: Any) -> None:
        """Close the session: disarm the watchdog (the servos hold their last goal; with the
        ``exc_info`` of an error on its way out, a failed disarm is logged, not raised); warn
        when more than :data:`LATE_WARNING` of its cycles were late."""
        stack, self._session = self._session, None
        if stack is not None:
            stack.__exit__(*(exc_info or (None, None, None)))
        cycles, late = self._session_cycles, self._session_late
        if cycles and late > LATE_WARNING * cycles:
            log.warning(
                "%d of %d control cycles (%.1f %%) started more than one period late: the "
                "host or the bus cannot keep %.0f Hz",
                late,
                cycles,
                100.0 * late / cycles,
                1.0 / self.period,
            )

    @contextlib.contextmanager
    def session(self, start: Sequence[float] | None = None) -> Iterator[ControlCycle]:
        """:meth:`begin` at ``start`` for the block, :meth:`end` after it (also on an error)."""
        self.begin(start)
        try:
            yield self
        except BaseException:
            self.end(*sys.exc_info())
            raise
        self.end()

    # -- commands (any thread) ---------------------------------------------------------------

    def post(self, kind: str, value: Any) -> None:
        """Hand the cycle a command: ``target`` (joint angles, rad), ``rate`` ((omega rad/s,
        frame, dead-man s)), ``stop`` (a reason) or ``planned`` (a :class:`PlannedMove`).
        Latest wins: a command not yet taken is replaced."""
        with self._mutex:
            if kind == "target":
                self.generation += 1
                value = (value, self.generation)
            replaced, self._pending = self._pending, (kind, value, self.clock.now())
            self.posted += 1
            if replaced is not None and replaced[0] == "planned":  # never started
                move: PlannedMove = replaced[1]
                move.report.stopped, move.report.replaced_by = True, kind
                move.done = True
                self.condition.notify_all()

    @property
    def pending(self) -> bool:
        """A command waits to be taken by the next cycle."""
        return self._pending is not None

    def planned(self, traj: Trajectory, on_step: StepCallback | None = None) -> PlannedMove:
        """A :class:`PlannedMove` of ``traj`` (its ticks validated here: LimitError before
        anything is sent), not yet posted."""
        if len(traj.t) > 1 and abs(traj.t[1] - traj.t[0] - self.period) > 1e-9:
            raise InputError(
                f"the trajectory is sampled at {1.0 / (traj.t[1] - traj.t[0]):g} Hz, the "
                f"control cycle runs at {1.0 / self.period:g} Hz: plan it at the control rate"
            )
        source = PlannedSource(
            traj,
            self.servo_map.to_ticks(traj.joints),
            self.scale,
            self.geometry,
            tolerance_ticks=self.tolerance_ticks,
            settle_timeout_s=self.settings.settle_timeout_s,
            ranges=(self.lower, self.upper),
            servo_ids=self.bus.ids,
            camera_cap=self.settings.max_camera_speed,
            on_step=on_step,
        )
        return PlannedMove(source)

    # -- running -----------------------------------------------------------------------------

    def step(self) -> None:
        """Run one cycle at its due time (sleeping on the clock until then). Raises the fault
        of the cycle after the safe stop."""
        self._pace()
        try:
            self._cycle()
        except Exception as exc:
            self._fail(exc)
            raise

    def play(self, move: PlannedMove) -> MoveReport:
        """Post ``move`` and run the cycles in the caller's thread until it ends (outside live
        control). Ctrl-C brakes to rest (jerk-limited), holds and re-raises; a second Ctrl-C
        stops at once."""
        report = move.report
        stats_before = dict(vars(self.bus.stats))
        late_before = self.late_cycles
        if self.running:  # inside live control (thread=False) its session goes on
            own: contextlib.AbstractContextManager[ControlCycle] = contextlib.nullcontext(self)
        else:  # planned from the servos at rest where it starts: the commanded state is there
            own = self.session(start=move.source.joints[0])
        with own:
            self.post("planned", move)
            try:
                while not move.done:
                    self.step()
            except KeyboardInterrupt:
                self._interrupted(move)
                raise
            finally:
                report.late_steps = self.late_cycles - late_before
                report.bus = {k: v - stats_before[k] for k, v in vars(self.bus.stats).items()}
        if move.error is not None:
            raise move.error
        return report

    def _interrupted(self, move: PlannedMove) -> None:
        """Ctrl-C during :meth:`play`: brake from the commanded state to rest, then hold."""
        self.telemetry.event(
            self.clock.now(), "stop", "Ctrl-C: braking to rest", step=move.source.step
        )
        self._end_move(move, stopped=True)
        try:
            self._switch(HoldSource(self.motion, self.scale), self.clock.now())
            for _ in range(self.braking_cycles()):
                if self.motion.at_rest:
                    break
                self.step()
        except (GimbalError, KeyboardInterrupt) as exc:  # hold where the servos are now
            why = str(exc) or "Ctrl-C"  # a KeyboardInterrupt has no text
            log.warning("braking after Ctrl-C cut short (%s); holding in place", why)
        finally:
            self.bus.stop()

    def braking_cycles(self) -> int:
        """An upper bound of the cycles a jerk-limited brake from top speed takes, plus 1 s."""
        g = self.geometry
        bound = float(np.max(g.max_speeds / g.max_accels + g.max_accels / g.jerk_limits))
        return math.ceil((bound + 1.0) / self.period)

    def start_thread(self) -> None:
        """Run the cycles in a background thread until :meth:`stop_thread`."""
        self._halt = False
        self._thread = threading.Thread(target=self._run, name="gimbalctl-cycle", daemon=True)
        self._thread.start()

    @property
    def threaded(self) -> bool:
        """A background thread runs the cycles."""
        return self._thread is not None

    @property
    def alive(self) -> bool:
        """The background thread is running (False without one)."""
        return self._thread is not None and self._thread.is_alive()

    def stop_thread(self) -> None:
        """End the background thread (after its cycle in progress)."""
        self._halt = True
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(5.0)

    def _run(self) -> None:
        try:
            while not self._halt:
                self.step()
        except BaseException as exc:  # kept in self.fault for the caller's next call
            if exc is not self.fault:
                self._fail(exc)

    def _pace(self) -> None:
        due, now = self._next_t, self.clock.now()
        if due > now:  # (then the clock again: a sleep overshooting a period is late too)
            self.clock.sleep(due - now)
        if (now := self.clock.now()) - due > self.period:
            self.late_cycles += 1
            self._session_late += 1
            due = now
        self._next_t = due + self.period

    # -- the cycle ----------------------------------------------------------------------------

    def _cycle(self) -> None:
        now = self.clock.now()
        seen = self.posted
        if self._pending is not None:  # read without the lock: taken under it
            with self._mutex:
                command, self._pending = self._pending, None
                seen = self.posted
            if command is not None:
                self._apply(command, now)
        source = self.source
        ticks = source.advance(now)
        if not source.prechecked:
            self.guard.check(*source.state(), source.mode)
        bus = self.bus
        bus.write_goals(ticks)  # raises LimitError outside a servo's range
        sent = self.clock.now()
        present = bus.read_position_list()
        if self.clock.now() - sent > self._rearm_s:
            self._rearm(ticks)
        if self._session_cycles % self.status_every == 0:
            self._read_health(now)
        self._session_cycles += 1
        self.cycles += 1
        telemetry = self.telemetry
        if telemetry.active:
            label = "live" if self.live and source.mode != "planned" else "move"
            rad = self.servo_map.to_rad(present)
            telemetry.cycle(CycleSample(now, np.array(source.goal), np.array(ticks), rad, label))
        source.observe(present, now)
        notice = source.notice
        if notice is not None:
            source.notice = None
            telemetry.event(now, *notice)
        if source.limited != self._limited:
            self._limit_event(source.limited)
        mode = source.mode
        if mode == "planned":
            rest = source.finished
            if rest:
                self._end_move(self.move, stopped=False)
        else:
            rest = self.motion.at_rest
        settled = False
        if rest:  # (a planned move in progress is moving whatever the readback)
            (p0, p1, p2), (t0, t1, t2) = present, self.tolerance_ticks
            e0, e1, e2 = self.scale.exact(source.goal)
            settled = abs(p0 - e0) <= t0 and abs(p1 - e1) <= t1 and abs(p2 - e2) <= t2
        done = rest and settled and (mode == "idle" or (mode == "target" and source.finished))
        # one assignment each (atomic for readers); waiters are woken under the lock
        self.snapshot = (now, present, source.velocity, source.goal, not (rest and settled))
        self.arrived_at = seen if done else -1
        if self.waiters:
            with self._mutex:
                self.condition.notify_all()

    def _apply(self, command: tuple[str, Any, float], now: float) -> None:
        kind, value, t_call = command
        motion, scale = self.motion, self.scale
        if kind == "target":
            target, generation = value
            current = self.source
            if isinstance(current, TargetSource):  # a retarget: the same source, a new goal
                current.retarget(target, generation)
            else:
                self._switch(TargetSource(motion, scale, target, generation), now, "target")
            if self.telemetry.active:  # a retarget may come every cycle: build it only then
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
            cap = self.settings.max_camera_speed
            speed = float(np.linalg.norm(omega))
            if cap is not None and speed > cap:
                omega = omega * (cap / speed)
                self.telemetry.event(
                    now,
                    "limit",
                    f"camera rate {math.degrees(speed):.1f} deg/s scaled to the cap "
                    f"{math.degrees(cap):.1f} deg/s",
                    requested_deg_s=math.degrees(speed),
                )
            rate = RateSource(motion, scale, self.geometry, omega, frame, t_call + timeout)
            self._switch(rate, now, "rate")
        elif kind == "planned":
            move: PlannedMove = value
            self.last_report = move.report
            if self._switch(move.source, now, "planned", move):
                self._publish_start(move, now)
        else:
            if self.source.mode != "idle":
                self._switch(HoldSource(motion, scale), now, "stop")
            self.telemetry.event(now, "stop", f"{value}: braking to rest and holding")

    def _switch(
        self, source: MotionSource, now: float, why: str = "stop", move: PlannedMove | None = None
    ) -> bool:
        """Make ``source`` the active one, started from the commanded state of the old one;
        False when a planned ``move`` cannot be joined (its ``error`` says why; the motion
        goes on as it was)."""
        state = self.source.state()
        try:
            source.start(state, now)
        except GimbalError as exc:
            if move is None:
                raise
            move.error, move.done = exc, True
            move.report.stopped, move.report.fault = True, str(exc)
            with self._mutex:
                self.condition.notify_all()
            return False
        if self.move is not None and self.move is not move:
            self._end_move(self.move, stopped=True, replaced_by=why)
        if move is not None:
            move.report.joined = isinstance(source, PlannedSource) and bool(source.join)
            self.move = move
        self.guard.reset(state.acceleration)
        self.source = source
        return True

    def _end_move(
        self, move: PlannedMove | None, *, stopped: bool, replaced_by: str | None = None
    ) -> None:
        if move is None or move.done:
            return
        report, source = move.report, move.source
        report.stopped = report.stopped or stopped
        report.replaced_by = replaced_by
        report.max_tracking_error = source.max_tracking_error
        report.elapsed_s = self.clock.now() - self._move_started
        report.health_checks = self._health_reads - self._move_health
        report.late_steps = self.late_cycles - self._move_late  # before move_end publishes it
        move.done = True
        if self.move is move:
            self.move = None
        if not stopped:  # at its goal: hold there, from rest
            self.motion.reset(list(source.joints[-1]))
            self.source = HoldSource(self.motion, self.scale)
            self.guard.reset([0.0, 0.0, 0.0])
        if self.telemetry.active:
            publish_end(self.telemetry, report, self.clock.now())
        with self._mutex:
            self.condition.notify_all()

    def _publish_start(self, move: PlannedMove, now: float) -> None:
        self._move_started, self._move_health = now, self._health_reads
        self._move_late = self.late_cycles
        if self.telemetry.active:
            publish_start(self.telemetry, move.source.traj, now, 1.0 / self.period)

    def _limit_event(self, limited: tuple[bool, bool, bool]) -> None:
        names, before = self.servo_map.names, self._limited
        newly = [n for n, a, b in zip(names, limited, before, strict=True) if a and not b]
        if newly:
            self.telemetry.event(
                self.clock.now(),
                "limit",
                f"joint {', '.join(newly)} braked at the end of its range",
                joints=newly,
            )
        self._limited = limited

    def _rearm(self, ticks: list[int]) -> None:
        """The process stalled between the Sync Write and the Sync Read (a loaded host): the
        Bus Watchdog may have tripped, and a tripped servo ignores every later goal while the
        bus only re-arms after a pause *before* a write. Re-arm (clears a trip) and rewrite."""
        if self._session is not None:
            self._session.close()
            self._session = contextlib.ExitStack()
            self._session.enter_context(self.bus.streaming())
        self.bus.write_goals(ticks)
        self.watchdog_rearms += 1
        self.telemetry.event(
            self.clock.now(), "watchdog", "stalled mid-cycle: Bus Watchdog re-armed", ticks=ticks
        )

    def _read_health(self, now: float) -> None:
        health = self.bus.read_health()
        self._health_reads += 1
        with self._mutex:
            self.health = health
        if self.telemetry.active:
            self.telemetry.health(now, health)
        raise_for_alarms(health)

    def _fail(self, exc: BaseException) -> None:
        """Stop every servo where it is, disarm the watchdog, keep ``exc`` for the caller."""
        failed = self.bus.stop()
        with contextlib.suppress(Exception):
            if self._session is not None:
                self._session.close()
        self._session = None
        if failed:
            exc.add_note(f"servos not held after the fault: {sorted(failed)}")
        move = self.move
        now = self.clock.now()
        if move is not None:
            step = move.source.step
            exc.add_note(f"during the move, at step {step} (t = {move.source.times[step]:.3f} s)")
        else:
            exc.add_note(f"in the control cycle, at t = {now:.3f} s")
        # raised to the caller, who reports it: logged below warning, so that a CLI without a
        # logging set-up does not print it twice (Python's last-resort handler)
        log.info("control cycle stopped: %s", exc)
        with contextlib.suppress(Exception):
            self.telemetry.event(
                now,
                "fault",
                str(exc),
                step=None if move is None else move.source.step,
                error=type(exc).__name__,
                servo_id=getattr(exc, "servo_id", None),
            )
        if move is not None:
            move.report.fault = str(exc)
            move.error = exc
            self._end_move(move, stopped=True)
        with self._mutex:
            self.fault = exc
            self.motion.reset(self.motion.position)
            self.source = HoldSource(self.motion, self.scale)
            self.condition.notify_all()
