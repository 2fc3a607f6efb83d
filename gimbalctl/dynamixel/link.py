"""One transaction at a time on the port: retries, guards, and results turned into exceptions.

:class:`Link` owns the open port, the one re-entrant lock that serialises every transaction on
it, the counters (:class:`BusStats`), the ONE retry helper (:meth:`Link.retry`) and the ONE
place where an SDK result code or a status error byte becomes a :mod:`gimbalctl.errors`
exception (:meth:`Link.raise_for`; the error byte is decoded by the bus's
:class:`~gimbalctl.dynamixel.protocol.Protocol`). Transactions go two ways:

- through the SDK's ``PacketHandler`` (:meth:`Link.transact`): Ping, Read, Write, Reboot. The
  port's ``is_using`` is reset after every SDK call (a KeyboardInterrupt between tx and rx
  otherwise wedges the port, issue #247), a short reply is caught before the SDK's
  ``IndexError`` (B3), and a Read's data length is checked (the SDK does not);
- as our own packets from :mod:`.packets` (:meth:`Link.exchange`): the reply is collected until
  its parser accepts it or the timeout, waiting in ``select`` on a serial device (B9) instead of
  spinning. A Write that would need byte stuffing goes this way (B1).

After a timeout that will be retried, whatever arrives late is drained for one more timeout
window, so it is not taken for the answer to the retry.

Imports the protocol, models, packets and errors; must not import the bus, the connect steps or
anything above them, nor the simulator.
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from dynamixel_sdk import port_handler as sdk_port_handler
from dynamixel_sdk.robotis_def import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_RX_WAITING,
    COMM_SUCCESS,
    COMM_TX_FAIL,
)

from gimbalctl.dynamixel import packets
from gimbalctl.dynamixel.models import ServoModel
from gimbalctl.dynamixel.protocol import Protocol
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    CorruptReplyError,
    GimbalError,
    InputError,
    ServoStatusError,
)

__all__ = ["RETRYABLE", "BusStats", "Link", "Parse"]

RETRYABLE = (COMM_RX_TIMEOUT, COMM_RX_CORRUPT)
"""The SDK result codes after which a transaction is tried again."""

Parse = Callable[[bytearray], tuple[int, int | None, Any, Any]]
"""A reply parser: bytes so far -> (result code, servo ID it concerns, values, error bytes)."""

Attempt = TypeVar("Attempt", bound=tuple[Any, ...])


@dataclass
class BusStats:
    """Counters since connect: ``timeouts`` and ``corrupt`` count every failed attempt (retried
    or raised), ``retries`` the attempts repeated after one, ``watchdog_rearms`` the re-arms."""

    retries: int = 0
    timeouts: int = 0
    corrupt: int = 0
    watchdog_rearms: int = 0


class Link:
    """Transactions with the servos of one bus on one port.

    Parameters
    ----------
    protocol : Protocol
        The bus's protocol (its SDK packet handler and error-byte rules).
    models : dict
        Servo ID -> configured :class:`ServoModel`, in the bus's order.
    port : port object or None
        An SDK ``PortHandler``-like port, or None until the bus opens one (:attr:`port`).
    port_name : str
        Named in errors.
    baudrate : int
        Bits per second; named in timeout errors.
    retries : int
        Extra attempts after a timeout or corrupt reply.
    return_delay_us : int or None
        The servos' Return Delay Time, µs, for reply timeouts; None = the largest (508 µs).
    """

    def __init__(
        self,
        protocol: Protocol,
        models: dict[int, ServoModel],
        port: Any,
        *,
        port_name: str,
        baudrate: int,
        retries: int,
        return_delay_us: int | None,
    ) -> None:
        self.protocol = protocol
        self.packet_handler = protocol.packet_handler
        self.models = models
        self.ids = tuple(models)
        self.port: Any = port
        """The open port object, or None."""
        self.port_name = port_name
        self.baudrate = baudrate
        self.retries = retries
        self.return_delay_us = return_delay_us
        self.lock = threading.RLock()
        """Held around every transaction (re-entrant: a composite step holds it throughout)."""
        self.stats = BusStats()
        self.last_tx_ms = 0.0
        """When the last transaction ended, ms on the port's clock."""
        self.rx_bytes = 0
        """Bytes collected by the last :meth:`exchange`."""
        self.last_attempts = 1
        """How many attempts the last :meth:`retry` made (named in timeout errors)."""
        self.wait: Callable[[float], bool] | None = getattr(port, "wait_readable", None)
        """The port's ``wait_readable(timeout_s)``, or None to poll."""

    # -- the port and the servos ----------------------------------------------------------------

    def require_port(self) -> Any:
        """The port; BusError if it is not open."""
        if self.port is None or not self.port.is_open:
            raise BusError(f"port {self.port_name!r} is not open (call connect() or open())")
        return self.port

    def model_of(self, servo_id: int) -> ServoModel:
        """The configured model of ``servo_id``; InputError if it is not configured."""
        model = self.models.get(servo_id)
        if model is None:
            raise InputError(
                f"servo ID {servo_id} is not configured on this bus (configured: {list(self.ids)})"
            )
        return model

    # -- the one retry helper and the one translation --------------------------------------------

    def retry(
        self,
        attempt: Callable[..., Attempt],
        *args: Any,
        retries: int | None = None,
        drain: tuple[int, int] | None = None,
    ) -> Attempt:
        """Call ``attempt(*args)`` until its result code (first item) is not retryable.

        Parameters
        ----------
        attempt : callable
            One try; returns a tuple whose first item is an SDK result code.
        retries : int, optional
            Extra attempts; default :attr:`retries`.
        drain : (int, int), optional
            (request bytes, reply bytes) of the transaction: after a timeout that will be
            retried, late bytes are drained for a timeout window of that size. None: no drain.

        Returns the last attempt's result (successful, failed for good, or out of retries).
        """
        out = attempt(*args)
        self.last_attempts = 1
        if out[0] not in RETRYABLE:  # the usual case, first
            return out
        extra = self.retries if retries is None else retries
        while extra > 0 and out[0] in RETRYABLE:
            extra -= 1
            self.last_attempts += 1
            self.stats.retries += 1
            if out[0] == COMM_RX_TIMEOUT:
                self.stats.timeouts += 1
                if drain is not None:
                    self.drain(*drain)
            else:
                self.stats.corrupt += 1
            out = attempt(*args)
        return out

    def raise_for(
        self, result: int, error: int, servo_id: int | None, action: str, *, alert_ok: bool = False
    ) -> None:
        """Turn an SDK result code or a status error byte into our exception (or return).

        Parameters
        ----------
        result : int
            SDK result code (``COMM_*``).
        error : int
            The status packet's error byte (0 for none).
        servo_id : int or None
            The servo concerned, named in the exception.
        action : str
            What was being done, e.g. ``"read present_position"``.
        alert_ok : bool
            Report hardware alarms instead of raising them.
        """
        if result != COMM_SUCCESS:
            version = self.protocol.version
            if result == COMM_RX_TIMEOUT:
                self.stats.timeouts += 1
                raise BusTimeoutError(self.timeout_text(action), servo_id=servo_id)
            if result == COMM_RX_CORRUPT:
                self.stats.corrupt += 1
                raise CorruptReplyError(
                    f"{action}: incorrect status packet (CRC, length or framing)", servo_id=servo_id
                )
            who = f" (servo ID {servo_id})" if servo_id is not None else ""
            if result == COMM_PORT_BUSY:
                raise BusError(f"{action}: port {self.port_name!r} is busy{who}")
            if result == COMM_NOT_AVAILABLE:
                raise BusError(f"{action}: not available in Protocol {version}{who}")
            text = self.packet_handler.getTxRxResult(result)
            raise BusError(f"{action}: {text} (code {result}){who}")
        if not error:
            return
        self.protocol.raise_for_status(
            error,
            servo_id,
            action,
            alert_ok=alert_ok,
            model=self.models.get(servo_id) if servo_id is not None else None,
            alarm_detail=lambda: self.alarm_detail(servo_id),
        )

    def timeout_text(self, action: str) -> str:
        """What timed out, after how long, and where to look: ``"read torque_enable: no status
        packet within 52 ms (3 attempts) (...)"``; see :meth:`where_to_look`."""
        port = self.port
        window = getattr(port, "armed_timeout_ms", 0.0) if port is not None else 0.0
        if not window and port is not None:
            window = self.timeout_ms(14, 14)
        what = f"{action}: no status packet"
        what += f" within {window:.0f} ms" if window else ""
        what += f" ({self.last_attempts} attempts)" if self.last_attempts > 1 else ""
        return f"{what} {self.where_to_look()}"

    def where_to_look(self) -> str:
        """Where to look when a servo does not answer, in parentheses: on the in-process
        simulator its servos; on a pty or TCP port the process serving it (not the wiring);
        on a serial port the ID, rate, protocol, wiring and power, and ``setup --scan``."""
        where = f"baud rate {self.baudrate}, Protocol {self.protocol.version}"
        name = self.port_name
        if name == "sim":
            return f"(no simulated servo answers this ID at {where})"
        if name.startswith("/dev/pts/") or "://" in name:
            return (
                f"(from the process serving {name}: is it still running, e.g. `gimbalctl sim`, "
                f"and does it serve this ID at {where}?)"
            )
        return (
            f"(check the ID, {where}, wiring and power; `gimbalctl setup --scan` finds servos "
            "at other baud rates)"
        )

    def alarm_detail(self, servo_id: int | None) -> str:
        """Hardware Error Status of ``servo_id`` in words (read now), for an alarm's message."""
        if servo_id is None or servo_id not in self.models:
            return "Hardware Error Status not read"
        try:
            bits = self.read_item(servo_id, "hardware_error_status", alert_ok=True)
        except GimbalError as exc:
            return f"Hardware Error Status unreadable ({exc})"
        names = self.model_of(servo_id).hardware_error_names(bits)
        return (
            f"Hardware Error Status 0x{bits:02X} ({', '.join(names) or 'no bits set'}); "
            "torque is off until the servo is rebooted"
        )

    # -- through the SDK's PacketHandler ----------------------------------------------------------

    def transact(
        self,
        servo_id: int,
        action: str,
        fn: Callable[..., tuple[Any, ...]],
        *args: Any,
        alert_ok: bool = False,
        retries: int | None = None,
    ) -> tuple[Any, int]:
        """Call SDK ``PacketHandler`` method ``fn(port, servo_id, *args)``; retry, guard, translate.

        Returns ``(value, error byte)``; ``value`` is None for calls without data.
        """
        port = self.require_port()
        size = args[1] if fn == self.packet_handler.readTxRx else None
        drain = (14, 11 + (3 if size is None else size))
        result, value, error = self.retry(
            self._sdk_attempt, port, servo_id, fn, args, size, retries=retries, drain=drain
        )
        self.raise_for(result, error, servo_id, action, alert_ok=alert_ok)
        if size is not None and (value is None or len(value) != size):
            raise ServoStatusError(f"{action}: status without data", servo_id=servo_id)
        return value, error

    def _sdk_attempt(
        self,
        port: Any,
        servo_id: int,
        fn: Callable[..., tuple[Any, ...]],
        args: Sequence[Any],
        size: int | None,
    ) -> tuple[int, Any, int]:
        """One SDK call: (result code, value, error byte)."""
        self.last_tx_ms = port.getCurrentTime()  # before: a stall waiting for the reply is silence
        try:
            out = fn(port, servo_id, *args)
        except IndexError:  # a short status packet inside the SDK (B3)
            out = (None, COMM_RX_CORRUPT, 0)
        finally:
            port.is_using = False
        if len(out) == 2:
            value, (result, error) = None, out
        else:
            value, result, error = out
        if (
            result == COMM_SUCCESS
            and size is not None
            and not error
            and (value is None or len(value) != size)
        ):
            result = COMM_RX_CORRUPT  # the SDK does not check the length
        return result, value, error

    def read_item(self, servo_id: int, item: str, *, alert_ok: bool = False) -> int:
        """Read control-table ``item`` of one servo (one Read, retried), signed."""
        with self.lock:
            ci = self.model_of(servo_id).item(item)
            data, _ = self.transact(
                servo_id,
                f"read {item}",
                self.packet_handler.readTxRx,
                ci.address,
                ci.size,
                alert_ok=alert_ok,
            )
            return ci.to_signed(int.from_bytes(bytes(data), "little"))

    def write_item(self, servo_id: int, item: str, value: int, *, alert_ok: bool = False) -> None:
        """Write ``value`` to control-table ``item`` of one servo and check its status reply."""
        with self.lock:
            ci = self.model_of(servo_id).item(item)
            lo = -(1 << (8 * ci.size - 1)) if ci.signed else 0
            hi = (1 << (8 * ci.size - (1 if ci.signed else 0))) - 1
            if not (isinstance(value, int) and lo <= value <= hi):
                raise InputError(
                    f"servo ID {servo_id}: {item} value {value!r} does not fit [{lo}, {hi}]"
                )
            data = value.to_bytes(ci.size, "little", signed=ci.signed)
            action = f"write {item} = {value}"
            if self.protocol.needs_stuffing(ci.address, data):
                self._write_stuffed(servo_id, ci.address, data, action, alert_ok)
                return
            self.transact(
                servo_id,
                action,
                self.packet_handler.writeTxRx,
                ci.address,
                ci.size,
                list(data),
                alert_ok=alert_ok,
            )

    def write_without_status(self, servo_id: int, address: int, data: Sequence[int]) -> None:
        """One SDK Write that expects no status packet (e.g. to Status Return Level). A servo
        that does answer it (Status Return Level 2 after all) is heard out and its reply
        discarded, so that it is not taken for the answer to the next request."""
        try:
            self.packet_handler.writeTxOnly(self.port, servo_id, address, len(data), list(data))
        finally:
            self.port.is_using = False
        self.drain(12 + len(data), 11)

    def find_silent(self, ids: Sequence[int], guess: int | None) -> int | None:
        """The first of ``ids`` not answering a Ping (after a group timeout), else ``guess``."""
        for sid in ids:
            try:
                self.transact(sid, "ping", self.packet_handler.ping, alert_ok=True, retries=0)
            except BusTimeoutError:
                return sid
            except GimbalError:
                continue
        return guess

    # -- our own packets on the SDK's port -------------------------------------------------------

    def send(self, packet: bytes, action: str, port: Any) -> None:
        """Write ``packet`` that has no reply (a Sync Write) to the open ``port`` (from
        :meth:`require_port`); BusError if it is cut short."""
        self.last_tx_ms = port.getCurrentTime()
        if port.writePort(packet) != len(packet):
            self.raise_for(COMM_TX_FAIL, 0, None, action)

    def _write_stuffed(
        self, servo_id: int, address: int, data: bytes, action: str, alert_ok: bool
    ) -> None:
        request = packets.instruction_packet(
            servo_id, packets.INST_WRITE, struct.pack("<H", address) + data
        )

        def parse(buf: bytearray) -> tuple[int, int | None, Any, Any]:
            code, _, rid, error, _ = packets.parse_status(buf)
            if code == COMM_SUCCESS and rid != servo_id:
                code = COMM_RX_CORRUPT
            return code, servo_id, None, error

        code, _, _, error = self.retry(self.exchange, request, parse, 11, 11)
        self.raise_for(code, error or 0, servo_id, action, alert_ok=alert_ok)

    def timeout_ms(self, tx_bytes: int, rx_bytes: int) -> float:
        """Reply timeout of a transaction of ``tx_bytes`` out and ``rx_bytes`` back, ms."""
        # Return Delay Time per servo: the configured one, else the largest possible (508 µs).
        rdt_ms = 0.508 if self.return_delay_us is None else self.return_delay_us / 1000.0
        return (
            self.port.tx_time_per_byte * (tx_bytes + rx_bytes)
            + 2.0 * sdk_port_handler.LATENCY_TIMER
            + 2.0
            + rdt_ms * max(1, len(self.ids))
        )

    def exchange(
        self, request: bytes, parse: Parse, expect: int, rx_estimate: int
    ) -> tuple[int, int | None, Any, Any]:
        """Send ``request``, collect the reply until ``parse`` accepts it or the timeout.

        ``expect`` is the reply length in bytes to wait for before parsing, ``rx_estimate`` the
        reply length for the timeout. Returns what ``parse`` returns, with ``COMM_RX_TIMEOUT``
        for a reply still incomplete at the timeout and ``COMM_TX_FAIL`` for a cut-short write.
        """
        port = self.require_port()
        port.clearPort()
        # the servos' Bus Watchdog restarts when they hear the instruction: the time before
        # it goes out (not after the reply, which a descheduled thread may take much later)
        self.last_tx_ms = port.getCurrentTime()
        if port.writePort(request) != len(request):
            return COMM_TX_FAIL, None, None, None
        port.setPacketTimeoutMillis(self.timeout_ms(len(request), rx_estimate))
        wait = self.wait
        buf = bytearray()
        while True:
            need = expect - len(buf)
            chunk = port.readPort(need if need > 0 else packets.MAX_PACKET - len(buf))
            if chunk:
                buf += chunk
                if len(buf) >= expect:
                    out = parse(buf)
                    if out[0] != COMM_RX_WAITING:
                        break
                    if len(buf) >= packets.MAX_PACKET:
                        out = (COMM_RX_CORRUPT, *out[1:])
                        break
                continue
            if port.isPacketTimeout():
                out = parse(buf)
                if out[0] == COMM_RX_WAITING:
                    # Incomplete: the servo that parse names did not (fully) answer.
                    out = (COMM_RX_TIMEOUT, *out[1:])
                break
            if wait is not None:
                wait(max(0.0, port.packet_timeout - port.getTimeSinceStart()) / 1000.0)
        self.rx_bytes = len(buf)
        return out

    def drain(self, tx_bytes: int, rx_bytes: int) -> None:
        """After a timeout, discard whatever arrives for one more timeout window.

        A reply that comes late would otherwise be taken for the answer to the retry. (One that
        comes later still can be: the protocol has no sequence numbers.)
        """
        port = self.port
        port.setPacketTimeoutMillis(self.timeout_ms(tx_bytes, rx_bytes))
        wait = self.wait
        while True:
            if port.readPort(packets.MAX_PACKET):
                continue
            if port.isPacketTimeout():
                break
            if wait is not None:
                wait(max(0.0, port.packet_timeout - port.getTimeSinceStart()) / 1000.0)
        port.clearPort()
