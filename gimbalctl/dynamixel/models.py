"""Dynamixel servo models: model numbers, control-table items the driver uses, units.

One :class:`ServoModel` per supported model, looked up by name (:func:`get_model`) or by the
model number a servo answers to a ping (:func:`model_by_number`). Addresses and sizes come from
the ROBOTIS e-Manual (docs/dynamixel.md §3.1 for the X series, §3.3 for the AX-12A).

Ticks (docs/conventions.md, "servo ticks")::

    tick = zero_tick + direction * angle * ticks_per_rad          (angle in rad, tick rounded)

X series: 4096 ticks per turn (0.088 deg). AX-12A: 1024 ticks over 300 deg (0.293 deg).
Conversions are vectorised (any array shape; ``zero_tick`` and ``direction`` broadcast, e.g. one
per joint along the last axis) and raise :class:`~gimbalctl.errors.LimitError` for a tick
outside the allowed range instead of clamping it. Pure data and numpy: must not import any
other driver module (they all import this one) nor the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gimbalctl.errors import InputError, LimitError

__all__ = [
    "AX_12A",
    "MODELS",
    "XL430_W250",
    "XM430_W350",
    "ControlItem",
    "ServoModel",
    "get_model",
    "model_by_number",
]


@dataclass(frozen=True)
class ControlItem:
    """One control-table item: ``address`` (byte offset) and ``size`` (bytes: 1, 2 or 4)."""

    address: int
    size: int
    signed: bool = False

    def to_signed(self, raw: int) -> int:
        """The item's value from its unsigned little-endian ``raw`` reading (two's complement)."""
        if self.signed and raw >= 1 << (8 * self.size - 1):
            return raw - (1 << (8 * self.size))
        return raw


@dataclass(frozen=True, repr=False)
class ServoModel:
    """What the driver needs to know of one Dynamixel model.

    Parameters
    ----------
    name : str
        ROBOTIS name, e.g. ``"XM430-W350"``.
    model_number : int
        Value of the Model Number item (address 0), also returned by Ping.
    protocol : float
        1.0 or 2.0.
    ticks_per_rad : float
        Position resolution, ticks per radian.
    tick_min, tick_max : int
        Goal Position range in position (joint) mode, ticks, inclusive.
    velocity_unit_rad_s : float
        One unit of Profile Velocity / Moving Speed, rad/s (0 if the model has none).
    accel_unit_rad_s2 : float
        One unit of Profile Acceleration, rad/s² (0 if the model has none).
    voltage_unit_v : float
        One unit of Present Input Voltage, volts.
    fast_sync_read_firmware : int or None
        Lowest firmware version with Fast Sync Read (0x8A); None if never.
    items : dict
        Control-table items by snake-case name (see the module constants).
    """

    name: str
    model_number: int
    protocol: float
    ticks_per_rad: float
    tick_min: int
    tick_max: int
    velocity_unit_rad_s: float
    accel_unit_rad_s2: float
    voltage_unit_v: float
    fast_sync_read_firmware: int | None
    items: dict[str, ControlItem]

    def __repr__(self) -> str:
        return f"<ServoModel {self.name} (model number {self.model_number})>"

    @property
    def ticks_per_turn(self) -> float:
        """Ticks per full turn (4096 for the X series; 1228.8 for the AX-12A's 1024 per 300°)."""
        return self.ticks_per_rad * 2 * math.pi

    def item(self, name: str) -> ControlItem:
        """The control-table item ``name``; :class:`InputError` if this model has none."""
        try:
            return self.items[name]
        except KeyError:
            raise InputError(f"{self.name} has no control-table item {name!r}") from None

    def has(self, name: str) -> bool:
        """Whether this model has the control-table item ``name``."""
        return name in self.items

    # -- units ----------------------------------------------------------------------------------

    def to_ticks(
        self,
        angle_rad: ArrayLike,
        zero_tick: ArrayLike,
        direction: ArrayLike,
        *,
        tick_min: ArrayLike | None = None,
        tick_max: ArrayLike | None = None,
        what: str | None = None,
    ) -> NDArray[np.int64]:
        """Joint angles (rad) to servo ticks, rounded to the nearest tick.

        Parameters
        ----------
        angle_rad : array_like
            Joint angles, radians, any shape.
        zero_tick : array_like
            Tick at angle 0; broadcasts against ``angle_rad`` (e.g. one per joint, last axis).
        direction : array_like
            +1 or -1 (which way a positive angle turns the servo); broadcasts likewise.
        tick_min, tick_max : array_like, optional
            Allowed tick range, inclusive; default the model's Goal Position range.
        what : str, optional
            Name used in the error message and as ``LimitError.joint`` (e.g. ``"pitch"``).

        Raises
        ------
        LimitError
            A tick falls outside the range (never clamped); the message names the first one.
        InputError
            A non-finite angle, or a direction other than +1/-1.
        """
        angle = np.asarray(angle_rad, dtype=np.float64)
        dirs = np.asarray(direction)
        if not np.all((dirs == 1) | (dirs == -1)):
            raise InputError(f"direction must be +1 or -1, got {dirs.tolist()!r}")
        if not np.all(np.isfinite(angle)):
            raise InputError(f"non-finite joint angle in {what or 'the input'}: {angle.tolist()!r}")
        ticks = np.rint(np.asarray(zero_tick) + dirs * angle * self.ticks_per_rad).astype(np.int64)
        lo = self.tick_min if tick_min is None else tick_min
        hi = self.tick_max if tick_max is None else tick_max
        self.check_ticks(ticks, lo, hi, what=what, angles=angle)
        return ticks

    def to_rad(
        self, ticks: ArrayLike, zero_tick: ArrayLike, direction: ArrayLike
    ) -> NDArray[np.float64]:
        """Servo ticks to joint angles (rad): ``(ticks - zero_tick) * direction / ticks_per_rad``.

        ``zero_tick`` and ``direction`` broadcast against ``ticks`` as in :meth:`to_ticks`.
        """
        t = np.asarray(ticks, dtype=np.float64)
        return (t - np.asarray(zero_tick)) * np.asarray(direction) / self.ticks_per_rad

    def check_ticks(
        self,
        ticks: ArrayLike,
        tick_min: ArrayLike | None = None,
        tick_max: ArrayLike | None = None,
        *,
        what: str | None = None,
        angles: ArrayLike | None = None,
    ) -> None:
        """Raise :class:`LimitError` if any tick lies outside ``[tick_min, tick_max]``.

        Defaults are the model's Goal Position range; the message names the first bad value
        (and its angle in degrees when ``angles``, rad, is given).
        """
        t = np.asarray(ticks)
        lo = np.broadcast_to(self.tick_min if tick_min is None else tick_min, t.shape)
        hi = np.broadcast_to(self.tick_max if tick_max is None else tick_max, t.shape)
        bad = (t < lo) | (t > hi)
        if np.any(bad):
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            angle = ""
            if angles is not None:
                angle = f" (angle {math.degrees(float(np.asarray(angles)[idx])):.3f} deg)"
            where = f" at index {idx}" if t.ndim else ""
            raise LimitError(
                f"{self.name}: tick {int(t[idx])}{angle}{where} outside "
                f"[{int(lo[idx])}, {int(hi[idx])}]",
                joint=what,
            )

    def velocity_to_units(self, rad_s: float) -> int:
        """A speed (rad/s, >= 0) as Profile Velocity / Moving Speed units, rounded."""
        if self.velocity_unit_rad_s == 0:
            raise InputError(f"{self.name} has no velocity unit")
        if not rad_s >= 0 or not math.isfinite(rad_s):
            raise InputError(f"speed must be finite and >= 0 rad/s, got {rad_s!r}")
        return round(rad_s / self.velocity_unit_rad_s)

    def accel_to_units(self, rad_s2: float) -> int:
        """An acceleration (rad/s², >= 0) as Profile Acceleration units, rounded."""
        if self.accel_unit_rad_s2 == 0:
            raise InputError(f"{self.name} has no acceleration unit")
        if not rad_s2 >= 0 or not math.isfinite(rad_s2):
            raise InputError(f"acceleration must be finite and >= 0 rad/s², got {rad_s2!r}")
        return round(rad_s2 / self.accel_unit_rad_s2)

    def hardware_error_names(self, bits: int) -> list[str]:
        """Names of the set bits of Hardware Error Status (2.0) or of the 1.0 status error byte."""
        table = _HW_ERROR_BITS_P2 if self.protocol == 2.0 else _ERROR_BITS_P1
        names = [name for bit, name in table.items() if bits & bit]
        unknown = bits & ~sum(table)
        if unknown:
            names.append(f"unknown bits 0x{unknown:02X}")
        return names


# Hardware Error Status (70) / Shutdown (63) bits, X series (reference §3.1).
_HW_ERROR_BITS_P2 = {
    0x01: "input voltage error",
    0x04: "overheating error",
    0x08: "motor encoder error",
    0x10: "electrical shock error",
    0x20: "overload error",
}
# Protocol 1.0 status-packet error byte (reference §2.6).
_ERROR_BITS_P1 = {
    0x01: "input voltage error",
    0x02: "angle limit error",
    0x04: "overheating error",
    0x08: "range error",
    0x10: "checksum error",
    0x20: "overload error",
    0x40: "instruction error",
}

_RPM = 2 * math.pi / 60.0  # rad/s per rev/min

# X430 series, Protocol 2.0 (XM430-W350 and XL430-W250 share these addresses).
_X430_ITEMS = {
    "model_number": ControlItem(0, 2),
    "firmware_version": ControlItem(6, 1),
    "id": ControlItem(7, 1),
    "baud_rate": ControlItem(8, 1),
    "return_delay_time": ControlItem(9, 1),
    "drive_mode": ControlItem(10, 1),
    "operating_mode": ControlItem(11, 1),
    "homing_offset": ControlItem(20, 4, signed=True),
    "temperature_limit": ControlItem(31, 1),
    "max_position_limit": ControlItem(48, 4),
    "min_position_limit": ControlItem(52, 4),
    "torque_enable": ControlItem(64, 1),
    "led": ControlItem(65, 1),
    "status_return_level": ControlItem(68, 1),
    "hardware_error_status": ControlItem(70, 1),
    "bus_watchdog": ControlItem(98, 1, signed=True),
    "profile_acceleration": ControlItem(108, 4),
    "profile_velocity": ControlItem(112, 4),
    "goal_position": ControlItem(116, 4, signed=True),
    "moving": ControlItem(122, 1),
    "present_velocity": ControlItem(128, 4, signed=True),
    "present_position": ControlItem(132, 4, signed=True),
    "present_input_voltage": ControlItem(144, 2),
    "present_temperature": ControlItem(146, 1),
}

# Values written at connect (reference §3.1).
OPERATING_MODE_POSITION = 3
OPERATING_MODE_EXTENDED_POSITION = 4  # multi-turn: Goal Position ±1,048,575, no position limits
EXTENDED_TICK_LIMIT = 1_048_575  # |Goal Position| in Extended Position Mode, ticks (±256 turns)
DRIVE_MODE_REVERSE = 0x01
DRIVE_MODE_TIME_BASED = 0x04
RETURN_DELAY_UNIT_US = 2
BUS_WATCHDOG_UNIT_MS = 20

XM430_W350 = ServoModel(
    name="XM430-W350",
    model_number=1020,
    protocol=2.0,
    ticks_per_rad=4096 / (2 * math.pi),
    tick_min=0,
    tick_max=4095,
    velocity_unit_rad_s=0.229 * _RPM,
    accel_unit_rad_s2=214.577 * _RPM / 60.0,
    voltage_unit_v=0.1,
    fast_sync_read_firmware=45,
    items=_X430_ITEMS,
)

# The XL430-W250 has the XM430-W350's control table and units (reference §3.1).
XL430_W250 = dataclasses.replace(XM430_W350, name="XL430-W250", model_number=1060)

AX_12A = ServoModel(
    name="AX-12A",
    model_number=12,
    protocol=1.0,
    ticks_per_rad=1024 / math.radians(300.0),
    tick_min=0,
    tick_max=1023,
    velocity_unit_rad_s=0.111 * _RPM,
    accel_unit_rad_s2=0.0,
    voltage_unit_v=0.1,
    fast_sync_read_firmware=None,
    items={
        "model_number": ControlItem(0, 2),
        "firmware_version": ControlItem(2, 1),
        "id": ControlItem(3, 1),
        "baud_rate": ControlItem(4, 1),
        "return_delay_time": ControlItem(5, 1),
        "min_position_limit": ControlItem(6, 2),  # CW Angle Limit
        "max_position_limit": ControlItem(8, 2),  # CCW Angle Limit
        "temperature_limit": ControlItem(11, 1),
        "status_return_level": ControlItem(16, 1),
        "torque_enable": ControlItem(24, 1),
        "led": ControlItem(25, 1),
        "goal_position": ControlItem(30, 2),
        "moving_speed": ControlItem(32, 2),
        "present_position": ControlItem(36, 2),
        "present_input_voltage": ControlItem(42, 1),
        "present_temperature": ControlItem(43, 1),
        "moving": ControlItem(46, 1),
    },
)

MODELS: dict[str, ServoModel] = {m.name: m for m in (XM430_W350, XL430_W250, AX_12A)}
_BY_NUMBER: dict[int, ServoModel] = {m.model_number: m for m in MODELS.values()}


def get_model(name: str | ServoModel) -> ServoModel:
    """The model called ``name`` (case-insensitive); InputError if it is unknown."""
    if isinstance(name, ServoModel):
        return name
    for key, model in MODELS.items():
        if key.lower() == str(name).strip().lower():
            return model
    raise InputError(f"unknown servo model {name!r}; known: {', '.join(MODELS)}")


def model_by_number(model_number: int) -> ServoModel | None:
    """The model whose Model Number is ``model_number``, or None if it is not supported."""
    return _BY_NUMBER.get(model_number)
