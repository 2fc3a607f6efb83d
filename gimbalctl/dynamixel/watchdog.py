"""The Bus Watchdog (Protocol 2.0): the servos' dead-man switch while goals are streamed.

Armed, a servo stops by itself when the host is silent longer than the period; tripped, it
latches (reads -1) and ignores goals until cleared. Owns clearing at connect, arming and
disarming; the bus decides when. Imports the link, protocol, models and servos; must not
import the bus.
"""

from __future__ import annotations

from collections.abc import Iterable

from gimbalctl.dynamixel.link import Link
from gimbalctl.dynamixel.models import BUS_WATCHDOG_UNIT_MS
from gimbalctl.dynamixel.protocol import Protocol
from gimbalctl.dynamixel.servos import whole_number
from gimbalctl.errors import InputError

__all__ = ["arm", "clear", "disarm", "period_option"]


def period_option(value: int | float, protocol: Protocol) -> int:
    """The ``watchdog_ms`` option checked: a whole multiple of 20 ms in 0..2540 (0 = off), and
    0 where ``protocol`` has no Bus Watchdog."""
    ms: int = whole_number(value, "watchdog_ms")
    if not (0 <= ms <= 127 * BUS_WATCHDOG_UNIT_MS and ms % BUS_WATCHDOG_UNIT_MS == 0):
        raise InputError(
            f"watchdog_ms must be a multiple of {BUS_WATCHDOG_UNIT_MS} in 0..2540, got {ms!r}"
        )
    if ms and not protocol.has_bus_watchdog:
        raise InputError(
            f"watchdog_ms: Protocol {protocol.version} servos have no Bus Watchdog; use 0"
        )
    return ms


def clear(link: Link, servo_id: int) -> bool:
    """Disarm the Bus Watchdog of one servo; True if it had tripped (reads -1) and was cleared."""
    value = link.read_item(servo_id, "bus_watchdog", alert_ok=True)
    if value != 0:
        link.write_item(servo_id, "bus_watchdog", 0, alert_ok=True)
    return value < 0


def arm(link: Link, ids: Iterable[int], period_ms: int) -> None:
    """Arm the Bus Watchdog of ``ids``: ``period_ms`` (ms, a multiple of 20); clears a trip."""
    units = period_ms // BUS_WATCHDOG_UNIT_MS
    for sid in ids:
        link.write_item(sid, "bus_watchdog", 0)  # clears a tripped (latched) state
        link.write_item(sid, "bus_watchdog", units)


def disarm(link: Link, ids: Iterable[int]) -> None:
    """Switch the Bus Watchdog of ``ids`` off."""
    for sid in ids:
        link.write_item(sid, "bus_watchdog", 0, alert_ok=True)
