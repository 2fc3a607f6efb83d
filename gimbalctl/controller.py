"""Stream a planned trajectory to the servos on a clock, check every reply, stop safely.

The only module that joins the maths side (a
:class:`~gimbalctl.planning.trajectory.Trajectory` of joint angles) to the bus (a
:class:`~gimbalctl.dynamixel.bus.DynamixelBus` of ticks). The whole move is
converted to ticks and validated before the first byte goes out; the loop then only indexes
the precomputed array, paces on the injected clock, Sync Writes the goals and (Fast) Sync
Reads the present positions, and reads servo health at a lower rate.

Faults: any bus or servo error mid-move stops every servo where it is
(:meth:`DynamixelBus.stop`), and is re-raised with the sample and time it happened at.
Ctrl-C (KeyboardInterrupt) decelerates every joint at its acceleration limit to rest, holds,
and re-raises; a second Ctrl-C during the deceleration stops at once.

Telemetry: every streamed sample (and every braking goal) is published as a
:class:`~gimbalctl.telemetry.CycleSample` (``source="move"``), every health read as health, and
``plan``, ``move_start``, ``move_end``, ``fault`` and ``stop`` as events, to the
:class:`~gimbalctl.telemetry.Telemetry` given; with nobody subscribed a cycle costs one
``telemetry.active`` test.

Owns :class:`Controller`, :class:`MoveReport` and :data:`StepCallback`. Imports the driver's bus,
the planned :class:`~gimbalctl.planning.trajectory.Trajectory`, the servo map, the clock, the
telemetry and the error tree; must not import the planner's insides, the file formats,
``Gimbal``, the CLI or the simulator.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.bus import DynamixelBus, raise_for_alarms
from gimbalctl.errors import GimbalError, ServoError
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.servo_map import ServoMap
from gimbalctl.telemetry import CycleSample, Telemetry

__all__ = ["Controller", "MoveReport", "StepCallback"]

log = logging.getLogger(__name__)

#: Called after every control step with (step index, trajectory time s, present ticks).
StepCallback = Callable[[int, float, NDArray[np.int64]], None]


@dataclass
class MoveReport:
    """What happened during one move.

    Attributes: ``steps`` (samples streamed), ``planned_duration_s`` and ``elapsed_s`` (s, on
    the controller's clock), ``late_steps`` (steps that started more than one period late),
    ``max_tracking_error`` (rad, largest |present - commanded| seen during the move, one step
    behind), ``final_error`` (rad, per joint, at the end), ``health_checks``, ``stopped`` (the
    move ended by a stop, not at its goal), ``fault`` (the error text, if any), ``bus`` (the
    driver's counters: retries, timeouts, corrupt replies, watchdog re-arms),
    ``torque_switched_on`` (servo IDs whose torque was off and was switched on for the move).
    """

    steps: int = 0
    planned_duration_s: float = 0.0
    elapsed_s: float = 0.0
    late_steps: int = 0
    max_tracking_error: float = 0.0
    final_error: list[float] = field(default_factory=list)
    health_checks: int = 0
    stopped: bool = False
    fault: str | None = None
    bus: dict[str, int] = field(default_factory=dict)
    torque_switched_on: list[int] = field(default_factory=list)


class Controller:
    """Paces trajectories onto a :class:`DynamixelBus`.

    Parameters
    ----------
    bus : DynamixelBus
        Connected driver whose servos are the joints, in joint order.
    servo_map : ServoMap
        Joint angles <-> ticks.
    clock : Clock
        The clock to pace on (the simulator's virtual clock in tests).
    rate_hz : float
        Control rate, Hz; must match the trajectory's sample rate.
    status_rate_hz : float
        Rate of the health reads (Hardware Error Status, temperature, voltage), Hz.
    tolerance : float
        A move is done when every joint is within this of its goal, rad.
    settle_timeout_s : float
        How long to wait for the final pose after the last sample, s.
    telemetry : Telemetry or None
        Where cycles, health reads and events are published (default: a private one).
    """

    def __init__(
        self,
        bus: DynamixelBus,
        servo_map: ServoMap,
        clock: Clock,
        *,
        rate_hz: float,
        status_rate_hz: float,
        tolerance: float,
        settle_timeout_s: float,
        telemetry: Telemetry | None = None,
    ) -> None:
        self.bus = bus
        self.servo_map = servo_map
        self.clock = clock
        self.period = 1.0 / rate_hz
        self.status_every = max(1, round(rate_hz / status_rate_hz))
        self.tolerance_ticks = tolerance * servo_map.ticks_per_rad
        self.settle_timeout_s = settle_timeout_s
        self.telemetry = Telemetry() if telemetry is None else telemetry
        # ServoMap.to_rad's arithmetic in two array operations with its arrays built once
        # (to_rad rebuilds ticks/rad from the models on every call: ~10 us, too much for a
        # cycle that publishes); equal to to_rad within an ulp
        self._zero_tick = servo_map.zero_tick
        self._rad_per_tick = servo_map.direction / servo_map.ticks_per_rad
        self.last_report: MoveReport | None = None
        """The report of the last move, also when it ended in an exception."""

    def present_joints(self) -> NDArray[np.float64]:
        """The joints' present angles, rad (one read of the bus)."""
        return self.servo_map.to_rad(self.bus.read_positions())

    def run(self, traj: Trajectory, on_step: StepCallback | None = None) -> MoveReport:
        """Stream ``traj`` and wait for the final pose; returns the report.

        Raises
        ------
        LimitError
            A sample maps outside a servo's tick range (before anything is sent).
        BusError, ServoError
            A fault mid-move, after every servo was stopped where it is.
        KeyboardInterrupt
            After decelerating to rest and holding.
        """
        ticks = self.servo_map.to_ticks(traj.joints)
        goals = ticks.tolist()
        report = MoveReport(planned_duration_s=traj.duration)
        self.last_report = report
        times = traj.t.tolist()
        lag = [0] * len(goals[0])  # largest |present - previous goal| per joint, ticks
        start = self.clock.now()
        stats_before = dict(vars(self.bus.stats))
        step = 0
        telemetry = self.telemetry
        if telemetry.active:
            self._publish_start(traj, start)
        with self.bus.streaming():
            try:
                for step in range(len(goals)):
                    self._pace(start + times[step], report)
                    self.bus.write_goals(goals[step])
                    present = self.bus.read_positions()
                    if telemetry.active:
                        self._publish_cycle(traj.joints[step], ticks[step], present)
                    if step:
                        pairs = zip(present.tolist(), goals[step - 1], strict=True)
                        for k, (p, g) in enumerate(pairs):
                            lag[k] = max(lag[k], abs(p - g))
                    if step % self.status_every == 0:
                        self._check_health(report)
                    report.steps = step + 1
                    if on_step is not None:
                        on_step(step, times[step], present)
                self._settle(ticks[-1], report)
            except KeyboardInterrupt:
                report.stopped = True
                if telemetry.active:
                    telemetry.event(self.clock.now(), "stop", "Ctrl-C: braking to rest", step=step)
                self._decelerate(traj, step)
                raise
            except GimbalError as exc:
                report.stopped = True
                report.fault = str(exc)
                self.bus.stop()
                exc.add_note(f"during the move, at step {step} (t = {traj.t[step]:.3f} s)")
                if telemetry.active:
                    telemetry.event(
                        self.clock.now(),
                        "fault",
                        str(exc),
                        step=step,
                        error=type(exc).__name__,
                        servo_id=getattr(exc, "servo_id", None),
                    )
                raise
            finally:
                report.max_tracking_error = float(np.max(lag / self.servo_map.ticks_per_rad))
                report.elapsed_s = self.clock.now() - start
                report.bus = {k: v - stats_before[k] for k, v in vars(self.bus.stats).items()}
                if telemetry.active:
                    self._publish_end(report)
        return report

    def _publish_start(self, traj: Trajectory, start: float) -> None:
        """The ``plan`` event (waypoint times and targets) and ``move_start``, at ``start`` s."""
        index = traj.waypoint
        ends = [*np.flatnonzero(np.diff(index) != 0).tolist(), len(index) - 1]
        self.telemetry.event(
            start,
            "plan",
            f"{len(traj.t)} samples, {traj.duration:.3f} s, {len(ends)} waypoints",
            duration_s=traj.duration,
            samples=len(traj.t),
            rate_hz=1.0 / self.period,
            waypoint_t=[float(traj.t[i]) for i in ends],
            waypoint_joints=traj.joints[ends].tolist(),
            start_joints=traj.joints[0].tolist(),
        )
        self.telemetry.event(start, "move_start", f"move of {traj.duration:.3f} s started")

    def _publish_cycle(
        self, goal: NDArray[np.float64], goal_ticks: NDArray[np.int64], present: NDArray[np.int64]
    ) -> None:
        rad = (present - self._zero_tick) * self._rad_per_tick
        sample = CycleSample(self.clock.now(), goal, goal_ticks, rad, "move")
        self.telemetry.cycle(sample)

    def _publish_end(self, report: MoveReport) -> None:
        outcome = "stopped" if report.stopped else "ended at its goal"
        self.telemetry.event(
            self.clock.now(),
            "move_end",
            f"move {outcome} after {report.steps} steps ({report.late_steps} late)",
            steps=report.steps,
            late_steps=report.late_steps,
            stopped=report.stopped,
            fault=report.fault,
            max_tracking_error=report.max_tracking_error,
            final_error=list(report.final_error),
        )

    def _pace(self, target: float, report: MoveReport) -> None:
        delay = target - self.clock.now()
        if delay > 0:
            self.clock.sleep(delay)
        elif delay < -self.period:
            report.late_steps += 1

    def _check_health(self, report: MoveReport) -> None:
        report.health_checks += 1
        healths = self.bus.read_health()
        if self.telemetry.active:
            self.telemetry.health(self.clock.now(), healths)
        raise_for_alarms(healths)

    def _settle(self, goal: NDArray[np.int64], report: MoveReport) -> None:
        deadline = self.clock.now() + self.settle_timeout_s
        while True:
            present = self.bus.read_positions()
            error = np.abs(present - goal)
            report.final_error = (error / self.servo_map.ticks_per_rad).tolist()
            if np.all(error <= self.tolerance_ticks):
                return
            if self.clock.now() >= deadline:
                worst = int(np.argmax(error / self.tolerance_ticks))
                raise ServoError(
                    f"joint {self.servo_map.names[worst]!r} is "
                    f"{math.degrees(report.final_error[worst]):.2f} deg from its goal "
                    f"{self.settle_timeout_s:.1f} s after the move ended",
                    servo_id=self.bus.ids[worst],
                )
            self.clock.sleep(self.period)

    def _decelerate(self, traj: Trajectory, step: int) -> None:
        """From sample ``step``, brake every joint at its acceleration limit, then hold."""
        try:
            q0, v0 = traj.joints[step], traj.velocities[step]
            accel = traj.geometry.max_accels
            t_stop = np.abs(v0) / accel
            times = np.arange(1, int(np.ceil(t_stop.max() / self.period)) + 1) * self.period
            tt = np.minimum(times[:, None], t_stop[None, :])
            path = q0 + v0 * tt - 0.5 * np.sign(v0) * accel * tt**2
            ticks = self.servo_map.to_ticks(path)
            start = self.clock.now()
            for i, goal in enumerate(ticks.tolist()):
                delay = start + (i + 1) * self.period - self.clock.now()
                if delay > 0:
                    self.clock.sleep(delay)
                self.bus.write_goals(goal)
                if self.telemetry.active:
                    sample = CycleSample(self.clock.now(), path[i], ticks[i], None, "move")
                    self.telemetry.cycle(sample)
        except (GimbalError, KeyboardInterrupt) as exc:  # hold where the servos are now
            log.warning("braking after Ctrl-C cut short (%s); holding in place", exc or "Ctrl-C")
        finally:
            self.bus.stop()
