"""Finding servos: Ping with firmware, the first contact at connect, scans, waiting after Reboot.

Owns the Ping-based transactions that return :class:`~.servos.ServoInfo`. Imports the link,
models and servos; must not import the bus or the connect steps.
"""

from __future__ import annotations

from collections.abc import Iterable

from dynamixel_sdk import port_handler as sdk_port_handler
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_TIMEOUT

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.link import Link
from gimbalctl.dynamixel.models import model_by_number
from gimbalctl.dynamixel.servos import ServoInfo
from gimbalctl.errors import BusTimeoutError

__all__ = ["SWEEP_LATENCY_MS", "first_contact", "ping", "scan", "wait_after_reboot"]

SWEEP_LATENCY_MS = 2.0
"""The most latency (ms) a Ping of a sweep over every ID allows (Protocol 1.0 has no broadcast
Ping): a sweep waits one timeout per missing ID, 254 of them, and on a pty the peer allowance
(:data:`~.ports.PEER_LATENCY_MS`) would make that 52 ms each. A servo that answers later than
that is missed by the sweep; every other transaction keeps the full timeout."""


def ping(link: Link, servo_id: int, *, retries: int | None = 0, alert_ok: bool = True) -> ServoInfo:
    """Ping ``servo_id`` and read its Firmware Version (``retries``: None = the link's)."""
    model_number, _ = link.transact(
        servo_id, "ping", link.packet_handler.ping, alert_ok=alert_ok, retries=retries
    )
    model = model_by_number(model_number)
    fw_addr = model.item("firmware_version").address if model else link.protocol.firmware_address
    data, _ = link.transact(
        servo_id, "read Firmware Version", link.packet_handler.readTxRx, fw_addr, 1, alert_ok=True
    )
    return ServoInfo(servo_id, model_number, model, data[0])


def first_contact(link: Link, servo_id: int, timeout_s: float) -> ServoInfo:
    """Ping ``servo_id`` until it answers or ``timeout_s`` (s) passes.

    A servo just powered up, or a simulator process just started, may need tens of ms before
    it answers, longer than a packet timeout with a 1 ms latency timer.
    """
    port = link.port
    # The port's own time base (the one its timeouts run on), so the loop always ends,
    # even when an injected clock is virtual and the port is real.
    deadline_ms = port.getCurrentTime() + 1000.0 * timeout_s
    while True:
        try:
            return ping(link, servo_id, retries=0, alert_ok=True)
        except BusTimeoutError:
            if port.getCurrentTime() >= deadline_ms:
                raise BusTimeoutError(
                    f"no answer to Ping within {timeout_s:g} s {link.where_to_look()}",
                    servo_id=servo_id,
                ) from None
            link.drain(14, 14)


def scan(link: Link, ids: Iterable[int] | None) -> list[ServoInfo]:
    """The servos that answer: broadcast Ping where the protocol has it and ``ids`` is None,
    else a Ping of each of ``ids`` (retried) or of every ID (one try each)."""
    with link.lock:
        port = link.require_port()
        found: list[ServoInfo] = []
        if ids is None and link.protocol.has_broadcast_ping:
            try:
                data_list, result = link.packet_handler.broadcastPing(port)
            except (IndexError, KeyError, UnboundLocalError):  # its parser on odd bytes
                data_list, result = {}, COMM_RX_CORRUPT
            finally:
                port.is_using = False
            if result == COMM_RX_TIMEOUT and not data_list:
                return []
            link.raise_for(result, 0, None, "broadcast ping")
            for sid in sorted(data_list):
                number, firmware = data_list[sid]
                found.append(ServoInfo(sid, number, model_by_number(number), firmware))
            return found
        # Every ID: one try each (a missing ID costs a whole timeout); listed IDs: retried.
        retries = 0 if ids is None else link.retries
        candidates = range(0, link.protocol.max_id + 1) if ids is None else ids
        saved = sdk_port_handler.LATENCY_TIMER
        if ids is None:  # a sweep: at most SWEEP_LATENCY_MS a try (see its docstring)
            sdk_port_handler.LATENCY_TIMER = min(saved, SWEEP_LATENCY_MS)
        try:
            for sid in candidates:
                try:
                    found.append(ping(link, sid, retries=retries))
                except BusTimeoutError:
                    continue
        finally:
            sdk_port_handler.LATENCY_TIMER = saved
        return found


def wait_after_reboot(link: Link, servo_id: int, timeout_s: float, clock: Clock) -> ServoInfo:
    """Ping ``servo_id`` until it answers, pausing 50 ms on ``clock``; BusTimeoutError after
    ``timeout_s`` (s, on the port's own time base)."""
    port = link.port
    deadline_ms = port.getCurrentTime() + 1000.0 * timeout_s
    while True:
        try:
            return ping(link, servo_id)
        except BusTimeoutError:
            if port.getCurrentTime() >= deadline_ms:
                raise BusTimeoutError(
                    f"no answer to Ping within {timeout_s} s after reboot",
                    servo_id=servo_id,
                ) from None
            clock.sleep(0.05)
