"""Sync Write, Bulk Write, Sync Read, Bulk Read and Fast Sync/Bulk Read: one instruction, many
servos, replies in the instruction's ID order (both protocols where the e-Manual has them).

The controller's cycle lives here: :meth:`GroupTransfers._sync_write_goals` (Sync Write of Goal
Position, unpacked in one go), :meth:`GroupTransfers._reads` (Sync Read) and
:meth:`GroupTransfers._fast_positions` (Fast Sync Read of Present Position, each segment's CRC
from byte-position tables; see :mod:`simulator.checksum`). They are tuned for speed
(simulator/README.md, Speed): measure before changing them.

Owns: :class:`GroupTransfers`, a part of :class:`simulator.bus.SimulatedBus` (a mixin; the bus
holds the state). Must not import the bus (it imports this); the servo only for typing.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

from simulator import framing
from simulator.checksum import CRC_TABLE, crc16, position_tables, register_tables, zero_run
from simulator.instructions import FAST_MIN_FW, STATUS
from simulator.registers import OK

if TYPE_CHECKING:
    from simulator.servo import EmulatedServo

__all__ = ["GroupTransfers"]

# Struct layouts are module-local, never imported: Python 3.11 compiles a method call on an
# imported name (I32.pack) without LOAD_METHOD, which costs ~80 ns per call on the hot path.
_I32 = struct.Struct("<i")  # a 4-byte signed register
_GOAL_PAIRS: dict[int, struct.Struct] = {}  # Sync Write params length -> "<4xBiBi…"
# Fast Sync Read segments of 4 data bytes (ERR ID D0-D3, then their CRC): see checksum.py
_SEG4 = struct.Struct("<BB4sH").pack
_SEG4_P = position_tables(6)
_SEG4_RUN = register_tables(lambda r: zero_run(r, 6))
_CRC_FEEDBACK = register_tables(lambda r: crc16(bytes((r & 0xFF, r >> 8)), r))
# a segment's CRC fed back, then the next segment's six bytes as zeros: what the running CRC
# does between two Present Position segments, one (hi, lo) table pair
_SEG4_NEXT = register_tables(lambda r: zero_run(crc16(bytes((r & 0xFF, r >> 8)), r), 6))


if TYPE_CHECKING:
    from simulator.bus_state import BusState
else:
    BusState = object  # typing only: the bus's shared state and the other parts' methods


class GroupTransfers(BusState):
    """Sync/Bulk instructions of :class:`simulator.bus.SimulatedBus`."""

    def _sync_write(self, params: bytes, t: float, two: bool) -> None:
        head = 4 if two else 2
        if len(params) < head + 1:
            return
        if two:
            addr, length = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
        else:
            addr, length = params[0], params[1]
        stride = length + 1
        body = params[head:]
        if length == 0 or len(body) % stride:
            return  # malformed: no servo can tell where its data is
        if two and addr == 116 and length == 4:  # Goal Position: the hot path
            self._sync_write_goals(params, t)
            return
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        for k in range(0, len(body), stride):
            sid = body[k]
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            if servo.is_x and servo.mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo.last_heard = t
            if servo.bus_write(addr, body[k + 1:k + stride]) == OK and (
                    addr < servo.model.eeprom_end):
                self._version += 1

    def _sync_write_goals(self, params: bytes, t: float) -> None:
        """Sync Write of Goal Position (4 bytes; ``params`` from the address on, well formed):
        the (ID, goal) pairs unpacked in one go."""
        pairs = _GOAL_PAIRS.get(len(params))
        if pairs is None:
            pairs = _GOAL_PAIRS[len(params)] = struct.Struct(
                "<4x" + "Bi" * (len(params) // 5))
        values = pairs.unpack(params)
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        record = self.recorder.enabled
        for sid, value in zip(values[0::2], values[1::2], strict=True):
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            if servo.is_x and servo.mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo.last_heard = t
            if servo.is_x:
                if servo.write_goal(value) == OK and record:
                    self._goal_written(servo, _I32.unpack_from(servo.mem, 116)[0])
            else:
                self._write(servo, 116, _I32.pack(value))

    def _bulk_write(self, params: bytes, t: float) -> None:
        k, n = 0, len(params)
        blocks = []
        while k < n:
            if k + 5 > n:
                return
            sid = params[k]
            addr = params[k + 1] | (params[k + 2] << 8)
            length = params[k + 3] | (params[k + 4] << 8)
            data = params[k + 5:k + 5 + length]
            if len(data) != length:
                return
            blocks.append((sid, addr, data))
            k += 5 + length
        for sid, addr, data in blocks:
            servo = self._target(sid)
            if servo is None:
                continue
            servo.sync(t)
            servo.heard(t)
            self._write(servo, addr, data)

    def _reads(self, reads: list[tuple[int, int, int]],
               t: float) -> list[tuple[EmulatedServo, bytes]]:
        """Sync/Bulk Read: one status per listed servo, in the listed order (the hot path)."""
        out = []
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        two = self.protocol == 2.0
        status2, status2_4 = framing.status2, framing.status2_4
        for sid, addr, length in reads:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                continue
            mem = servo.mem
            if servo.is_x and mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo.last_heard = t
            if mem[servo.status_level_addr] < 1 or (checks and not self._may_reply(servo)):
                continue
            if two:
                if addr == 132 and length == 4 and servo.is_x:  # Present Position, unchecked
                    data = servo.present_position_bytes()
                    out.append((servo, status2_4(sid, 0x80 if servo.hw_error else OK, data)))
                    continue
                err, data = servo.bus_read(addr, length)
                if servo.hw_error:
                    err |= 0x80
                out.append((servo, status2_4(sid, err, data) if len(data) == 4
                            else status2(sid, err, data)))
            else:
                err, data = servo.bus_read(addr, length)
                out.append((servo, self._status(servo, err, data, sid)))
        return out

    def _fast_reads(self, reads: list[tuple[int, int, int]], t: float,
                    same_length: bool = False) -> list[tuple[EmulatedServo, bytes]]:
        """Fast Sync/Bulk Read: one packet (ID 0xFE), segments ERR ID data CRC, the CRC of each
        segment cumulative over the packet so far; no byte stuffing."""
        # Sync Read: every segment has the same length, so the header can be cached
        key = (len(reads), reads[0][2]) if same_length else None
        head = self._fast_heads.get(key) if key else None
        if head is None:
            length = 1 + sum(4 + r[2] for r in reads)
            if length > framing.MAX_LEN2 or not all(r[2] for r in reads):
                return []  # a reply no servo could build (zero or oversized data)
            h = b"\xff\xff\xfd\x00\xfe" + bytes((length & 0xFF, length >> 8, STATUS))
            head = (h, crc16(h))
            if key:
                if len(self._fast_heads) > 256:
                    self._fast_heads.clear()
                self._fast_heads[key] = head
        pkt = bytearray(head[0])
        crc = head[1]
        first: EmulatedServo | None = None
        complete = True
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        table = CRC_TABLE
        p0, p1, p2, p3, p4, p5 = _SEG4_P
        (z6hi, z6lo), (fb_hi, fb_lo) = _SEG4_RUN, _CRC_FEEDBACK
        for sid, addr, n in reads:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                complete = False
                break
            mem = servo.mem
            if servo.is_x and mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo.last_heard = t
            if (mem[servo.status_level_addr] < 1 or mem[6] < FAST_MIN_FW
                    or (checks and not self._may_reply(servo))):
                complete = False
                break
            if addr == 132 and n == 4 and servo.is_x:  # Present Position, unchecked
                err, data = OK, servo.present_position_bytes()
            else:
                err, data = servo.bus_read(addr, n)
                if err:
                    data = bytes(n)
            if servo.hw_error:
                err |= 0x80
            if first is None:
                first = servo
            if n == 4:  # ERR ID and 4 bytes (Present Position): the CRC without a loop
                crc = (z6hi[crc >> 8] ^ z6lo[crc & 0xFF] ^ p5[err] ^ p4[sid] ^ p3[data[0]]
                       ^ p2[data[1]] ^ p1[data[2]] ^ p0[data[3]])
                pkt += _SEG4(err, sid, data, crc)
                crc = fb_hi[crc >> 8] ^ fb_lo[crc & 0xFF]  # the segment CRC counts too
                continue
            seg = bytes((err, sid)) + data
            if n <= 8:  # short segment: the CRC byte loop inline
                for b in seg:
                    crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
            else:
                crc = crc16(seg, crc)
            lo, hi = crc & 0xFF, crc >> 8
            pkt += seg
            pkt.append(lo)
            pkt.append(hi)
            crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ lo]  # the segment CRC counts too
            crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ hi]
        if first is None or (not complete and self.fast_read_missing == "silent"):
            return []
        return [(first, bytes(pkt))]

    def _fast_positions(self, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        """``_fast_reads`` of Present Position (4 bytes) from every ID in ``params[4:]`` (the
        controller's Fast Sync Read, every cycle): the same packet, each segment's CRC from
        byte-position tables, with the previous segment's CRC fed back through one table pair.
        Every servo of a Protocol 2.0 bus is an X series servo."""
        head = self._position_heads.get(len(params))
        if head is None:
            length = 1 + 8 * (len(params) - 4)
            if length > framing.MAX_LEN2:
                return []  # a reply no servo could build
            h = b"\xff\xff\xfd\x00\xfe" + bytes((length & 0xFF, length >> 8, STATUS))
            head = self._position_heads[len(params)] = (h, zero_run(crc16(h), 6))
        parts = [head[0]]
        run = head[1]  # the CRC register after the bytes so far and six zero bytes
        first: EmulatedServo | None = None
        complete = True
        hearing = self._hearing
        faults = self.faults
        checks = faults.active
        p0, p1, p2, p3, p4, p5 = _SEG4_P
        next_hi, next_lo = _SEG4_NEXT
        for sid in params[4:]:
            servo = hearing.get(sid)
            if servo is None or (checks and sid in faults.absent):
                complete = False
                break
            mem = servo.mem
            if mem[98]:
                servo.sync(t)  # the Bus Watchdog may trip first
            elif t > servo.t:
                servo.t = t
            servo.last_heard = t
            if (mem[servo.status_level_addr] < 1 or mem[6] < FAST_MIN_FW
                    or (checks and not self._may_reply(servo))):
                complete = False
                break
            data = servo.present_position_bytes()
            err = 0x80 if servo.hw_error else OK
            if first is None:
                first = servo
            crc = (run ^ p5[err] ^ p4[sid] ^ p3[data[0]] ^ p2[data[1]] ^ p1[data[2]]
                   ^ p0[data[3]])
            parts.append(_SEG4(err, sid, data, crc))
            run = next_hi[crc >> 8] ^ next_lo[crc & 0xFF]
        if first is None or (not complete and self.fast_read_missing == "silent"):
            return []
        return [(first, b"".join(parts))]
