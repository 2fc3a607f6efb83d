"""Connect-time configuration of every servo, and the :class:`ConnectReport` of what it did.

Sequence (run by :meth:`DynamixelBus.connect`): Ping each servo (the first until it answers)
and check its model; per servo, Status Return Level 2; no latched hardware error; with torque
off only if an EEPROM item must change: Return Delay Time, Min/Max Position Limit = the spec's
tick range (not for a multi-turn servo: Extended Position Mode ignores them), Operating Mode
= position (Extended Position for ``multi_turn``), Drive Mode = normal direction and
velocity-based profile; then Profile Velocity/Acceleration; a tripped Bus Watchdog is cleared
(reported) and left disarmed; then the choice of Fast Sync Read. Torque on is the bus's last step.

EEPROM items are written only when they differ from what the servo holds (EEPROM wears), and
torque is switched off only for such writes. Imports the link, protocol, discovery, watchdog,
models and servos; must not import the bus.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from gimbalctl.dynamixel import discovery, watchdog
from gimbalctl.dynamixel.link import Link
from gimbalctl.dynamixel.models import (
    DRIVE_MODE_REVERSE,
    DRIVE_MODE_TIME_BASED,
    OPERATING_MODE_EXTENDED_POSITION,
    OPERATING_MODE_POSITION,
    RETURN_DELAY_UNIT_US,
)
from gimbalctl.dynamixel.servos import ServoInfo, ServoSpec, whole_number
from gimbalctl.errors import (
    BusTimeoutError,
    InputError,
    ModelMismatchError,
    ServoAlarmError,
    ServoStatusError,
)

__all__ = [
    "ConnectReport",
    "choose_fast_sync_read",
    "configure",
    "configure_ram",
    "find_servos",
    "return_delay_option",
]


@dataclass
class ConnectReport:
    """What :meth:`DynamixelBus.connect` found and changed.

    Attributes
    ----------
    servos : dict
        ID -> :class:`ServoInfo`.
    fast_sync_read : bool
        Whether streaming reads use Fast Sync Read.
    written : dict
        ID -> list of ``"item old -> new"`` for every item the connect sequence changed.
    watchdog_cleared : list
        IDs whose Bus Watchdog had tripped (latched) and was cleared.
    torque_found : dict
        ID -> whether its torque was on before connect changed anything.
    """

    servos: dict[int, ServoInfo] = field(default_factory=dict)
    fast_sync_read: bool = False
    written: dict[int, list[str]] = field(default_factory=dict)
    watchdog_cleared: list[int] = field(default_factory=list)
    torque_found: dict[int, bool] = field(default_factory=dict)


def return_delay_option(value: int | float | None) -> int | None:
    """The ``return_delay_us`` option checked: None, or an even whole number of µs 0..508."""
    us: int | None = whole_number(value, "return_delay_us")
    if us is not None and not (
        0 <= us <= 254 * RETURN_DELAY_UNIT_US and us % RETURN_DELAY_UNIT_US == 0
    ):
        raise InputError(f"return_delay_us must be an even integer 0..508, got {us!r}")
    return us


def find_servos(link: Link, servos: Sequence[ServoSpec], timeout_s: float) -> ConnectReport:
    """Ping every servo (the first for up to ``timeout_s``, s) and check its model number."""
    report = ConnectReport()
    for k, spec in enumerate(servos):
        if k == 0:
            info = discovery.first_contact(link, spec.servo_id, timeout_s)
        else:
            info = discovery.ping(link, spec.servo_id, retries=None, alert_ok=True)
        report.servos[spec.servo_id] = info
        if info.model_number != spec.servo_model.model_number:
            raise ModelMismatchError(
                f"Ping reports model number {info.model_number} ({info.model_name}), "
                f"configured {spec.servo_model.name} ({spec.servo_model.model_number})",
                servo_id=spec.servo_id,
            )
    return report


def configure(
    link: Link, servos: Sequence[ServoSpec], return_delay_us: int | None, report: ConnectReport
) -> None:
    """Configure every servo (see the module docstring); changes go into ``report``."""
    protocol = link.protocol
    for spec in servos:
        _ensure_status_return_level(link, spec)
        if protocol.has_hardware_error_status:
            _check_no_alarm(link, spec)
        written = _configure_eeprom(link, spec, return_delay_us)
        written += configure_ram(link, spec)
        if protocol.has_bus_watchdog and watchdog.clear(link, spec.servo_id):
            report.watchdog_cleared.append(spec.servo_id)
        if written:
            report.written[spec.servo_id] = written


def choose_fast_sync_read(
    link: Link, servos: Sequence[ServoSpec], report: ConnectReport, option: bool | None
) -> bool:
    """Whether to stream with Fast Sync Read: ``option`` if given, else when every servo's
    firmware supports it; never where the protocol lacks it."""
    if not link.protocol.has_fast_sync_read or not servos:
        return False
    if option is not None:
        return bool(option)
    for spec in servos:
        need = spec.servo_model.fast_sync_read_firmware
        if need is None or report.servos[spec.servo_id].firmware < need:
            return False
    return True


def configure_ram(link: Link, spec: ServoSpec) -> list[str]:
    """Write the spec's profile (RAM items) where it differs; ``"item old -> new"`` each."""
    sid, m = spec.servo_id, spec.servo_model
    wanted: dict[str, int] = {}
    if m.has("profile_velocity"):
        wanted["profile_velocity"] = m.velocity_to_units(spec.profile_velocity_rad_s)
        wanted["profile_acceleration"] = m.accel_to_units(spec.profile_accel_rad_s2)
    elif m.has("moving_speed"):
        wanted["moving_speed"] = m.velocity_to_units(spec.profile_velocity_rad_s)
    written = []
    for item, value in wanted.items():
        old = link.read_item(sid, item, alert_ok=True)
        if old != value:
            link.write_item(sid, item, value, alert_ok=True)
            written.append(f"{item} {old} -> {value}")
    return written


def _ensure_status_return_level(link: Link, spec: ServoSpec) -> None:
    """Make the servo answer every instruction (Status Return Level 2)."""
    sid = spec.servo_id
    try:
        level = link.read_item(sid, "status_return_level", alert_ok=True)
    except BusTimeoutError:
        level = 0  # answers Ping only
    if level != 2:
        ci = spec.servo_model.item("status_return_level")
        link.write_without_status(sid, ci.address, [2])
        if link.read_item(sid, "status_return_level", alert_ok=True) != 2:
            raise ServoStatusError("Status Return Level could not be set to 2", servo_id=sid)


def _check_no_alarm(link: Link, spec: ServoSpec) -> None:
    bits = link.read_item(spec.servo_id, "hardware_error_status", alert_ok=True)
    if bits:
        names = ", ".join(spec.servo_model.hardware_error_names(bits))
        raise ServoAlarmError(
            f"Hardware Error Status 0x{bits:02X} ({names}) is latched; torque stays off "
            "until the servo is rebooted (DynamixelBus.reboot)",
            servo_id=spec.servo_id,
        )


def _configure_eeprom(link: Link, spec: ServoSpec, return_delay_us: int | None) -> list[str]:
    sid, m = spec.servo_id, spec.servo_model
    wanted: dict[str, int] = {}
    if return_delay_us is not None:
        wanted["return_delay_time"] = return_delay_us // RETURN_DELAY_UNIT_US
    if not spec.multi_turn and (spec.min_tick is not None or spec.max_tick is not None):
        lo, hi = spec.tick_range
        wanted["min_position_limit"] = lo
        wanted["max_position_limit"] = hi
    if m.has("operating_mode"):
        wanted["operating_mode"] = (
            OPERATING_MODE_EXTENDED_POSITION if spec.multi_turn else OPERATING_MODE_POSITION
        )
    current = {item: link.read_item(sid, item, alert_ok=True) for item in wanted}
    if m.has("drive_mode"):
        drive = link.read_item(sid, "drive_mode", alert_ok=True)
        current["drive_mode"] = drive
        wanted["drive_mode"] = drive & ~(DRIVE_MODE_REVERSE | DRIVE_MODE_TIME_BASED)
    changes = {k: v for k, v in wanted.items() if current[k] != v}
    if not changes:
        return []
    link.write_item(sid, "torque_enable", 0, alert_ok=True)
    # Operating Mode first: changing it resets other items (reference §3.1). Of the two
    # limits, the one that keeps min <= max at every step goes first.
    raise_range = changes.get("min_position_limit", -1) > current.get("max_position_limit", 0)
    rank = {"operating_mode": 0, "max_position_limit": 1 if raise_range else 2}
    order = sorted(changes, key=lambda k: rank.get(k, 2 if raise_range else 1))
    for item in order:
        link.write_item(sid, item, changes[item], alert_ok=True)
    return [f"{item} {current[item]} -> {changes[item]}" for item in order]
