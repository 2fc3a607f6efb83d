"""The gimbal configuration: one TOML file, validated once into frozen, typed objects.

Degrees live only in the file (keys ending ``_deg``, ``_deg_s``, ``_deg_s2``); every object here
holds radians and seconds. Precedence of the port: the file's ``[bus].port`` < the environment
variable ``GIMBALCTL_PORT`` < the ``port`` argument (the CLI's ``--port``).

Every error is a :class:`~gimbalctl.errors.ConfigError` naming the file, the key and the bad
value; unknown keys are refused. See ``config/gimbal.toml`` for every key, documented.

Owns the config's types (:class:`GimbalConfig` and its parts), their validation and the
packaged default (:func:`default_config_path`). ``control.rate_hz`` is refused above the rate the
bus can carry (:func:`gimbalctl.dynamixel.budget.max_rate_hz` of :func:`bus_timing`). Imports the
TOML reader, the error tree, the servo models (to check a joint's range against its servo's
ticks), the bus budget (pure arithmetic) and the rotation's Euler sequences; must not import
the driver's bus, planning, the controller, ``Gimbal``, the CLI or the simulator (the
``[simulator]`` section is the simulator's to validate).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gimbalctl.dynamixel import budget
from gimbalctl.dynamixel.models import get_model
from gimbalctl.errors import ConfigError, InputError
from gimbalctl.formats.tomlreader import TableReader, read_toml
from gimbalctl.rotation.euler import SEQUENCES

__all__ = [
    "LIMIT_RANGES",
    "PORT_ENV",
    "BusConfig",
    "ControlConfig",
    "GimbalConfig",
    "JointConfig",
    "bus_timing",
    "load_config",
    "parse_config",
]

PORT_ENV = "GIMBALCTL_PORT"
MAX_SPEED_DEG_S = 10_000.0  # a joint or camera speed above this is no servo's, deg/s
MAX_TURN_DEG = 36_000.0  # a joint range end beyond 100 turns is no gimbal's, deg
#: key -> (lowest, highest, unit) of a joint's motion limits: below the lowest a move of a
#: few degrees takes hours (and timing loses its precision), above the highest no servo goes
LIMIT_RANGES: dict[str, tuple[float, float, str]] = {
    "max_speed_deg_s": (0.01, MAX_SPEED_DEG_S, "deg/s"),
    "max_accel_deg_s2": (0.01, 1e6, "deg/s²"),
    "max_jerk_deg_s3": (0.1, 1e8, "deg/s³"),
}
_BAUDRATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)


@dataclass(frozen=True)
class BusConfig:
    """Where and how to talk to the servos.

    Attributes: ``port`` (device path, ``socket://127.0.0.1:P`` or ``sim``), ``baudrate``
    (bit/s), ``protocol`` (1.0 or 2.0), ``latency_timer_ms`` (ms, the USB adapter's latency
    timer), ``retries`` (bounded retries of a failed read).
    """

    port: str
    baudrate: int
    protocol: float
    latency_timer_ms: float
    retries: int


@dataclass(frozen=True)
class ControlConfig:
    """How moves are streamed.

    Attributes: ``rate_hz`` (Hz), ``watchdog_s`` (s, Bus Watchdog; 0 disables it),
    ``return_delay_s`` (s), ``position_tolerance`` (rad), ``settle_timeout_s`` (s),
    ``max_camera_speed`` (rad/s or None for no cap), ``status_rate_hz`` (Hz).
    """

    rate_hz: float
    watchdog_s: float
    return_delay_s: float
    position_tolerance: float
    settle_timeout_s: float
    max_camera_speed: float | None
    status_rate_hz: float


@dataclass(frozen=True)
class JointConfig:
    """One joint and the servo that drives it.

    Attributes: ``name``; ``servo_id``; ``model`` (e.g. ``"XM430-W350"``); ``zero_tick`` (the
    servo tick at joint angle 0); ``direction`` (+1 or -1); ``min_angle``/``max_angle`` (rad);
    ``continuous`` (turns without limit, slip ring); ``max_speed`` (rad/s); ``max_accel``
    (rad/s²); ``max_jerk`` (rad/s³, None when ``max_jerk_deg_s3`` is absent).
    """

    name: str
    servo_id: int
    model: str
    zero_tick: int
    direction: int
    min_angle: float
    max_angle: float
    continuous: bool
    max_speed: float
    max_accel: float
    max_jerk: float | None = None


@dataclass(frozen=True)
class GimbalConfig:
    """A whole validated configuration.

    Attributes: ``source`` (the file, for messages), ``bus``, ``control``, ``sequence`` (SciPy
    Euler string of the axis chain, base to camera), ``home`` (yaw, pitch, roll in rad),
    ``joints`` (base to camera), ``raw`` (the parsed file, handed to the simulator).
    """

    source: str
    bus: BusConfig
    control: ControlConfig
    sequence: str
    home: tuple[float, float, float]
    joints: tuple[JointConfig, ...]
    raw: Mapping[str, Any]

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """The servo IDs in joint order."""
        return tuple(j.servo_id for j in self.joints)


def load_config(
    path: str | Path,
    *,
    port: str | None = None,
    env: Mapping[str, str] | None = None,
) -> GimbalConfig:
    """Read and validate a configuration file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    port : str or None
        Overrides the port (highest precedence), e.g. from ``--port``.
    env : Mapping or None
        The environment to read ``GIMBALCTL_PORT`` from; ``os.environ`` by default.
    """
    return parse_config(read_toml(path), source=str(path), port=port, env=env)


def parse_config(
    data: Mapping[str, Any],
    *,
    source: str = "<config>",
    port: str | None = None,
    env: Mapping[str, str] | None = None,
) -> GimbalConfig:
    """Validate an already parsed configuration mapping (see :func:`load_config`)."""
    top = TableReader(data, source)
    bus = _read_bus(top.table("bus", required=True), port, os.environ if env is None else env)
    control_table = top.table("control")
    control = _read_control(control_table)
    gimbal = top.table("gimbal")
    sequence = gimbal.string("sequence", "ZYX", choices=SEQUENCES)
    home_deg = gimbal.numbers("home_ypr_deg", 3, [0.0, 0.0, 0.0])
    if any(abs(a) > 360.0 for a in home_deg):
        raise gimbal.error("home_ypr_deg", f"{list(home_deg)} deg: each angle is within ±360 deg")
    home = tuple(math.radians(a) for a in home_deg)
    gimbal.finish()
    joints = tuple(_read_joint(t) for t in top.tables("joint"))
    _check_joints(top, joints)
    _check_rate(control_table, bus, control, joints)
    top.skip("simulator")  # the simulator's own section; `python -m simulator` validates it
    top.skip("mavlink")  # the MAVLink device's section; formats/mavlinkconfig.py validates it
    top.skip("ros2")  # the ROS 2 node's section; formats/ros2config.py validates it
    top.finish()
    return GimbalConfig(source, bus, control, sequence, home, joints, data)  # type: ignore[arg-type]


def _read_bus(t: TableReader, port: str | None, env: Mapping[str, str]) -> BusConfig:
    file_port = t.string("port")
    chosen = port or env.get(PORT_ENV) or file_port
    if any(ord(c) < 32 for c in chosen):  # a NUL (or a control character) names no device
        given = "--port" if port else PORT_ENV if env.get(PORT_ENV) else None
        text = f"{chosen!r} contains a NUL byte or a control character; no device has that name"
        if given is None:
            raise t.error("port", text)
        raise ConfigError(f"{given}: {text}")
    bus = BusConfig(
        port=chosen,
        baudrate=int(t.integer("baudrate", 1_000_000)),
        protocol=t.number("protocol", 2.0),
        latency_timer_ms=t.number("latency_timer_ms", 1, low=0, high=16, unit="ms"),
        retries=t.integer("retries", 2, low=0, high=10),
    )
    if bus.baudrate not in _BAUDRATES:
        raise t.error("baudrate", f"{bus.baudrate} is not one of {_BAUDRATES}")
    if bus.protocol not in (1.0, 2.0):
        raise t.error("protocol", f"{bus.protocol!r} is not 1.0 or 2.0")
    t.finish()
    return bus


def _read_control(t: TableReader) -> ControlConfig:
    watchdog_ms = t.number("watchdog_ms", 100, low=0, high=2540, unit="ms")
    if watchdog_ms % 20:
        raise t.error("watchdog_ms", f"{watchdog_ms!r} is not a multiple of 20 ms (its unit)")
    return_delay_us = t.number("return_delay_us", 0, low=0, high=508, unit="µs")
    if return_delay_us % 2:
        raise t.error("return_delay_us", f"{return_delay_us!r} is not a multiple of 2 µs")
    cap = t.number("max_camera_speed_deg_s", 0, low=0, high=MAX_SPEED_DEG_S, unit="deg/s")
    control = ControlConfig(
        rate_hz=t.number("rate_hz", 100, low=1, high=10_000, unit="Hz"),  # and: _check_rate
        watchdog_s=watchdog_ms / 1000,
        return_delay_s=return_delay_us / 1e6,
        position_tolerance=math.radians(
            t.number("position_tolerance_deg", 0.5, low=0.001, high=10.0, unit="deg")
        ),
        settle_timeout_s=t.number("settle_timeout_s", 2.0, positive=True, high=60.0, unit="s"),
        max_camera_speed=math.radians(cap) if cap > 0 else None,
        status_rate_hz=t.number("status_rate_hz", 5, low=0.01, high=100.0, unit="Hz"),
    )
    t.finish()
    return control


def bus_timing(
    bus: BusConfig, control: ControlConfig, joints: tuple[JointConfig, ...]
) -> budget.BusTiming:
    """The bus budget's parameters of a config (:mod:`gimbalctl.dynamixel.budget`).

    Fast Sync Read is assumed when every joint's servo model has it on this protocol (the
    driver decides at connect from the firmware: X430 v45+); the latency timer counts only on a
    serial device other than a pty (:func:`~gimbalctl.dynamixel.budget.latency_for_port`).
    """
    fast = bus.protocol == 2.0 and all(
        get_model(j.model).fast_sync_read_firmware is not None for j in joints
    )
    return budget.BusTiming(
        baudrate=bus.baudrate,
        servos=len(joints),
        protocol=bus.protocol,
        fast_sync_read=fast,
        return_delay_s=control.return_delay_s,
        latency_s=budget.latency_for_port(bus.port, bus.latency_timer_ms),
    )


def _check_rate(
    t: TableReader, bus: BusConfig, control: ControlConfig, joints: tuple[JointConfig, ...]
) -> None:
    """Refuse a ``rate_hz`` above what the bus can carry (:func:`budget.max_rate_hz`)."""
    timing = bus_timing(bus, control, joints)
    best = budget.max_rate_hz(timing, control.status_rate_hz)
    if control.rate_hz <= best:
        return
    assumed = ""
    if timing.fast:
        plain = budget.max_rate_hz(budget.with_read(timing, False), control.status_rate_hz)
        assumed = (
            "; Fast Sync Read is assumed (the servos' firmware decides at connect; with Sync "
            f"Read the limit is {budget.floor_hz(plain):,} Hz)"
        )
    raise t.error(
        "rate_hz",
        f"{control.rate_hz:g} Hz is above the {budget.floor_hz(best):,} Hz this bus can carry "
        f"({budget.describe(timing)}, health reads at {control.status_rate_hz:g} Hz){assumed}; "
        "lower it, or raise [bus].baudrate, lower return_delay_us or the latency timer",
    )


def _read_joint(t: TableReader) -> JointConfig:
    direction = t.integer("direction", 1)
    if direction not in (1, -1):
        raise t.error("direction", f"{direction!r} is not 1 or -1")
    joint = JointConfig(
        name=t.string("name"),
        servo_id=t.integer("id", low=0, high=252),
        model=t.string("model"),
        zero_tick=t.integer("zero_tick", 2048, low=0, high=1 << 20),  # and: the model's ticks
        direction=direction,
        min_angle=_angle(t, "min_deg", -180.0),
        max_angle=_angle(t, "max_deg", 180.0),
        continuous=t.boolean("continuous", False),
        max_speed=_limit(t, "max_speed_deg_s"),
        max_accel=_limit(t, "max_accel_deg_s2"),
        max_jerk=_limit(t, "max_jerk_deg_s3") if t.has("max_jerk_deg_s3") else None,
    )
    if not joint.min_angle < joint.max_angle:
        raise t.error(
            "max_deg",
            f"{math.degrees(joint.max_angle):g} must be greater than min_deg "
            f"{math.degrees(joint.min_angle):g}",
        )
    _check_servo_range(t, joint)
    t.finish()
    return joint


def _check_servo_range(t: TableReader, joint: JointConfig) -> None:
    """The model must exist, and (but for a continuous joint, whose servo turns without a tick
    range) the joint's angle range must map into its tick range."""
    try:
        model = get_model(joint.model)
    except InputError as exc:
        raise t.error("model", str(exc)) from None
    if not model.tick_min <= joint.zero_tick <= model.tick_max:
        raise t.error(
            "zero_tick",
            f"{joint.zero_tick} is outside {model.name}'s ticks "
            f"[{model.tick_min}, {model.tick_max}]",
        )
    if joint.continuous:  # Extended Position Mode: the angle keys bound no tick range
        return
    for key, angle in (("min_deg", joint.min_angle), ("max_deg", joint.max_angle)):
        tick = joint.zero_tick + joint.direction * angle * model.ticks_per_rad
        if not model.tick_min - 0.5 <= tick <= model.tick_max + 0.5:
            raise t.error(
                key,
                f"{math.degrees(angle):g} deg is tick {tick:.0f} with zero_tick {joint.zero_tick}"
                f" and direction {joint.direction:+d}, outside {model.name}'s ticks "
                f"[{model.tick_min}, {model.tick_max}]",
            )


def _angle(t: TableReader, key: str, default: float) -> float:
    """A joint range's end, deg, within ±:data:`MAX_TURN_DEG`, as radians."""
    return math.radians(t.number(key, default, low=-MAX_TURN_DEG, high=MAX_TURN_DEG, unit="deg"))


def _limit(t: TableReader, key: str) -> float:
    """A joint's speed, acceleration or jerk limit (:data:`LIMIT_RANGES`) as radians."""
    low, high, unit = LIMIT_RANGES[key]
    return math.radians(t.number(key, low=low, high=high, unit=unit))


def _check_joints(top: TableReader, joints: tuple[JointConfig, ...]) -> None:
    if len(joints) != 3:
        raise top.error("joint", f"a gimbal has 3 joints, the file lists {len(joints)}")
    for field, label in (("servo_id", "id"), ("name", "name")):
        values = [getattr(j, field) for j in joints]
        for i, value in enumerate(values):
            if value in values[:i]:
                raise top.error(f"joint[{i}].{label}", f"{value!r} is used by two joints")


def default_config_path() -> Path:
    """The packaged simulator configuration (``gimbalctl/data/sim.toml``)."""
    return Path(__file__).parents[1] / "data" / "sim.toml"
