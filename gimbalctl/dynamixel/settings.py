"""How to talk to the servos of one bus, built once from the config and handed down.

Owns :class:`BusSettings` and :func:`make_bus`. Imports the bus and the servo specs; nothing of
joints, planning or the config's file format.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.bus import DynamixelBus
from gimbalctl.dynamixel.servos import ServoSpec

__all__ = ["BusSettings", "make_bus"]


@dataclass(frozen=True)
class BusSettings:
    """The bus's settings.

    Attributes: ``port`` (device path, ``socket://127.0.0.1:P`` or ``sim``), ``baudrate``
    (bit/s), ``protocol`` (1.0 or 2.0), ``latency_ms`` (the USB adapter's latency timer, ms),
    ``retries`` (bounded retries of a failed read), ``return_delay_us`` (Return Delay Time
    written at connect, µs), ``watchdog_ms`` (Bus Watchdog period while streaming, ms; 0 off,
    always 0 on Protocol 1.0).
    """

    port: str
    baudrate: int = 1_000_000
    protocol: float = 2.0
    latency_ms: float = 16.0
    retries: int = 2
    return_delay_us: int = 0
    watchdog_ms: int = 0


def make_bus(
    port: str | Any,
    servos: Sequence[ServoSpec],
    settings: BusSettings,
    clock: Clock | None = None,
) -> DynamixelBus:
    """A :class:`DynamixelBus` on ``port`` (a name, or a port object such as the in-process
    simulator's) for ``servos`` with ``settings``; not opened yet."""
    return DynamixelBus(
        port,
        servos,
        baudrate=settings.baudrate,
        protocol=settings.protocol,
        latency_ms=settings.latency_ms,
        retries=settings.retries,
        return_delay_us=settings.return_delay_us,
        watchdog_ms=settings.watchdog_ms,
        clock=clock,
    )
