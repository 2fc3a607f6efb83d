"""The bus budget: how long one control cycle takes on the wire, and the largest rate it allows.

Pure arithmetic (no I/O, no clock). A control cycle is the loop's traffic of one period:

- Protocol 2.0: one Sync Write of Goal Position to every servo (broadcast, no reply), then one
  Fast Sync Read (one status packet, a segment per servo) or one Sync Read (a status packet per
  servo) of Present Position;
- Protocol 1.0 (AX-12A, no Sync Read): one Sync Write, then one Read per servo.

Every ``status_rate_hz`` the loop also reads health (:mod:`.health`): on 2.0 two group reads of
the same kind, Hardware Error Status (1 byte) and Present Input Voltage + Present Temperature
(3 bytes); on 1.0 one Read of voltage + temperature (2 bytes) per servo.

Packet sizes follow the e-Manual's packet layouts (docs/dynamixel.md §2, §4):

- 2.0 instruction ``FF FF FD 00 | ID | LEN(2) | INST | PARAM | CRC(2)``: 10 + params bytes;
  status ``FF FF FD 00 | ID | LEN(2) | 55 | ERR | DATA | CRC(2)``: 11 + data bytes;
  Fast Sync Read status: 8 + per servo ``ERR ID DATA CRC(2)`` (the last CRC is the packet's).
- 1.0 instruction ``FF FF | ID | LEN | INST | PARAM | CHK``: 6 + params bytes;
  status ``FF FF | ID | LEN | ERR | DATA | CHK``: 6 + data bytes.

Byte stuffing is not counted: Goal/Present Position of a position-mode X servo (0..4095) can
never hold ``FF FF FD``; a multi-turn position can, rarely, add a byte.

Time of one transaction = its bytes × 10 bits (8N1) / baud, + one Return Delay Time before each
servo's reply (the e-Manual does not say whether the servos of a Fast Sync Read each wait their
Return Delay Time before their segment; this counts one per servo, the conservative reading;
the simulator waits once), + the USB adapter's latency timer once per read (an FTDI chip holds
a short reply until its latency timer expires; none on the in-process simulator, a pty or a TCP
port), + :data:`HOST_S` per transaction (the host's own time, see there).

Owns :class:`BusTiming`, :func:`cycle_time_s`, :func:`health_time_s`, :func:`max_rate_hz`,
:func:`latency_for_port`, :func:`describe` and the packet-size functions. Imports nothing of
the driver: the config uses it before any port exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

__all__ = [
    "BITS_PER_BYTE",
    "HOST_S",
    "BusTiming",
    "cycle_bytes",
    "cycle_time_s",
    "describe",
    "floor_hz",
    "health_bytes",
    "health_time_s",
    "latency_for_port",
    "max_rate_hz",
    "read_bytes",
    "status_bytes",
    "sync_read_request_bytes",
    "sync_write_bytes",
    "with_read",
]

BITS_PER_BYTE = 10
"""Start bit, 8 data bits, stop bit (8N1), as the SDK's ``tx_time_per_byte`` counts."""

HOST_S = 150e-6
"""Host time per bus transaction, s: the driver building or parsing the packet, the SDK's port
calls, the system calls and the wake-up after ``select``. Measured with ``tests/bench/budget.py``
(section 2) on this project's 2-core AMD EPYC VM (CPython 3.11), idle: over the pty simulator
with wire timing off a Sync Write takes 20-27 µs and a Fast Sync Read of 3 servos 98-118 µs
(median); with wire timing on the read takes 530 µs, about 210 µs beyond its 320 µs of reply
wire time (the simulator process's wake-up included), so about 245 µs per cycle of two
transactions; 150 µs each covers that with room for the loop's own per-cycle work. Without
it the wire figure is not reachable: at 1 Mbps, 3 servos, RDT 0 the loop on main measured
2.7 % late cycles at 800 Hz and every cycle late at 950 Hz (issue 20)."""

_P2_INSTRUCTION = 10  # header 4 + ID + LEN 2 + INST + CRC 2
_P2_STATUS = 11  # header 4 + ID + LEN 2 + INST + ERR + CRC 2
_P2_FAST_HEAD = 8  # header 4 + ID + LEN 2 + INST; each segment ERR + ID + data + CRC 2
_P2_SEGMENT = 4
_P2_GROUP_PARAMS = 4  # start address 2 + data length 2
_P1_INSTRUCTION = 6  # FF FF + ID + LEN + INST + CHK
_P1_STATUS = 6  # FF FF + ID + LEN + ERR + CHK
_P1_GROUP_PARAMS = 2  # start address + data length
_P1_READ_PARAMS = 2  # address + length

# Item sizes, bytes: (goal position, present position, health reads); the X series on 2.0,
# the AX-12A on 1.0 (gimbalctl.dynamixel.models)
_POSITION_SIZE = {2.0: 4, 1.0: 2}
_HEALTH_READS = {2.0: (1, 3), 1.0: (2,)}  # HW Error Status; voltage 2 + temp 1 | volt + temp


def _check_protocol(protocol: float) -> None:
    if protocol not in (1.0, 2.0):
        raise ValueError(f"protocol must be 1.0 or 2.0, got {protocol!r}")


def sync_write_bytes(protocol: float, servos: int, size: int) -> int:
    """Bytes of a Sync Write of a ``size``-byte item to ``servos`` servos (no stuffing)."""
    _check_protocol(protocol)
    if protocol == 2.0:
        return _P2_INSTRUCTION + _P2_GROUP_PARAMS + servos * (1 + size)
    return _P1_INSTRUCTION + _P1_GROUP_PARAMS + servos * (1 + size)


def sync_read_request_bytes(servos: int) -> int:
    """Bytes of a Protocol 2.0 Sync Read or Fast Sync Read request to ``servos`` servos."""
    return _P2_INSTRUCTION + _P2_GROUP_PARAMS + servos


def status_bytes(protocol: float, size: int) -> int:
    """Bytes of one servo's status packet carrying ``size`` data bytes."""
    _check_protocol(protocol)
    return (_P2_STATUS if protocol == 2.0 else _P1_STATUS) + size


def read_bytes(protocol: float, servos: int, size: int, *, fast: bool) -> tuple[int, int]:
    """(bytes sent, bytes received) of reading a ``size``-byte item from every servo.

    2.0: one Sync Read (``fast=False``) or Fast Sync Read; 1.0: one Read per servo (``fast`` is
    ignored: Protocol 1.0 has neither).
    """
    _check_protocol(protocol)
    if protocol == 1.0:
        per = _P1_INSTRUCTION + _P1_READ_PARAMS
        return servos * per, servos * status_bytes(1.0, size)
    sent = sync_read_request_bytes(servos)
    if fast:
        return sent, _P2_FAST_HEAD + servos * (_P2_SEGMENT + size)
    return sent, servos * status_bytes(2.0, size)


@dataclass(frozen=True)
class BusTiming:
    """What the time of a control cycle depends on.

    Attributes
    ----------
    baudrate : int
        Bits per second.
    servos : int
        Servos on the bus, all read and written every cycle.
    protocol : float
        1.0 (AX-12A: 2-byte positions, a Read per servo) or 2.0 (X series: 4-byte positions).
    fast_sync_read : bool
        Protocol 2.0 reads with Fast Sync Read (one status packet) instead of Sync Read.
    return_delay_s : float
        Each servo's Return Delay Time, s.
    latency_s : float
        The USB adapter's latency timer, s, waited once per read (0: no such adapter).
    host_s : float
        Host time per transaction, s (:data:`HOST_S`).
    """

    baudrate: int
    servos: int
    protocol: float = 2.0
    fast_sync_read: bool = True
    return_delay_s: float = 0.0
    latency_s: float = 0.0
    host_s: float = HOST_S

    def __post_init__(self) -> None:
        _check_protocol(self.protocol)
        if not self.baudrate > 0 or not self.servos > 0:
            raise ValueError(f"baudrate and servos must be > 0, got {self.baudrate}, {self.servos}")
        if min(self.return_delay_s, self.latency_s, self.host_s) < 0:
            raise ValueError("return_delay_s, latency_s and host_s must be >= 0")

    @property
    def fast(self) -> bool:
        """Whether reads are Fast Sync Reads (never on Protocol 1.0)."""
        return self.fast_sync_read and self.protocol == 2.0

    @property
    def byte_s(self) -> float:
        """Time of one byte on the wire, s."""
        return BITS_PER_BYTE / self.baudrate


def _read_time_s(bus: BusTiming, size: int) -> float:
    """One read of a ``size``-byte item from every servo, s (all its transactions)."""
    sent, received = read_bytes(bus.protocol, bus.servos, size, fast=bus.fast)
    reads = 1 if bus.protocol == 2.0 else bus.servos  # transactions, each awaiting replies
    return (
        (sent + received) * bus.byte_s
        + bus.servos * bus.return_delay_s
        + reads * (bus.latency_s + bus.host_s)
    )


def cycle_bytes(bus: BusTiming) -> int:
    """Bytes on the wire in one control cycle: the goal Sync Write, the position read's
    request(s) and its reply(ies)."""
    size = _POSITION_SIZE[bus.protocol]
    return sync_write_bytes(bus.protocol, bus.servos, size) + sum(
        read_bytes(bus.protocol, bus.servos, size, fast=bus.fast)
    )


def health_bytes(bus: BusTiming) -> int:
    """Bytes on the wire of one health read (:func:`gimbalctl.dynamixel.health.read_health`)."""
    return sum(
        sum(read_bytes(bus.protocol, bus.servos, size, fast=bus.fast))
        for size in _HEALTH_READS[bus.protocol]
    )


def cycle_time_s(bus: BusTiming) -> float:
    """Time of one control cycle on ``bus``, s: the goal Sync Write and the position read.

    Sync Write: its bytes + one host allowance (broadcast: no reply, no latency timer). Read:
    request and reply bytes, a Return Delay Time per servo, the latency timer and the host
    allowance per read transaction (one on 2.0, one per servo on 1.0).
    """
    size = _POSITION_SIZE[bus.protocol]
    write = sync_write_bytes(bus.protocol, bus.servos, size) * bus.byte_s + bus.host_s
    return write + _read_time_s(bus, size)


def health_time_s(bus: BusTiming) -> float:
    """Time of one health read on ``bus``, s: on 2.0 two group reads (Hardware Error Status;
    voltage and temperature), on 1.0 a Read of voltage and temperature per servo."""
    return sum(_read_time_s(bus, size) for size in _HEALTH_READS[bus.protocol])


def max_rate_hz(bus: BusTiming, status_rate_hz: float = 5.0) -> float:
    """The largest control rate ``bus`` can carry, Hz, with health read at ``status_rate_hz``.

    Two conditions, both must hold at rate r (cycle time T_c, health read T_h, s):

    - the bus time per second fits in a second: r·T_c + min(r, status_rate_hz)·T_h <= 1
      (health reads amortised; at most one per cycle);
    - a cycle with a health read fits in two periods, T_c + T_h <= 2/r, so the cycle after
      it does not start more than one period late (the loop's definition of a late cycle).
    """
    if not status_rate_hz > 0:
        raise ValueError(f"status_rate_hz must be > 0, got {status_rate_hz!r}")
    t_c, t_h = cycle_time_s(bus), health_time_s(bus)
    amortised = (1.0 - status_rate_hz * t_h) / t_c
    if amortised < status_rate_hz:  # a health read every cycle
        amortised = 1.0 / (t_c + t_h)
    return min(amortised, 2.0 / (t_c + t_h))


def latency_for_port(port: str, latency_timer_ms: float) -> float:
    """The latency timer a read on ``port`` waits, s: ``latency_timer_ms`` on a serial device
    (a USB adapter), 0 on the in-process simulator ``"sim"``, a pty ``/dev/pts/N`` and a
    ``socket://`` port."""
    if port == "sim" or port.startswith("/dev/pts/") or port.startswith("socket://"):
        return 0.0
    return latency_timer_ms / 1000.0


def describe(bus: BusTiming) -> str:
    """The parameters of ``bus`` in words, e.g. ``"1 Mbps, 3 servos, Protocol 2.0, Fast Sync
    Read, Return Delay Time 0 µs, latency timer 1 ms"``."""
    baud = bus.baudrate
    speed = f"{baud / 1e6:g} Mbps" if baud >= 1_000_000 else f"{baud:,} bps"
    if bus.protocol == 1.0:
        read = "a Read per servo"
    else:
        read = "Fast Sync Read" if bus.fast else "Sync Read"
    latency = f"latency timer {bus.latency_s * 1000:g} ms" if bus.latency_s else "no latency timer"
    return (
        f"{speed}, {bus.servos} servo{'s' if bus.servos != 1 else ''}, Protocol {bus.protocol:.1f}"
        f", {read}, Return Delay Time {bus.return_delay_s * 1e6:g} µs, {latency}"
    )


def floor_hz(rate_hz: float) -> int:
    """``rate_hz`` rounded down to a whole Hz (a limit is never rounded up)."""
    return math.floor(rate_hz + 1e-9)


def with_read(bus: BusTiming, fast: bool) -> BusTiming:
    """``bus`` with Fast Sync Read on or off."""
    return replace(bus, fast_sync_read=fast)
