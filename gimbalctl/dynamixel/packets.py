"""Dynamixel Protocol 2.0 / 1.0 packets for the driver's hot path, built and parsed here.

The SDK's own packet code is slow (its CRC rebuilds a 256-entry table on every call) and wrong
in places (docs/dynamixel.md §1.6: B1 it never byte-stuffs what it sends, B2 its de-stuffing
drops bytes, B3/B6 group reads drop the per-servo error byte). The driver keeps the SDK's port
and does the streaming packets itself with the classes below:

- :class:`SyncWrite` builds a Sync Write (0x83) of one item for a fixed list of IDs.
- :class:`SyncRead` holds a pre-built Sync Read (0x82) or Fast Sync Read (0x8A) request and
  parses the replies: CRC, framing, ID order, per-servo error byte and data length.
- :class:`SyncWrite1` / :func:`read_request1` / :func:`parse_status1`: the Protocol 1.0 pieces
  (checksum, no Sync Read).

Protocol 2.0 (e-Manual, reference §2)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H      LEN = len(PARAM) + 3

CRC-16/UMTS (poly 0x8005, init 0, MSB first) over everything before the CRC, after stuffing;
stuffing adds an ``FD`` after every ``FF FF FD`` in INST..PARAM. Fast Sync Read replies are one
packet with ID 0xFE and are never stuffed.

Parsers return a result code with the dynamixel-sdk's own values (``COMM_SUCCESS``,
``COMM_RX_WAITING`` when more bytes are needed, ``COMM_RX_CORRUPT``) so the driver turns every
code into an exception in one place (:meth:`.link.Link.raise_for`). No exceptions are raised
here for bad replies. Imports only the SDK's result codes and :mod:`gimbalctl.errors`; must not
import the port, the link or the bus.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from dynamixel_sdk.robotis_def import (
    COMM_RX_CORRUPT,
    COMM_RX_WAITING,
    COMM_SUCCESS,
)

from gimbalctl.errors import InputError

__all__ = [
    "BROADCAST_ID",
    "CRC_TABLE",
    "INST_FAST_SYNC_READ",
    "INST_PING",
    "INST_READ",
    "INST_STATUS",
    "INST_SYNC_READ",
    "INST_SYNC_WRITE",
    "INST_WRITE",
    "SyncRead",
    "SyncWrite",
    "SyncWrite1",
    "checksum1",
    "crc16",
    "instruction_packet",
    "instruction_packet1",
    "parse_status",
    "parse_status1",
    "read_request1",
    "stuff",
    "unstuff",
]

BROADCAST_ID = 0xFE
INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_FAST_SYNC_READ = 0x8A

HEADER = b"\xff\xff\xfd\x00"
_PATTERN = b"\xff\xff\xfd"
MAX_PACKET = 1024  # bytes, the SDK's TXPACKET_MAX_LEN / RXPACKET_MAX_LEN


def _build_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE: tuple[int, ...] = _build_table()
"""CRC-16/UMTS lookup table (poly 0x8005, MSB first), built once at import."""


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/UMTS of ``data``, continuing from ``crc`` (0 for a fresh CRC)."""
    table = CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFF00) ^ table[(crc >> 8) ^ byte]
    return crc


def stuff(body: bytes | bytearray) -> bytes:
    """Byte-stuff ``body`` (INST..last PARAM): an ``FD`` after every ``FF FF FD``."""
    if _PATTERN not in body:
        return bytes(body)
    out = bytearray()
    i, n = 0, len(body)
    while i < n:
        if body[i : i + 3] == _PATTERN:
            out += b"\xff\xff\xfd\xfd"
            i += 3
        else:
            out.append(body[i])
            i += 1
    return bytes(out)


def unstuff(body: bytes | bytearray | memoryview) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``.

    Scans the input left to right without rewriting it in place, so two stuffed runs in one
    payload (the SDK's bug B2) come out whole.
    """
    raw = bytes(body)
    if b"\xff\xff\xfd\xfd" not in raw:
        return raw
    out = bytearray()
    i, n = 0, len(raw)
    while i < n:
        if raw[i : i + 4] == b"\xff\xff\xfd\xfd":
            out += _PATTERN
            i += 4
        else:
            out.append(raw[i])
            i += 1
    return bytes(out)


def instruction_packet(servo_id: int, instruction: int, params: bytes | bytearray = b"") -> bytes:
    """A complete Protocol 2.0 instruction packet: header, stuffed body, LEN and CRC.

    Parameters
    ----------
    servo_id : int
        0..252, or 0xFE (broadcast).
    instruction : int
        Instruction code, e.g. ``INST_SYNC_WRITE``.
    params : bytes
        Parameters before stuffing.
    """
    if not (0 <= servo_id <= 0xFC or servo_id == BROADCAST_ID):
        raise InputError(f"servo ID must be 0..252 or 254 (broadcast), got {servo_id!r}")
    body = stuff(bytes((instruction,)) + bytes(params))
    length = len(body) + 2
    if length + 7 > MAX_PACKET:
        raise InputError(f"instruction packet of {length + 7} bytes exceeds {MAX_PACKET}")
    pkt = bytearray(HEADER)
    pkt += bytes((servo_id, length & 0xFF, length >> 8))
    pkt += body
    crc = crc16(pkt)
    pkt += bytes((crc & 0xFF, crc >> 8))
    return bytes(pkt)


_FORMATS = {1: "B", 2: "H", 4: "I"}
_SIGNED_FORMATS = {1: "b", 2: "h", 4: "i"}


def _check_ids(ids: Sequence[int], max_id: int = 0xFC) -> tuple[int, ...]:
    ids = tuple(int(i) for i in ids)
    if not ids:
        raise InputError("at least one servo ID is needed")
    if len(set(ids)) != len(ids):
        raise InputError(f"duplicate servo IDs in {list(ids)!r}")
    for i in ids:
        if not 0 <= i <= max_id:
            raise InputError(f"servo ID must be 0..{max_id}, got {i!r}")
    return ids


class SyncWrite:
    """A Protocol 2.0 Sync Write of one item to a fixed list of servos.

    Parameters
    ----------
    address : int
        Start address of the item (e.g. 116, Goal Position).
    size : int
        Item size in bytes (1, 2 or 4).
    ids : sequence of int
        Servo IDs, in the order :meth:`build` takes the values.
    signed : bool
        Whether values are two's-complement signed (Goal Position is).
    """

    def __init__(self, address: int, size: int, ids: Sequence[int], *, signed: bool = False):
        if size not in _FORMATS:
            raise InputError(f"item size must be 1, 2 or 4 bytes, got {size!r}")
        self.address, self.size = address, size
        self.ids = _check_ids(ids)
        n = len(self.ids)
        fmt = (_SIGNED_FORMATS if signed else _FORMATS)[size]
        self._lo = -(1 << (8 * size - 1)) if signed else 0
        self._hi = (1 << (8 * size - 1)) - 1 if signed else (1 << (8 * size)) - 1
        length = 7 + n * (1 + size)  # INST + addr 2 + len 2 + n*(ID+data) + CRC 2
        self._prefix = HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, INST_SYNC_WRITE))
        self._prefix += struct.pack("<HH", address, size)
        self._prefix_crc = crc16(self._prefix)
        self._data = struct.Struct("<" + ("B" + fmt) * n)
        self._args: list[int] = [0] * (2 * n)
        self._args[0::2] = self.ids

    def build(self, values: Sequence[int]) -> bytes:
        """The packet writing ``values[k]`` to ``ids[k]``.

        Raises InputError if the count is wrong or a value does not fit the item (never
        truncated); the packet is byte-stuffed when its data needs it.
        """
        args = self._args
        if len(values) != len(self.ids):
            raise InputError(
                f"expected {len(self.ids)} values for IDs {list(self.ids)}, got {len(values)}"
            )
        args[1::2] = values
        try:
            data = self._data.pack(*args)
        except struct.error:
            raise InputError(self._misfit(values)) from None
        if _PATTERN in data:
            return instruction_packet(BROADCAST_ID, INST_SYNC_WRITE, self._prefix[8:] + data)
        crc = crc16(data, self._prefix_crc)
        return self._prefix + data + bytes((crc & 0xFF, crc >> 8))

    def _misfit(self, values: Sequence[int]) -> str:
        for sid, v in zip(self.ids, values, strict=True):
            if not (hasattr(v, "__index__") and self._lo <= v <= self._hi):
                return (
                    f"value {v!r} for servo ID {sid} does not fit a {self.size}-byte item "
                    f"[{self._lo}, {self._hi}] at address {self.address}"
                )
        return f"values {list(values)!r} do not fit a {self.size}-byte item"


class SyncRead:
    """A Protocol 2.0 (Fast) Sync Read of one block of bytes from a fixed list of servos.

    Parameters
    ----------
    address : int
        Start address of the block (e.g. 132, Present Position).
    fields : sequence of (size, signed)
        The items of the block in address order, e.g. ``[(4, True)]`` for Present Position or
        ``[(2, False), (1, False)]`` for Present Input Voltage + Present Temperature (144..146).
        Their sizes add up to the block length.
    ids : sequence of int
        Servo IDs; the replies come in this order.
    fast : bool
        Fast Sync Read (0x8A, one combined reply) instead of Sync Read (0x82, one status each).

    Attributes
    ----------
    request : bytes
        The instruction packet, built once.
    reply_length : int
        Bytes of a complete reply without stuffing (the minimum to wait for).
    """

    def __init__(
        self,
        address: int,
        fields: Sequence[tuple[int, bool]],
        ids: Sequence[int],
        *,
        fast: bool,
    ):
        self.address = address
        self.ids = _check_ids(ids)
        self.fast = fast
        fmt = "".join((_SIGNED_FORMATS if s else _FORMATS)[n] for n, s in fields)
        self.length = sum(n for n, _ in fields)
        self.nfields = len(fields)
        n = len(self.ids)
        inst = INST_FAST_SYNC_READ if fast else INST_SYNC_READ
        self.request = instruction_packet(
            BROADCAST_ID, inst, struct.pack("<HH", address, self.length) + bytes(self.ids)
        )
        seg = 4 + self.length  # ERR ID data CRC
        if fast:
            total = 8 + n * seg
            rlen = total - 7
            self._prefix = HEADER + bytes((BROADCAST_ID, rlen & 0xFF, rlen >> 8, INST_STATUS))
            self._prefix_crc = crc16(self._prefix)
            self._fast = struct.Struct("<8x" + ("BB" + fmt + "H") * n)
            self._stride = 3 + self.nfields
            self.reply_length = total
        else:
            self._prefix = HEADER
            self._status = struct.Struct("<" + fmt)
            self.reply_length = n * (11 + self.length)

    def parse(
        self, buf: bytes | bytearray
    ) -> tuple[int, int | None, list[tuple[int, ...] | None], list[int | None]]:
        """Parse the reply bytes received so far.

        Returns
        -------
        code : int
            ``COMM_SUCCESS``; ``COMM_RX_WAITING`` if more bytes are needed; ``COMM_RX_CORRUPT``.
        bad_id : int or None
            The servo whose reply (or segment) is missing or corrupt, when one can be named
            (for ``COMM_RX_WAITING``: the first servo whose reply is incomplete).
        values : list
            Per servo (in ``ids`` order): the tuple of field values, or None (no data).
        errors : list
            Per servo: its status error byte (bit 7 = hardware alert), or None (no reply).
        """
        n = len(self.ids)
        values: list[tuple[int, ...] | None] = [None] * n
        errors: list[int | None] = [None] * n
        # Bytes before the reply (garbage, a stale packet) are skipped: a Fast reply is found by
        # its whole 8-byte prefix (header, ID 0xFE, LEN, 0x55).
        start = buf.find(self._prefix)
        if start < 0:
            return COMM_RX_WAITING, self.ids[0], values, errors
        if self.fast:
            return self._parse_fast(buf, start, values, errors)
        return self._parse_plain(buf, start, values, errors)

    def _parse_fast(self, buf, start, values, errors):
        end = start + self.reply_length
        if len(buf) < end:
            # Name the first servo whose segment has not (fully) arrived.
            got = max(0, len(buf) - start - 8) // (4 + self.length)
            return COMM_RX_WAITING, self.ids[min(got, len(self.ids) - 1)], values, errors
        pkt = memoryview(buf)[start:end]
        fields = self._fast.unpack_from(pkt)
        stride = self._stride
        if crc16(pkt[8:-2], self._prefix_crc) != fields[-1]:
            return COMM_RX_CORRUPT, None, values, errors
        nf = self.nfields
        for k, sid in enumerate(self.ids):
            base = k * stride
            if fields[base + 1] != sid:
                return COMM_RX_CORRUPT, sid, values, errors
            errors[k] = fields[base]
            values[k] = fields[base + 2 : base + 2 + nf]
        return COMM_SUCCESS, None, values, errors

    def _parse_plain(self, buf, start, values, errors):
        pos = start
        status = self._status
        ids = self.ids
        k = 0
        while k < len(ids):
            sid = ids[k]
            code, end, rid, error, data = parse_status(buf, pos)
            if code != COMM_SUCCESS:
                return code, sid, values, errors
            if rid != sid:
                if rid in ids[k:]:
                    # A later servo answered first: out of instruction order (the SDK times
                    # out here, B8).
                    return COMM_RX_CORRUPT, sid, values, errors
                pos = end  # a stale or stray packet (e.g. a late reply to an earlier request)
                continue
            pos = end
            if data and len(data) != self.length:
                continue  # this servo's reply to some other request (stale): not ours
            errors[k] = error
            if data:
                values[k] = status.unpack(data)
            # else: an error status without data (the SDK's IndexError, B3); values[k] = None.
            k += 1
        return COMM_SUCCESS, None, values, errors


def parse_status(
    buf: bytes | bytearray, pos: int = 0
) -> tuple[int, int, int | None, int | None, bytes]:
    """Parse one Protocol 2.0 status packet at or after ``buf[pos]`` (garbage before is skipped).

    Returns ``(code, end, servo_id, error, params)``: code ``COMM_SUCCESS``,
    ``COMM_RX_WAITING`` (incomplete) or ``COMM_RX_CORRUPT`` (bad length, instruction or CRC);
    ``end`` the index after the packet; ``params`` de-stuffed, without the error byte.
    """
    start = buf.find(HEADER, pos)
    if start < 0 or start + 11 > len(buf):
        return COMM_RX_WAITING, pos, None, None, b""
    rid, length = buf[start + 4], buf[start + 5] | (buf[start + 6] << 8)
    end = start + 7 + length
    if length < 4 or length + 7 > MAX_PACKET or buf[start + 7] != INST_STATUS:
        return COMM_RX_CORRUPT, start, rid, None, b""
    if end > len(buf):
        return COMM_RX_WAITING, start, rid, None, b""
    if crc16(memoryview(buf)[start : end - 2]) != buf[end - 2] | (buf[end - 1] << 8):
        return COMM_RX_CORRUPT, end, rid, None, b""
    return COMM_SUCCESS, end, rid, buf[start + 8], unstuff(memoryview(buf)[start + 9 : end - 2])


# --- Protocol 1.0 ------------------------------------------------------------------------------


def checksum1(body: bytes | bytearray | memoryview) -> int:
    """Protocol 1.0 checksum of ID..last PARAM: ``~sum & 0xFF``."""
    return ~sum(body) & 0xFF


def instruction_packet1(servo_id: int, instruction: int, params: bytes | bytearray = b"") -> bytes:
    """A complete Protocol 1.0 instruction packet ``FF FF ID LEN INST PARAM... CHKSUM``."""
    if not (0 <= servo_id <= 0xFD or servo_id == BROADCAST_ID):
        raise InputError(f"servo ID must be 0..253 or 254 (broadcast), got {servo_id!r}")
    length = len(params) + 2
    if length + 4 > 250:
        raise InputError(f"Protocol 1.0 packet of {length + 4} bytes exceeds 250")
    body = bytes((servo_id, length, instruction)) + bytes(params)
    return b"\xff\xff" + body + bytes((checksum1(body),))


def read_request1(servo_id: int, address: int, length: int) -> bytes:
    """Protocol 1.0 READ of ``length`` bytes from ``address`` of servo ``servo_id``."""
    return instruction_packet1(servo_id, INST_READ, bytes((address, length)))


def parse_status1(
    buf: bytes | bytearray, servo_id: int, length: int
) -> tuple[int, int | None, bytes | None]:
    """Parse a Protocol 1.0 status packet ``FF FF ID LEN ERR PARAM... CHKSUM`` from ``buf``.

    Returns ``(code, error, data)``: code as in :meth:`SyncRead.parse`; ``error`` the error
    bitmask; ``data`` the ``length`` parameter bytes (None if the status carries none).
    """
    start = buf.find(b"\xff\xff")
    while start >= 0 and start + 2 < len(buf) and buf[start + 2] == 0xFF:
        start += 1  # FF FF FF ...: the header is the last two FFs
    if start < 0 or len(buf) < start + 6:
        return COMM_RX_WAITING, None, None
    rid, plen = buf[start + 2], buf[start + 3]
    end = start + 4 + plen
    if plen < 2:
        return COMM_RX_CORRUPT, None, None
    if len(buf) < end:
        return COMM_RX_WAITING, None, None
    if checksum1(memoryview(buf)[start + 2 : end - 1]) != buf[end - 1] or rid != servo_id:
        return COMM_RX_CORRUPT, None, None
    error = buf[start + 4]
    data = bytes(buf[start + 5 : end - 1])
    if not data:
        return COMM_SUCCESS, error, None
    if len(data) != length:
        return COMM_RX_CORRUPT, error, None
    return COMM_SUCCESS, error, data


class SyncWrite1:
    """A Protocol 1.0 Sync Write (0x83) of one unsigned item (1 or 2 bytes) to fixed IDs."""

    def __init__(self, address: int, size: int, ids: Sequence[int]):
        if size not in (1, 2):
            raise InputError(f"Protocol 1.0 item size must be 1 or 2 bytes, got {size!r}")
        self.address, self.size = address, size
        self.ids = _check_ids(ids, 0xFD)
        self._struct = struct.Struct("<" + ("B" + _FORMATS[size]) * len(self.ids))
        self._args: list[int] = [0] * (2 * len(self.ids))
        self._args[0::2] = self.ids

    def build(self, values: Sequence[int]) -> bytes:
        """The packet writing ``values[k]`` to ``ids[k]``; InputError if one does not fit."""
        if len(values) != len(self.ids):
            raise InputError(
                f"expected {len(self.ids)} values for IDs {list(self.ids)}, got {len(values)}"
            )
        self._args[1::2] = values
        try:
            data = self._struct.pack(*self._args)
        except struct.error:
            raise InputError(
                f"values {list(values)!r} do not fit a {self.size}-byte unsigned item at "
                f"address {self.address}"
            ) from None
        return instruction_packet1(
            BROADCAST_ID, INST_SYNC_WRITE, bytes((self.address, self.size)) + data
        )
