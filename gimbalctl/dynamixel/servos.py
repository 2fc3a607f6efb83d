"""The servos the driver expects (:class:`ServoSpec`) and the ones it finds (:class:`ServoInfo`).

Owns the per-servo value types of the driver and the coercion of config values into them. Pure
data: no bus traffic. Must not import the port, link or bus modules (they import this one), nor
anything outside :mod:`gimbalctl.dynamixel` but :mod:`gimbalctl.errors`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gimbalctl.dynamixel.models import EXTENDED_TICK_LIMIT, ServoModel, get_model
from gimbalctl.errors import InputError

__all__ = ["ServoInfo", "ServoSpec", "as_spec", "one_bus", "whole_number"]


@dataclass(frozen=True)
class ServoSpec:
    """One servo the driver expects on the bus.

    Parameters
    ----------
    servo_id : int
        Dynamixel ID (0..252 for Protocol 2.0, 0..253 for 1.0).
    model : str or ServoModel
        Expected model, e.g. ``"XM430-W350"``; checked against the Ping reply at connect.
    min_tick, max_tick : int, optional
        Allowed goal range, ticks, inclusive; written to the servo's position limits at connect
        as a hardware backstop, and checked by :meth:`DynamixelBus.write_goals`. Default: the
        model's whole range (the servo's limits are then left as they are).
    profile_velocity_rad_s : float
        Profile Velocity (X) / Moving Speed (AX), rad/s; 0 = no profile, the servo follows each
        goal directly (right for goals streamed from a timed trajectory).
    profile_accel_rad_s2 : float
        Profile Acceleration, rad/s² (X only); 0 = none.
    multi_turn : bool
        Run the servo in Extended Position Mode (Operating Mode 4: several turns, Goal Position
        ±1,048,575 ticks, the EEPROM position limits unused), for a continuous (slip-ring)
        joint. X series only. Default tick range: that whole range.
    """

    servo_id: int
    model: ServoModel | str
    min_tick: int | None = None
    max_tick: int | None = None
    profile_velocity_rad_s: float = 0.0
    profile_accel_rad_s2: float = 0.0
    multi_turn: bool = False

    def __post_init__(self) -> None:
        model = get_model(self.model)
        object.__setattr__(self, "model", model)
        if not isinstance(self.servo_id, int) or not 0 <= self.servo_id <= 0xFD:
            raise InputError(f"servo ID must be an integer 0..253, got {self.servo_id!r}")
        if not isinstance(self.multi_turn, bool):
            raise InputError(
                f"servo ID {self.servo_id}: multi_turn must be True or False, "
                f"got {self.multi_turn!r}"
            )
        if self.multi_turn and not model.has("operating_mode"):
            raise InputError(
                f"servo ID {self.servo_id}: {model.name} has no Extended Position Mode "
                "(multi-turn); a continuous joint needs an X-series servo"
            )
        tick_min, tick_max = self.model_range
        lo = tick_min if self.min_tick is None else self.min_tick
        hi = tick_max if self.max_tick is None else self.max_tick
        if not (isinstance(lo, int) and isinstance(hi, int)):
            raise InputError(
                f"servo ID {self.servo_id}: tick limits must be integers, "
                f"got {self.min_tick!r}, {self.max_tick!r}"
            )
        if not tick_min <= lo < hi <= tick_max:
            mode = ", Extended Position Mode" if self.multi_turn else ""
            raise InputError(
                f"servo ID {self.servo_id}: tick limits [{lo}, {hi}] must satisfy "
                f"{tick_min} <= min < max <= {tick_max} ({model.name}{mode})"
            )

    @property
    def servo_model(self) -> ServoModel:
        """The model as a :class:`ServoModel`."""
        assert isinstance(self.model, ServoModel)
        return self.model

    @property
    def model_range(self) -> tuple[int, int]:
        """The widest Goal Position range of the servo in its mode, ticks (inclusive)."""
        if self.multi_turn:
            return -EXTENDED_TICK_LIMIT, EXTENDED_TICK_LIMIT
        m = self.servo_model
        return m.tick_min, m.tick_max

    @property
    def tick_range(self) -> tuple[int, int]:
        """``(min_tick, max_tick)`` with the defaults of the servo's mode filled in."""
        lo, hi = self.model_range
        return (
            lo if self.min_tick is None else self.min_tick,
            hi if self.max_tick is None else self.max_tick,
        )


@dataclass(frozen=True)
class ServoInfo:
    """A servo found on the bus: ID, Model Number (and model, if supported), firmware version."""

    servo_id: int
    model_number: int
    model: ServoModel | None
    firmware: int

    @property
    def model_name(self) -> str:
        """The model's name, or ``"unknown (N)"``."""
        return self.model.name if self.model else f"unknown ({self.model_number})"


def whole_number(value: Any, name: str) -> Any:
    """``value`` as an int if it is a whole number (e.g. 100.0 from a config), else InputError.

    None passes through; ``name`` is the option named in the error.
    """
    if value is None or (isinstance(value, int) and not isinstance(value, bool)):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise InputError(f"{name} must be a whole number, got {value!r}")


def as_spec(item: ServoSpec | Sequence[Any] | Mapping[str, Any]) -> ServoSpec:
    """A :class:`ServoSpec` from itself, a tuple of its fields in order, or a mapping of them."""
    if isinstance(item, ServoSpec):
        return item
    if isinstance(item, Mapping):
        return ServoSpec(**item)
    return ServoSpec(*item)


def one_bus(specs: Sequence[ServoSpec], protocol: float, max_id: int) -> tuple[ServoSpec, ...]:
    """``specs`` as a tuple, checked to share one bus: distinct IDs up to ``max_id``, every model
    on ``protocol`` (1.0 or 2.0), and Goal/Present Position at the same addresses (one Sync
    Write and one Sync Read serve them all); InputError naming the servo otherwise."""
    ids = [s.servo_id for s in specs]
    if len(set(ids)) != len(ids):
        raise InputError(f"duplicate servo IDs in {ids!r}")
    for spec in specs:
        m = spec.servo_model
        if m.protocol != protocol:
            raise InputError(
                f"servo ID {spec.servo_id}: {m.name} speaks Protocol {m.protocol}, "
                f"the bus is configured for {protocol}"
            )
        if spec.servo_id > max_id:
            raise InputError(
                f"servo ID must be 0..{max_id} for Protocol {protocol}, got {spec.servo_id}"
            )
    if specs:
        first = specs[0].servo_model
        for spec in specs[1:]:
            for item in ("goal_position", "present_position"):
                if spec.servo_model.item(item) != first.item(item):
                    raise InputError(
                        f"servo ID {spec.servo_id}: {spec.servo_model.name} puts {item} "
                        f"elsewhere than {first.name}; one Sync Write cannot serve both"
                    )
    return tuple(specs)
