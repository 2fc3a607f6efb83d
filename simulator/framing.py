"""Packet framing written from the e-Manual: Protocol 2.0 and 1.0, both directions.

Protocol 2.0 instruction: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM… | CRC_L CRC_H`` with
LEN = params + 3 counted after byte stuffing (``FF FF FD`` → ``FF FF FD FD`` from INST to the last
param) and the CRC over the stuffed packet. Status: INST = 0x55 then ERR. Fast Sync/Bulk Read
replies are never stuffed.

Protocol 1.0: ``FF FF | ID | LEN | INST/ERR | PARAM… | CHKSUM``, LEN = params + 2.

:class:`Parser2` and :class:`Parser1` cut a byte stream into packets: header search with resync
after garbage, length sanity, a byte-to-byte timeout (a gap > 1.5 ms in 2.0, > 100 ms in 1.0,
inside a packet abandons it),
and CRC / checksum checks (a bad packet is still returned, flagged, so the servo can answer
CRC Error as the e-Manual says).

Owns: packet building and parsing for both protocols. Must not import the servo or the bus;
imports only :mod:`simulator.checksum`.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from simulator.checksum import CRC_TABLE, checksum1, crc16, position_tables, zero_run

__all__ = [
    "BYTE_GAP1_S",
    "BYTE_GAP_S",
    "Packet",
    "Parser1",
    "Parser2",
    "false_header",
    "instruction1",
    "instruction2",
    "status1",
    "status2",
    "status2_4",
    "stuff",
    "unstuff",
]

BYTE_GAP_S = 1.5e-3  # Protocol 2.0 inter-byte timeout inside an instruction packet, s (e-Manual)
BYTE_GAP1_S = 0.1  # Protocol 1.0 inter-byte timeout, s (e-Manual "Byte to Byte Time": 100 ms)
MAX_LEN2 = 1024  # largest LEN accepted (the SDK's packet buffer size)
MAX_LEN1 = 246  # Protocol 1.0: largest LEN (a 250-byte packet, the SDK's buffer size)
HEADER2 = b"\xff\xff\xfd"


class Packet(NamedTuple):
    """One instruction packet as received.

    ``params`` are de-stuffed; ``ok`` is False when the CRC / checksum did not match.
    """

    servo_id: int
    instruction: int
    params: bytes
    ok: bool


def stuff(body: bytes) -> bytes:
    """Byte-stuff ``body`` (INST … last param): an ``FD`` after every ``FF FF FD``."""
    if HEADER2 not in body:
        return body
    out = bytearray()
    i, n = 0, len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(0xFD)
        i += 1
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove byte stuffing: drop the ``FD`` that follows each ``FF FF FD``."""
    if b"\xff\xff\xfd\xfd" not in body:
        return body
    out = bytearray()
    i, n = 0, len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if (b == 0xFD and i + 1 < n and body[i + 1] == 0xFD and len(out) >= 3
                and out[-2] == 0xFF and out[-3] == 0xFF):
            i += 1  # skip the stuffing byte
        i += 1
    return bytes(out)


def _frame2(servo_id: int, body: bytes) -> bytes:
    n = len(body) + 2
    head = b"\xff\xff\xfd\x00" + bytes((servo_id, n & 0xFF, n >> 8))
    pkt = head + body
    c = crc16(pkt)
    return pkt + bytes((c & 0xFF, c >> 8))


def instruction2(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 instruction packet (stuffed, with CRC)."""
    return _frame2(servo_id, stuff(bytes((instruction,)) + bytes(params)))


_STATUS_HEAD: dict[tuple[int, int], tuple[bytes, int]] = {}


_STATUS_SEEN: dict[tuple[int, int, bytes], bytes] = {}  # a servo at rest repeats its replies


def status2(servo_id: int, error: int, params: bytes | bytearray = b"") -> bytes:
    """A Protocol 2.0 status packet (INST 0x55, ERR, params; stuffed, with CRC)."""
    if type(params) is not bytes:
        params = bytes(params)
    key3 = (servo_id, error, params)
    pkt = _STATUS_SEEN.get(key3)
    if pkt is None:
        pkt = _build_status2(servo_id, error, params)
        if len(_STATUS_SEEN) > 4096:
            _STATUS_SEEN.clear()
        _STATUS_SEEN[key3] = pkt
    return pkt


_P0, _P1, _P2, _P3 = position_tables(4)
_HEAD4: dict[int, tuple[bytes, int]] = {}  # ID << 8 | ERR -> (header + ERR, its CRC run on)
_PACK4 = struct.Struct("<9s4sH").pack


def status2_4(servo_id: int, error: int, data: bytes) -> bytes:
    """``status2(servo_id, error, data)`` for exactly 4 data bytes (a Present Position reply,
    the Sync Read hot path): the CRC from byte-position tables, nothing memoised."""
    head = _HEAD4.get(servo_id << 8 | error)
    if head is None:
        h = b"\xff\xff\xfd\x00" + bytes((servo_id, 8, 0, 0x55, error))
        head = _HEAD4[servo_id << 8 | error] = (h, zero_run(crc16(h), 4))
    if 0xFD in data:  # may need stuffing: the general path
        return _build_status2(servo_id, error, data)
    c = head[1] ^ _P3[data[0]] ^ _P2[data[1]] ^ _P1[data[2]] ^ _P0[data[3]]
    return _PACK4(head[0], data, c)


def _build_status2(servo_id: int, error: int, params: bytes) -> bytes:
    body = bytes((error,)) + params
    if b"\xfd" in body:
        body = stuff(b"\x55" + body)[1:]
    key = (servo_id, len(body))
    head = _STATUS_HEAD.get(key)
    if head is None:
        n = len(body) + 3
        h = b"\xff\xff\xfd\x00" + bytes((servo_id, n & 0xFF, n >> 8, 0x55))
        head = _STATUS_HEAD[key] = (h, crc16(h))
    if len(body) > 8:
        c = crc16(body, head[1])
    else:  # short bodies (ERR + up to 7 bytes): the byte loop inline
        c = head[1]
        table = CRC_TABLE
        for b in body:
            c = ((c << 8) & 0xFFFF) ^ table[(c >> 8) ^ b]
    return head[0] + body + bytes((c & 0xFF, c >> 8))


def instruction1(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A Protocol 1.0 instruction packet with checksum."""
    body = bytes((servo_id, len(params) + 2, instruction)) + bytes(params)
    return b"\xff\xff" + body + bytes((checksum1(body),))


def status1(servo_id: int, error: int, params: bytes | bytearray = b"") -> bytes:
    """A Protocol 1.0 status packet (ERR, params) with checksum."""
    body = bytes((servo_id, len(params) + 2, error)) + bytes(params)
    return b"\xff\xff" + body + bytes((checksum1(body),))


_new_packet = tuple.__new__  # Packet(...) without its Python-level __new__ (the hot path)


_CRC_SEEN: dict[bytes, bool] = {}  # packets already checked (the same Sync Read every cycle)


_HEAD_CRC: dict[bytes, int] = {}  # the CRC register after a packet's first 12 bytes

_REPEATED = frozenset({0x01, 0x02, 0x82, 0x8A, 0x92, 0x9A})  # requests sent again and again


def _crc_ok(pkt: bytes) -> bool:
    """Whether the packet's last two bytes are the CRC of the rest (memoised for requests
    that repeat, like the Sync Read of every cycle; bounded)."""
    repeated = len(pkt) > 7 and pkt[7] in _REPEATED
    ok = _CRC_SEEN.get(pkt) if repeated else None
    if ok is None:
        if len(pkt) > 14:  # header, INST and 4 params (address, length) recur: their CRC too
            head = pkt[:12]
            crc = _HEAD_CRC.get(head)
            if crc is None:
                if len(_HEAD_CRC) > 256:
                    _HEAD_CRC.clear()
                crc = _HEAD_CRC[head] = crc16(head)
            crc = crc16(pkt[12:-2], crc)
        else:
            crc = crc16(pkt[:-2])
        ok = crc == (pkt[-2] | (pkt[-1] << 8))
        if repeated:
            if len(_CRC_SEEN) > 1024:
                _CRC_SEEN.clear()
            _CRC_SEEN[pkt] = ok
    return ok


def false_header(pkt: bytes) -> int:
    """Index of an ``FF FF FD`` inside ``pkt``'s INST…params that is *not* stuffed (not followed
    by ``FD``), or -1. A servo reading the stream sees a new header there (reference §1.6 B1:
    the Python SDK sends such packets unstuffed)."""
    body = pkt[7:-2]
    i = body.find(HEADER2)
    while i >= 0:
        if body[i + 3:i + 4] != b"\xfd":
            return 7 + i
        i = body.find(HEADER2, i + 4)
    return -1


class Parser2:
    """Cuts a Protocol 2.0 byte stream into instruction packets.

    Parameters
    ----------
    unstuffed : str
        What an unstuffed ``FF FF FD`` inside a packet does: ``"resync"`` (the servo takes it
        for a new header and the packet is lost, as on a real bus) or ``"accept"`` (the packet
        is taken by its LEN, as if it had been stuffed).
    """

    __slots__ = ("_buf", "_last_t", "_strict")

    def __init__(self, unstuffed: str = "resync") -> None:
        self._buf = bytearray()
        self._last_t = -1.0
        self._strict = unstuffed == "resync"

    def feed(self, data: bytes, t_first: float, t_last: float) -> list[Packet]:
        """Add ``data`` whose first byte arrived at ``t_first`` and last at ``t_last`` (s)."""
        buf = self._buf
        n = len(data)
        if (not buf and n >= 10 and data[:4] == b"\xff\xff\xfd\x00"
                and (data[5] | (data[6] << 8)) + 7 == n):
            # the usual case: one whole packet in one write (checked as _scan would)
            self._last_t = t_last
            ok = _CRC_SEEN.get(data)  # a request checked before (_crc_ok's memo, inline)
            if ok or (ok is None and _crc_ok(data)):
                body = data[8:-2]
                if 0xFD not in body:
                    return [_new_packet(Packet, (data[4], data[7], body, True))]
                j = false_header(data) if self._strict else -1
                if j < 0:
                    return [Packet(data[4], data[7], unstuff(body), True)]
                buf += data[j:]  # the servo restarts at the false header
                return self._scan()
            buf += data
            return self._scan()
        if buf and t_first - self._last_t > BYTE_GAP_S:
            # byte-to-byte timeout: the partial packet is abandoned, the servo waits for the
            # next header (e-Manual)
            buf.clear()
        self._last_t = t_last
        buf += data
        return self._scan()

    def _scan(self) -> list[Packet]:
        """Extract every complete packet; an incomplete one stays buffered."""
        buf = self._buf
        out: list[Packet] = []
        while True:
            i = buf.find(HEADER2)
            if i < 0:
                # keep a possible header prefix (FF, FF FF) at the end
                keep = 2 if buf.endswith(b"\xff\xff") else 1 if buf.endswith(b"\xff") else 0
                del buf[:len(buf) - keep]
                return out
            if i:
                del buf[:i]
            if len(buf) < 8:
                return out
            if buf[3] != 0x00:  # reserved byte (FD would be a stuffed FF FF FD FD)
                del buf[:1]
                continue
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > MAX_LEN2:
                del buf[:1]
                continue
            total = length + 7
            if len(buf) < total:
                return out
            pkt = bytes(buf[:total])
            ok = _crc_ok(pkt)
            if not ok:
                # maybe a false header inside garbage: resync one byte later
                del buf[:1]
                out.append(Packet(pkt[4], pkt[7], b"", False))
                continue
            if self._strict and 0xFD in pkt[8:-2]:
                j = false_header(pkt)
                if j >= 0:
                    del buf[:j]  # the servo restarts at the false header
                    continue
            del buf[:total]
            out.append(Packet(pkt[4], pkt[7], unstuff(pkt[8:-2]), True))


class Parser1:
    """Cuts a Protocol 1.0 byte stream into instruction packets."""

    __slots__ = ("_buf", "_last_t")

    def __init__(self) -> None:
        self._buf = bytearray()
        self._last_t = -1.0

    def feed(self, data: bytes, t_first: float, t_last: float) -> list[Packet]:
        """Add ``data`` whose first byte arrived at ``t_first`` and last at ``t_last`` (s)."""
        buf = self._buf
        if buf and t_first - self._last_t > BYTE_GAP1_S:
            buf.clear()  # byte-to-byte timeout: wait for the next header
        self._last_t = t_last
        buf += data
        return self._scan()

    def _scan(self) -> list[Packet]:
        buf = self._buf
        out: list[Packet] = []
        while True:
            i = buf.find(b"\xff\xff")
            if i < 0:
                keep = 1 if buf.endswith(b"\xff") else 0
                del buf[:len(buf) - keep]
                return out
            if i:
                del buf[:i]
            # FF FF FF …: the header is the last two FFs of the run
            if len(buf) >= 3 and buf[2] == 0xFF:
                del buf[:1]
                continue
            if len(buf) < 4:
                return out
            length = buf[3]
            if length < 2 or length > MAX_LEN1:
                del buf[:1]
                continue
            total = length + 4
            if len(buf) < total:
                return out
            pkt = bytes(buf[:total])
            ok = checksum1(pkt[2:-1]) == pkt[-1]
            if not ok:
                del buf[:1]
                out.append(Packet(pkt[2], pkt[4], b"", False))
                continue
            del buf[:total]
            out.append(Packet(pkt[2], pkt[4], pkt[5:-1], True))
