"""Servo health: Hardware Error Status bits, temperature and input voltage of every servo.

Owns :class:`ServoHealth`, :func:`read_health` and :func:`raise_for_alarms`. On Protocol 2.0
the bits come from Hardware Error Status (group reads drop the status error byte's detail, B6);
on Protocol 1.0 from the alarm bits of each status packet's error byte. Hardware errors are
reported by the read; the control loops raise them with :func:`raise_for_alarms`. Imports the
link, protocol, streams, models and errors; must not import the bus or the connect steps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from gimbalctl.dynamixel.link import Link
from gimbalctl.dynamixel.models import ServoModel
from gimbalctl.dynamixel.protocol import P1_ALARM_BITS
from gimbalctl.dynamixel.servos import ServoSpec
from gimbalctl.dynamixel.streams import Streams
from gimbalctl.errors import ServoAlarmError

__all__ = ["ServoHealth", "raise_for_alarms", "read_health"]


@dataclass(frozen=True)
class ServoHealth:
    """One servo's health: Hardware Error Status bits and names, temperature (°C), voltage (V)."""

    servo_id: int
    hardware_error: int
    errors: tuple[str, ...]
    temperature_c: float
    voltage_v: float

    @classmethod
    def of(cls, model: ServoModel, servo_id: int, bits: int, temp: int, volt: int) -> ServoHealth:
        """From raw register values: error bits, temperature (°C), voltage (model units)."""
        names = tuple(model.hardware_error_names(bits))
        return cls(servo_id, bits, names, float(temp), volt * model.voltage_unit_v)


def read_health(
    link: Link, servos: Sequence[ServoSpec], streams: Streams
) -> dict[int, ServoHealth]:
    """Servo ID -> :class:`ServoHealth` of every servo in ``servos`` (the order of ``streams``).

    Raises on bus failures and on status error numbers, as the position reads do.
    """
    with link.lock:
        hardware_bits: list[int] | None = None
        if streams.hardware_errors is not None:
            hardware_bits, _ = streams.hardware_errors.read(
                "read Hardware Error Status", alert_ok=True
            )
        env, errors = streams.environment.read("read voltage and temperature", alert_ok=True)
        if hardware_bits is None:  # no Hardware Error Status: the status bytes' alarm bits
            hardware_bits = [error & P1_ALARM_BITS for error in errors]
        return {
            spec.servo_id: ServoHealth.of(spec.servo_model, spec.servo_id, bits, temp, volt)
            for spec, bits, (volt, temp) in zip(servos, hardware_bits, env, strict=True)
        }


def raise_for_alarms(healths: Mapping[int, ServoHealth]) -> None:
    """Raise :class:`ServoAlarmError` for the first servo (by ``healths`` order) with a hardware
    error, naming it, the errors, its temperature (°C) and input voltage (V)."""
    for servo_id, h in healths.items():
        if h.hardware_error:
            raise ServoAlarmError(
                f"hardware error {', '.join(h.errors) or hex(h.hardware_error)} "
                f"(temperature {h.temperature_c:.0f} °C, {h.voltage_v:.1f} V)",
                servo_id=servo_id,
            )
