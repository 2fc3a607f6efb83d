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

Owns the :class:`Gimbal` façade, which joins the wings: the config (formats), the planner
(planning), the servo map and the controller, and the driver (dynamixel). It is the only code
that builds the simulated port: for ``sim`` it makes the ``simulator.SimulatedBus`` and its
``simulator.InProcessPort`` and hands the port object to the driver, and it translates the
simulator's config errors into :class:`~gimbalctl.errors.ConfigError` in one place
(:func:`simulated_bus`). Imports the ``simulator`` package lazily and only its public names;
must not import the CLI.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.bringup import BringUp
from gimbalctl.clock import Clock, MonotonicClock
from gimbalctl.controller import Controller, MoveReport
from gimbalctl.dynamixel.bus import ConnectReport, DynamixelBus, ServoHealth, ServoInfo, ServoSpec
from gimbalctl.errors import ConfigError, InputError
from gimbalctl.formats.config import GimbalConfig, default_config_path, load_config
from gimbalctl.formats.geometry import geometry_from_config
from gimbalctl.formats.packaged import find_config, packaged_configs
from gimbalctl.live import LiveControl, MoveHandle
from gimbalctl.live.inputs import as_quaternion
from gimbalctl.planning.kinematics import fk
from gimbalctl.planning.lookat import look_at as _look_at
from gimbalctl.planning.planner import plan
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.services import Services
from gimbalctl.servo_map import ServoMap
from gimbalctl.telemetry import Telemetry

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


@dataclass(frozen=True)
class GimbalStatus:
    """A snapshot: ``joints`` (rad, joint order), ``quaternion`` (camera, xyzw), ``servos``
    (servo ID -> :class:`~gimbalctl.dynamixel.bus.ServoHealth`), ``names`` (joint names),
    ``torque`` (servo ID -> torque on)."""

    names: tuple[str, ...]
    joints: NDArray[np.float64]
    quaternion: Quaternion
    servos: dict[int, ServoHealth]
    torque: dict[int, bool] = field(default_factory=dict)

    @property
    def joints_deg(self) -> dict[str, float]:
        """Joint angles in degrees, by joint name."""
        return {n: math.degrees(a) for n, a in zip(self.names, self.joints, strict=True)}

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (degrees, quaternion as x, y, z, w, per-servo data)."""
        return {
            "joints_deg": self.joints_deg,
            "quaternion_xyzw": [float(c) for c in self.quaternion.as_xyzw()],
            "ypr_deg": [float(a) for a in self.quaternion.as_euler("ZYX", degrees=True)],
            "servos": {
                str(sid): {
                    "temperature_c": h.temperature_c,
                    "voltage_v": round(h.voltage_v, 2),
                    "hardware_error": h.hardware_error,
                    "errors": list(h.errors),
                    "torque": self.torque.get(sid),
                }
                for sid, h in self.servos.items()
            },
        }


def to_quaternion(
    orientation: Quaternion | ArrayLike, where: str = "orientation", *, degrees: bool = False
) -> Quaternion:
    """A :class:`Quaternion`, or (yaw, pitch, roll) in rad (deg with ``degrees``; intrinsic
    ZYX), as a Quaternion; radians beyond one turn are refused (:mod:`gimbalctl.live.inputs`)."""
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


class Gimbal(BringUp, Services):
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
        self.config = config
        self.geometry = geometry_from_config(config)
        self.servo_map = ServoMap.from_joints(config.joints)
        self.connect_report: ConnectReport | None = None
        self.last_report: MoveReport | None = None
        self.telemetry = Telemetry()
        self._clock = clock
        self._bus: DynamixelBus | None = None
        self._controller: Controller | None = None
        self._live: LiveControl | None = None
        self._live_implicit = False  # started by move_to(wait=False), ended by a planned move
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
        control = self.config.control
        self._controller = Controller(
            bus,
            self.servo_map,
            self.clock,
            rate_hz=control.rate_hz,
            status_rate_hz=control.status_rate_hz,
            tolerance=control.position_tolerance,
            settle_timeout_s=control.settle_timeout_s,
            telemetry=self.telemetry,
        )
        return self.connect_report

    def _servo_specs(self) -> list[ServoSpec]:
        return [
            ServoSpec(j.servo_id, j.model, int(lo), int(hi), multi_turn=j.continuous)
            for j, lo, hi in zip(
                self.config.joints, self.servo_map.tick_min, self.servo_map.tick_max, strict=True
            )
        ]

    def _port(self) -> Any:
        """The port name, or a new port object on the in-process simulator."""
        if self.simulator is not None:
            import simulator

            return simulator.InProcessPort(self.simulator)  # the one simulated port
        return self.config.bus.port

    def _make_bus(self) -> DynamixelBus:
        bus_cfg, control = self.config.bus, self.config.control
        return DynamixelBus(
            self._port(),
            self._servo_specs(),
            baudrate=bus_cfg.baudrate,
            protocol=bus_cfg.protocol,
            latency_ms=bus_cfg.latency_timer_ms,
            retries=bus_cfg.retries,
            return_delay_us=round(control.return_delay_s * 1e6),
            watchdog_ms=round(control.watchdog_s * 1000) if bus_cfg.protocol == 2.0 else 0,
            clock=self._clock,
        )

    def reload_config(self, config: str | Path | GimbalConfig | None = None) -> None:
        """Take a new config (default: re-read this one's file, e.g. after ``setup`` or
        ``calibrate`` wrote it), keeping the port: on ``sim``, the same simulated servos.
        Closes the connection first; :meth:`connect` again to move."""
        self.close()
        if not isinstance(config, GimbalConfig):
            path = self.config.source if config is None else config
            config = load_config(path, port=self.config.bus.port)
        self.config = config
        self.geometry = geometry_from_config(config)
        self.servo_map = ServoMap.from_joints(config.joints)

    def close(self) -> None:
        """Release the port (the servos keep holding their last goal, torque on); a live loop
        still on is braked to rest and closed first."""
        try:
            if self._live is not None:
                self._live.close()  # may raise a fault of the loop never raised before
        finally:
            if self._bus is not None:
                self._bus.close()
            self._bus = self._controller = None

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
    def controller(self) -> Controller:
        """The controller of the connected gimbal."""
        if self._controller is None:
            raise InputError("the gimbal is not connected (use gimbalctl.open(...))")
        return self._controller

    # -- reading -------------------------------------------------------------------------------

    def joints(self) -> NDArray[np.float64]:
        """Present joint angles, rad, in joint order (one bus read)."""
        return self.controller.present_joints()

    def status(self) -> GimbalStatus:
        """Joint angles, camera orientation and every servo's health."""
        joints = self.joints()
        return GimbalStatus(
            self.servo_map.names,
            joints,
            fk(self.geometry, joints),
            self.bus.read_health(),
            self.bus.torque_enabled(),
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
    ) -> Trajectory:
        """Plan (dry run, no motion) from ``start`` (rad; default the present joints, or home
        when not connected) through ``waypoints``. Raises PlanError/LimitError."""
        if start is None:
            start = self.joints() if self._bus is not None else self.home_joints
        return plan(
            self.geometry,
            np.asarray(start, dtype=float),
            list(waypoints),
            rate_hz=self.config.control.rate_hz,
            max_camera_speed=self.config.control.max_camera_speed,
            smooth=smooth,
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
        """
        self._end_live("a planned move")
        callback = on_step
        if on_step is not None and not step_ticks:
            to_rad, user = self.servo_map.to_rad, on_step

            def callback(step: int, t: float, ticks: NDArray[Any]) -> None:
                user(step, t, to_rad(ticks))

        switched = self._torque_on_for_move(trajectory)
        self.last_report = self.controller.run(trajectory, callback)
        self.last_report.torque_switched_on = switched
        return self.last_report

    def _torque_on_for_move(self, trajectory: Trajectory) -> list[int]:
        """Switch on the servos whose torque is off (after the move's ticks are validated)."""
        off = [sid for sid, on in self.bus.torque_enabled().items() if not on]
        if not off:
            return []
        self.servo_map.to_ticks(trajectory.joints)  # LimitError here, before any byte goes out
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
        :class:`~gimbalctl.live.MoveHandle` at once."""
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
        """Start live control (see :mod:`gimbalctl.live.loop`): a loop that owns the bus until
        its ``close()`` (or the end of its ``with`` block) and follows ``set_target`` /
        ``set_rate`` from the present state. ``thread=False``: the caller runs the cycles with
        ``step()``. Raises InputError if live control is already on."""
        if self._live is not None:
            if not self._live_implicit:
                raise InputError("live control is already on: use it, or close() it first")
            self._end_live("live()")
        control = self.config.control
        self._live = LiveControl(
            self.bus,
            self.servo_map,
            self.geometry,
            self.clock,
            self.telemetry,
            rate_hz=control.rate_hz,
            status_rate_hz=control.status_rate_hz,
            tolerance=control.position_tolerance,
            thread=thread,
            on_close=self._forget_live,
        )
        self._live_implicit = False
        return self._live

    def _forget_live(self) -> None:
        self._live, self._live_implicit = None, False

    def _end_live(self, what: str) -> None:
        """Close the background loop of ``move_to(wait=False)``; refuse while the caller's own
        live loop is on."""
        if self._live is None:
            return
        if not self._live_implicit:
            raise InputError(f"{what}: live control is on; close() it first")
        self._live.close()

    def look_at(
        self, point: ArrayLike, *, duration: float | None = None, speed: float | None = None
    ) -> MoveReport:
        """Point the camera's x axis at ``point`` (m, base frame), horizon level."""
        target = _look_at(np.asarray(point, dtype=float))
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

    # -- MAVLink -----------------------------------------------------------------------------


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
