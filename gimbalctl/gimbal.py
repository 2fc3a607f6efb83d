"""The ``Gimbal`` API: open a configured gimbal, move it, read its status.

::

    import gimbalctl
    with gimbalctl.open("config/sim.toml") as g:           # or config/gimbal.toml on hardware
        g.move_to((0.5, -0.2, 0.0))                        # yaw, pitch, roll in rad (ZYX)
        g.move_to(gimbalctl.Quaternion.from_euler("ZYX", [30, 0, 0], degrees=True), duration=2)
        g.look_at([2.0, 1.0, 0.5])                         # camera x axis toward the point
        print(g.status().joints_deg)

Orientations are a :class:`~gimbalctl.rotation.quaternion.Quaternion`, or three numbers read as yaw,
pitch, roll in radians (intrinsic ZYX, whatever the gimbal's own axis chain is). With
``port="sim"`` (the config's, ``GIMBALCTL_PORT`` or the argument) the built-in simulator is
used in-process; ``clock=`` injects a clock (the simulator's ``VirtualClock`` in tests: a
10 s move then takes milliseconds and nothing sleeps).

Owns the :class:`Gimbal` façade, which joins the wings: the settings built once from the
config, the planner (planning), the control cycle (control) and the driver (dynamixel). Every
move (planned or live) is played by the one :class:`~gimbalctl.control.ControlCycle` of the
connected gimbal: in the caller's thread for a planned move outside live control, in the live
thread otherwise (a planned move inside ``live()`` replaces the live target). It is the only code
that builds the simulated port: for ``sim`` it makes the ``simulator.SimulatedBus`` and its
``simulator.InProcessPort`` and hands the port object to the driver, and it translates the
simulator's config errors into :class:`~gimbalctl.errors.ConfigError` in one place
(:func:`simulated_bus`). Imports the ``simulator`` package lazily and only its public names;
must not import the CLI.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl import bringup, services
from gimbalctl.clock import Clock, MonotonicClock
from gimbalctl.control import ControlCycle, LiveControl, MoveHandle, MoveReport
from gimbalctl.control.state import GimbalStatus
from gimbalctl.dynamixel.bus import ConnectReport, DynamixelBus, ServoInfo
from gimbalctl.dynamixel.settings import make_bus
from gimbalctl.errors import ConfigError, InputError
from gimbalctl.formats.config import GimbalConfig, default_config_path, load_config
from gimbalctl.formats.geometry import geometry_from_config
from gimbalctl.formats.packaged import find_config, packaged_configs
from gimbalctl.planning.kinematics import fk
from gimbalctl.planning.lookat import look_at as look_at_quaternion
from gimbalctl.planning.planner import plan
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation.inputs import as_quaternion
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.settings import Settings
from gimbalctl.telemetry import Telemetry

if TYPE_CHECKING:
    from gimbalctl.dynamixel.calibration import Calibrator
    from gimbalctl.dynamixel.doctor import DoctorReport
    from gimbalctl.dynamixel.setup import ServoSetup
    from gimbalctl.formats.mavlinkconfig import MavlinkConfig
    from gimbalctl.formats.ros2config import Ros2Config
    from gimbalctl.recording import Recorder

__all__ = [
    "Gimbal",
    "GimbalStatus",
    "StepCallback",
    "find_config",
    "geometry_from_config",
    "open",
    "packaged_configs",
    "simulated_bus",
    "to_quaternion",
]

log = logging.getLogger(__name__)

#: ``on_step(step, t, joints)``: the step index, the sample time (s) and the present joint
#: angles (rad, joint order); with ``step_ticks=True`` the third argument is the present
#: positions in servo ticks instead.
StepCallback = Callable[[int, float, NDArray[Any]], None]


def to_quaternion(
    orientation: Quaternion | ArrayLike, where: str = "orientation", *, degrees: bool = False
) -> Quaternion:
    """A :class:`Quaternion`, or (yaw, pitch, roll) in rad (deg with ``degrees``; intrinsic
    ZYX), as a Quaternion; radians beyond one turn are refused
    (:mod:`gimbalctl.rotation.inputs`)."""
    return as_quaternion(orientation, degrees=degrees, where=where)


def simulated_bus(config: GimbalConfig, clock: Clock | None = None) -> Any:
    """The in-process ``simulator.SimulatedBus`` that ``config`` describes, on ``clock``
    (default the wall clock). A bad simulator description raises ConfigError naming the file
    and key, with the simulator's own message."""
    import simulator  # the in-process simulator, only when asked for

    try:
        return simulator.SimulatedBus.from_mapping(
            config.raw, source=config.source, clock=clock or simulator.WallClock()
        )
    except simulator.SimulatorConfigError as exc:
        where = ": ".join(part for part in (exc.path, exc.key) if part)
        message = str(exc).removeprefix(f"{where}: ") if where else str(exc)
        raise ConfigError(message, path=exc.path, key=exc.key) from None


class Gimbal:
    """A configured gimbal; use :func:`open` to make one.

    Parameters
    ----------
    config : GimbalConfig
        The validated configuration.
    clock : Clock or None
        The clock to pace moves on; default the wall clock (for ``sim``, the simulator's).

    First time with real servos: :meth:`doctor` (host and bus checks), :meth:`servo_setup`
    (IDs and baud rate, one servo at a time), :meth:`calibrator` (zero ticks and directions),
    :meth:`reload_config` (after those wrote the file).

    Attributes: ``config``; ``geometry`` (axis chain and joint limits); ``servo_map`` (joint
    angles <-> ticks); ``connect_report`` (of the last :meth:`connect`); ``last_report`` (of
    the last move that ended at its goal); ``telemetry`` (cycle samples, health reads and
    events of planned and live moves, for recorders and live views); ``simulator`` (see below).
    """

    def __init__(self, config: GimbalConfig, *, clock: Clock | None = None) -> None:
        self._take(config)
        self.connect_report: ConnectReport | None = None
        self.last_report: MoveReport | None = None
        self.telemetry = Telemetry()
        self._clock = clock
        self._bus: DynamixelBus | None = None
        self._cycle: ControlCycle | None = None
        self._live: LiveControl | None = None
        self._live_implicit = False  # started by move_to(wait=False), not by live()
        self.simulator: Any = None
        """The in-process ``simulator.SimulatedBus`` when the port is ``sim`` (for faults and
        assertions in tests), else None."""
        if config.bus.port == "sim":
            self.simulator = simulated_bus(config, clock)
            self._clock = self.simulator.clock

    # -- lifecycle -----------------------------------------------------------------------------

    def connect(self, *, torque: bool | None = True) -> ConnectReport:
        """Open the port, ping and configure every servo, switch torque on (reconnects if
        already connected). ``torque=None`` leaves each servo's torque as found (the report's
        ``torque_found``), ``False`` switches it off."""
        self.close()
        bus = self._make_bus()
        try:
            self.connect_report = bus.connect(torque=torque)
        except BaseException:
            bus.close()
            raise
        self._bus = bus
        self._cycle = ControlCycle(
            bus, self.servo_map, self.geometry, self.clock, self.telemetry, self.settings.loop
        )
        return self.connect_report

    def _take(self, config: GimbalConfig) -> None:
        self.config = config
        self.settings = Settings.from_config(config)
        """Bus, loop and servo settings, geometry and servo map, built once from ``config``."""
        self.geometry = self.settings.geometry
        self.servo_map = self.settings.servo_map

    def _port(self) -> Any:
        """The port name, or a new port object on the in-process simulator."""
        if self.simulator is not None:
            import simulator

            return simulator.InProcessPort(self.simulator)  # the one simulated port
        return self.settings.bus.port

    def _make_bus(self) -> DynamixelBus:
        return make_bus(self._port(), self.settings.servos, self.settings.bus, self._clock)

    def _port_source(self) -> Any:
        """What a bring-up step opens: the port name, or (simulator) a maker of new ports."""
        return self._port if self.simulator is not None else self.settings.bus.port

    def reload_config(self, config: str | Path | GimbalConfig | None = None) -> None:
        """Take a new config (default: re-read this one's file, e.g. after ``setup`` or
        ``calibrate`` wrote it), keeping the port: on ``sim``, the same simulated servos.
        Closes the connection first; :meth:`connect` again to move."""
        self.close()
        if not isinstance(config, GimbalConfig):
            path = self.config.source if config is None else config
            config = load_config(path, port=self.config.bus.port)
        self._take(config)

    def close(self) -> None:
        """Release the port (the servos keep holding their last goal, torque on); a live loop
        still on is braked to rest and closed first."""
        try:
            if self._live is not None:
                self._live.close()  # may raise a fault of the loop never raised before
        finally:
            if self._bus is not None:
                self._bus.close()
            self._bus, self._cycle = None, None

    def __enter__(self) -> Gimbal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def clock(self) -> Clock:
        """The clock moves are paced on."""
        if self._clock is None:
            self._clock = MonotonicClock()
        return self._clock

    @property
    def bus(self) -> DynamixelBus:
        """The connected driver (raises if not connected)."""
        if self._bus is None:
            raise InputError("the gimbal is not connected (use gimbalctl.open(...))")
        return self._bus

    @property
    def cycle(self) -> ControlCycle:
        """The control cycle of the connected gimbal."""
        if self._cycle is None:
            raise InputError("the gimbal is not connected (use gimbalctl.open(...))")
        return self._cycle

    # -- reading -------------------------------------------------------------------------------

    def joints(self) -> NDArray[np.float64]:
        """Present joint angles, rad, in joint order (one bus read; while live control runs,
        the latest cycle's readback)."""
        cycle = self.cycle
        if cycle.running and cycle.snapshot is not None:
            with cycle.condition:
                present = cycle.snapshot[1]
            return self.servo_map.to_rad(present)
        return self.servo_map.to_rad(self.bus.read_positions())

    def status(self) -> GimbalStatus:
        """Joint angles, camera orientation, every servo's health, and the control cycles run
        since connect (and how many were late)."""
        joints = self.joints()
        cycle = self.cycle
        return GimbalStatus(
            self.servo_map.names,
            joints,
            fk(self.geometry, joints),
            self.bus.read_health(),
            self.bus.torque_enabled(),
            cycles=cycle.cycles,
            late_cycles=cycle.late_cycles,
        )

    def scan(self) -> list[ServoInfo]:
        """Every servo that answers on the bus (broadcast Ping); needs no connect."""
        if self._bus is not None:
            return self._bus.scan()
        bus = self._make_bus()
        try:
            bus.open()
            return bus.scan()
        finally:
            bus.close()

    # -- planning and moving ----------------------------------------------------------------------

    def plan(
        self,
        waypoints: Sequence[Waypoint | Quaternion],
        *,
        smooth: bool = False,
        start: ArrayLike | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> Trajectory:
        """Plan (dry run, no motion) from ``start`` (rad; default the present joints, or the
        commanded ones while live control runs, or home when not connected) through
        ``waypoints``; ``progress(done, total)`` after each waypoint. Raises
        PlanError/LimitError."""
        if start is None and self._cycle is not None and self._cycle.running:
            start = list(self._cycle.source.goal)  # the commanded joints of the last cycle
        elif start is None:
            start = self.joints() if self._bus is not None else self.home_joints
        return plan(
            self.geometry,
            np.asarray(start, dtype=float),
            list(waypoints),
            rate_hz=self.settings.loop.rate_hz,
            max_camera_speed=self.settings.loop.max_camera_speed,
            smooth=smooth,
            progress=progress,
        )

    def run(
        self,
        trajectory: Trajectory,
        *,
        on_step: StepCallback | None = None,
        step_ticks: bool = False,
    ) -> MoveReport:
        """Stream an already planned ``trajectory`` (from :meth:`plan`) and wait for its final
        pose; returns the move's report.

        ``on_step(step, t, joints)`` is called after every control step with the step index,
        the sample time (s) and the present joint angles (rad, joint order); with
        ``step_ticks=True`` the third argument is the present positions in servo ticks (see
        :meth:`joints_from_ticks`). Raises LimitError before anything is sent if a sample maps
        outside a servo's range; on a fault mid-move every servo is stopped first.

        A servo whose torque is off is switched on (holding where it is) before the first
        goal, and said so: a warning in the log, a ``torque`` telemetry event and the report's
        ``torque_switched_on`` (servo IDs).

        While live control runs, the move replaces the live target (entered from the present
        motion without a stop, see :mod:`gimbalctl.control.join`) and this call waits for it
        on the live thread; a newer live command ends it (``report.replaced_by``).
        """
        callback = on_step
        if on_step is not None and not step_ticks:
            to_rad, user = self.servo_map.to_rad, on_step

            def callback(step: int, t: float, ticks: NDArray[Any]) -> None:
                user(step, t, to_rad(ticks))

        cycle = self.cycle
        move = cycle.planned(trajectory, callback)  # LimitError here, before any byte
        switched = self._torque_on_for_move()
        move.report.torque_switched_on = switched
        if self._live is not None and cycle.threaded:
            cycle.post("planned", move)
            try:
                self._live.cycle_until(lambda: move.done, None)
            except KeyboardInterrupt:
                cycle.post("stop", "Ctrl-C")  # the live thread brakes; close() holds
                raise
            if move.error is not None:
                raise move.error
            report = move.report
        else:
            report = cycle.play(move)
        self.last_report = report
        return report

    def _torque_on_for_move(self) -> list[int]:
        """Switch on the servos whose torque is off (after the move's ticks are validated)."""
        if self._live is not None:
            return []  # live control switched it on
        off = [sid for sid, on in self.bus.torque_enabled().items() if not on]
        if not off:
            return []
        self.bus.torque(True, ids=off)
        text = f"torque was off on servo ID {', '.join(map(str, off))}; switched on for the move"
        log.warning(text)
        self.telemetry.event(self.clock.now(), "torque", text, servo_ids=off)
        return off

    def follow(
        self,
        waypoints: Sequence[Waypoint | Quaternion],
        *,
        smooth: bool = False,
        on_step: StepCallback | None = None,
        step_ticks: bool = False,
    ) -> MoveReport:
        """Plan through ``waypoints`` from the present pose and run the move; validated whole
        before anything moves. Returns the move's report (``on_step``: see :meth:`run`)."""
        traj = self.plan(waypoints, smooth=smooth)
        return self.run(traj, on_step=on_step, step_ticks=step_ticks)

    @overload
    def move_to(
        self,
        orientation: Quaternion | ArrayLike,
        *,
        duration: float | None = ...,
        speed: float | None = ...,
        on_step: StepCallback | None = ...,
        degrees: bool = ...,
        wait: Literal[True] = ...,
    ) -> MoveReport: ...
    @overload
    def move_to(
        self, orientation: Quaternion | ArrayLike, *, degrees: bool = ..., wait: Literal[False]
    ) -> MoveHandle: ...
    def move_to(
        self,
        orientation: Quaternion | ArrayLike,
        *,
        duration: float | None = None,
        speed: float | None = None,
        on_step: StepCallback | None = None,
        step_ticks: bool = False,
        degrees: bool = False,
        wait: bool = True,
    ) -> MoveReport | MoveHandle:
        """Move the camera to ``orientation`` (yaw, pitch, roll in rad, or deg with
        ``degrees``) in ``duration`` s (min-jerk), at most ``speed`` rad/s, or as fast as the
        limits allow (``on_step``: see :meth:`run`). ``wait=False`` starts a jerk-limited live
        move (a background loop, see :meth:`live`) and returns its
        :class:`~gimbalctl.control.MoveHandle` at once. Inside :meth:`live` a planned move
        replaces the live target."""
        target = to_quaternion(orientation, "move_to: orientation", degrees=degrees)
        if not wait:
            if duration is not None or speed is not None or on_step is not None:
                raise InputError("move_to(wait=False): duration, speed and on_step need wait=True")
            live = self._live
            if live is None:
                live = self.live()
                self._live_implicit = True
            live.set_target(target)
            return MoveHandle(live, live.generation)
        waypoint = Waypoint(target, duration=duration, speed=speed)
        return self.follow([waypoint], on_step=on_step, step_ticks=step_ticks)

    def live(self, *, thread: bool = True) -> LiveControl:
        """Start live control (see :mod:`gimbalctl.control.live`): the control cycle runs
        until its ``close()`` (or the end of its ``with`` block) and follows ``set_target`` /
        ``set_rate`` from the present state; planned moves (:meth:`move_to`, :meth:`follow`,
        :meth:`look_at`, :meth:`home`) work inside it too. ``thread=False``: the caller runs
        the cycles with ``step()``. Raises InputError if live control is already on."""
        if self._live is not None:
            if not self._live_implicit:
                raise InputError("live control is already on: use it, or close() it first")
            self._live.close()  # the background loop of move_to(wait=False)
        self._live = LiveControl(self.cycle, thread=thread, on_close=self._forget_live)
        self._live_implicit = False
        return self._live

    def _forget_live(self) -> None:
        self._live, self._live_implicit = None, False

    def look_at(
        self, point: ArrayLike, *, duration: float | None = None, speed: float | None = None
    ) -> MoveReport:
        """Point the camera's x axis at ``point`` (m, base frame), horizon level."""
        target = look_at_quaternion(point)
        return self.move_to(target, duration=duration, speed=speed)

    @property
    def home_orientation(self) -> Quaternion:
        """The configured home pose (``[gimbal].home_ypr_deg``, intrinsic ZYX)."""
        return Quaternion.from_euler("ZYX", self.config.home)

    @property
    def home_joints(self) -> NDArray[np.float64]:
        """The joint angles of the home pose nearest all-zero joints, rad."""
        return np.array(self.geometry.home)

    def home(self) -> MoveReport:
        """Move to the configured home pose."""
        return self.move_to(self.home_orientation)

    def torque(self, on: bool) -> None:
        """Switch every servo's torque on (holding where it is) or off (free)."""
        self.bus.torque(on)

    # -- servo ticks -----------------------------------------------------------------------------

    @property
    def tick_limits(self) -> dict[int, tuple[int, int]]:
        """Servo ID -> (lowest, highest) goal tick its joint's angle range allows (inclusive)."""
        lows, highs = self.servo_map.tick_min.tolist(), self.servo_map.tick_max.tolist()
        return {
            sid: (lo, hi) for sid, lo, hi in zip(self.config.servo_ids, lows, highs, strict=True)
        }

    def joints_from_ticks(self, ticks: ArrayLike) -> NDArray[np.float64]:
        """Joint angles (rad) of servo positions ``ticks`` (joint order, as ``on_step`` gets)."""
        return self.servo_map.to_rad(ticks)

    def simulated_goals(self) -> list[tuple[int, int]]:
        """Every Goal Position the in-process simulator has received, oldest first, as
        (servo ID, ticks); raises InputError unless the port is ``sim``."""
        if self.simulator is None:
            raise InputError("simulated_goals: the port is not the in-process simulator (sim)")
        return [(goal.servo_id, goal.position) for goal in self.simulator.recorder.goals]

    # -- bring-up and services (functions in bringup / services over the settings) ---------

    def _closed_for(self, step: str) -> None:
        if self._bus is not None:
            raise InputError(f"{step}: close the gimbal first ({step} opens the port itself)")

    def doctor(
        self, *, sysfs: str | Path | None = None, proc: str | Path | None = None
    ) -> DoctorReport:
        """Check the host and the bus without writing anything -> a
        :class:`~gimbalctl.dynamixel.doctor.DoctorReport` (``.ok``, ``.lines()``,
        ``.as_dict()``). ``sysfs`` / ``proc``: where the OS facts are read (default ``/sys``,
        ``/proc``). Not while connected (it opens the port itself)."""
        self._closed_for("doctor")
        return bringup.doctor(self.settings, self._port_source(), sysfs=sysfs, proc=proc)

    def servo_setup(self) -> ServoSetup:
        """Scans and ID / baud-rate assignment on this gimbal's port (servos connected one at
        a time; see :class:`~gimbalctl.dynamixel.setup.ServoSetup`). Not while connected."""
        self._closed_for("setup")
        return bringup.servo_setup(self.settings, self._port_source())

    def calibrator(self) -> Calibrator:
        """Zero-tick and direction measurements on the configured servos, torque off (a
        context manager; see :class:`~gimbalctl.dynamixel.calibration.Calibrator`)."""
        self._closed_for("calibrate")
        return bringup.calibrator(self.settings, self._port(), self._clock)

    @contextmanager
    def record(self, path: str | Path, *, live_view_port: int | None = None) -> Iterator[Recorder]:
        """Record every cycle, health read and event of this gimbal's moves (planned and live)
        into the MCAP file ``path`` while the block runs; opens in Foxglove as it is. Written
        from a thread of its own (see :mod:`gimbalctl.recording`); raises InputError before
        anything moves if the file cannot be created. ``live_view_port``: also serve it live
        to Foxglove on 127.0.0.1 at that port (0: any free one)."""
        with services.record(
            self.settings, self.telemetry, path, live_view_port=live_view_port
        ) as recorder:
            yield recorder

    def serve_mavlink(
        self,
        url: str | None = None,
        *,
        settings: MavlinkConfig | None = None,
        ready: Callable[[Any], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> Any:
        """Run as a MAVLink gimbal device (Gimbal Protocol v2, :mod:`gimbalctl.mavlink`) on
        ``url`` (pymavlink connection string; default ``udpin:127.0.0.1:14560``) with live
        control in a background thread, until ``should_stop()`` or Ctrl-C/SIGTERM; then brake,
        hold and release the link. ``settings``: the config's ``[mavlink]`` section by
        default; ``ready(device)`` is called once serving starts. Returns the device."""
        return services.serve_mavlink(
            self.settings,
            url,
            home=self.home_orientation,
            clock=self.clock,
            start_live=self.live,
            mavlink=settings,
            ready=ready,
            should_stop=should_stop,
        )

    def serve_ros2(self, settings: Ros2Config | None = None, **options: Any) -> Any:
        """Run as ROS 2 node ``/gimbal`` on live control until ``should_stop()`` or
        Ctrl-C/SIGTERM, then brake, hold and leave the graph (:mod:`gimbalctl.ros2`; options
        ``backend``, ``ready``, ``should_stop``: :func:`~gimbalctl.ros2.serve.serve_gimbal`).
        ``settings``: the config's ``[ros2]`` section by default. Returns the node logic."""
        from gimbalctl.formats.ros2config import ros2_config
        from gimbalctl.ros2.serve import serve_gimbal

        counters = lambda: dict(vars(self.bus.stats))  # noqa: E731
        return serve_gimbal(self, settings or ros2_config(self.config), counters=counters,
                            **options)

def open(
    config: str | Path | GimbalConfig | None = None,
    port: str | None = None,
    *,
    clock: Clock | None = None,
    connect: bool = True,
    torque: bool | None = True,
) -> Gimbal:
    """Open a gimbal from its config file (default: the built-in simulated gimbal).

    Parameters
    ----------
    config : path, name, GimbalConfig or None
        The TOML file, or the name of a packaged config (``"sim"``: the built-in simulator,
        ``"gimbal"``: the default gimbal on ``/dev/ttyUSB0``; :func:`packaged_configs`), or an
        already loaded config. A path that exists wins over a packaged name.
    port : str or None
        Overrides the port: ``/dev/ttyUSB0``, ``socket://127.0.0.1:P``, ``sim``.
    clock : Clock or None
        The clock to pace moves on (inject a virtual one in tests).
    connect : bool
        Connect now (ping, configure, torque on); False for planning only.
    torque : bool or None
        At connect: True switches torque on, None leaves it as found, False switches it off.
    """
    if not isinstance(config, GimbalConfig):
        path = default_config_path() if config is None else find_config(config)
        config = load_config(path, port=port)
    elif port is not None:
        raise InputError("port: give it to load_config() when passing a loaded GimbalConfig")
    gimbal = Gimbal(config, clock=clock)
    if connect:
        gimbal.connect(torque=torque)
    return gimbal
