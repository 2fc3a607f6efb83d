"""Protocol 2.0 instruction dispatch: a received packet to the servos it addresses, unicast or
broadcast, and the status packets they send back (Sync/Bulk transfers go to
:mod:`simulator.group`).

Owns: :class:`Protocol2Dispatch`, a part of :class:`simulator.bus.SimulatedBus` (a mixin; the
bus holds the state and picks ``_handle2`` once, for a Protocol 2.0 bus). The seen Sync Write
of Goal Position and the seen (Fast) Sync Read go from :meth:`Protocol2Dispatch._handle2`
straight to their loops: the controller's every cycle (simulator/README.md, Speed). Must not
import the bus (it imports this); the servo only for typing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simulator.instructions import (
    ACTION,
    BACKUP,
    BROADCAST,
    BULK_READ,
    BULK_WRITE,
    CLEAR,
    FACTORY_RESET,
    FAST_BULK_READ,
    FAST_SYNC_READ,
    PING,
    READ,
    REBOOT,
    REG_WRITE,
    STATUS,
    SYNC_READ,
    SYNC_WRITE,
    WRITE,
    answers_to,
)
from simulator.registers import CRC, INSTRUCTION, LENGTH, OK, RANGE, RESULT_FAIL

if TYPE_CHECKING:
    from simulator import framing
    from simulator.servo import EmulatedServo

__all__ = ["Protocol2Dispatch"]

_GOAL_HEAD = b"\x74\x00\x04\x00"  # Sync Write params: Goal Position (116), 4 bytes
_POSITION_HEAD = b"\x84\x00\x04\x00"  # Sync Read params: Present Position (132), 4 bytes
_CLEAR_KEY = b"\x01\x44\x58\x4c\x22"
_BACKUP_KEY = b"\x43\x54\x52\x4c"


if TYPE_CHECKING:
    from simulator.bus_state import BusState
else:
    BusState = object  # typing only: the bus's shared state and the other parts' methods


class Protocol2Dispatch(BusState):
    """Protocol 2.0 packets of :class:`simulator.bus.SimulatedBus`."""

    def _handle2(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        sid, inst, params, ok = pkt
        if inst == STATUS:
            return []
        if not ok:
            servo = self._target(sid)
            if servo is None:
                return []
            servo.sync(t)
            if answers_to(servo, inst) and self._may_reply(servo):
                return [(servo, self._status(servo, CRC))]
            return []
        if sid == BROADCAST:
            if inst == SYNC_WRITE:  # the controller's every cycle: straight there
                if params[:4] == _GOAL_HEAD and len(params) % 5 == 4 and len(params) > 4:
                    self._sync_write_goals(params, t)
                else:
                    self._sync_write(params, t, True)
                return []
            if inst in (SYNC_READ, FAST_SYNC_READ):  # and the same read every cycle
                reads = self._read_lists.get(params)
                if reads is not None:
                    if inst == SYNC_READ:
                        return self._reads(reads, t)
                    if params[:4] == _POSITION_HEAD:
                        return self._fast_positions(params, t)
                    return self._fast_reads(reads, t, True)
            return self._broadcast2(inst, params, t)
        servo = self._target(sid)
        if servo is None:
            return []
        err, out = self._unicast(servo, sid, inst, params, t, self._unicast2)
        if inst == REBOOT and err == OK:
            servo.reboot()
            self._version += 1
        elif inst == FACTORY_RESET and err == OK:
            servo.factory_reset(params[0] if params else 0xFF)
            self._version += 1
        return out

    def _unicast2(self, servo: EmulatedServo, inst: int, params: bytes,
                  t: float) -> tuple[int | None, bytes | bytearray]:
        """Execute a unicast instruction -> (error number or None for no reply, params)."""
        n = len(params)
        if inst == PING:
            return OK, servo.mem[0:2] + servo.mem[6:7]
        if inst == READ:
            if n != 4:
                return LENGTH, b""
            addr = params[0] | (params[1] << 8)
            err, data = servo.bus_read(addr, params[2] | (params[3] << 8))
            return err, data
        if inst == WRITE:
            if n < 3:
                return LENGTH, b""
            return self._write(servo, params[0] | (params[1] << 8), params[2:]), b""
        if inst == REG_WRITE:
            if n < 3:
                return LENGTH, b""
            return servo.reg_write(params[0] | (params[1] << 8), params[2:]), b""
        if inst == ACTION:
            reg = servo.registered
            err = servo.action()
            if err == OK and reg is not None:
                self._after_write(servo, reg[0])
            return err, b""
        if inst == REBOOT:
            return OK, b""  # executed by the caller after the status is built
        if inst == FACTORY_RESET:
            option = params[0] if params else 0xFF
            if option not in (0x01, 0x02, 0xFF):
                return RANGE, b""
            if servo.mem[64]:
                return RESULT_FAIL, b""
            return OK, b""
        if inst == CLEAR:
            if params != _CLEAR_KEY:
                return RANGE if n == 5 else LENGTH, b""
            return servo.clear_multiturn(), b""
        if inst == BACKUP:
            if n != 5 or params[1:] != _BACKUP_KEY or params[0] not in (1, 2):
                return RANGE if n == 5 else LENGTH, b""
            return servo.backup(restore=params[0] == 2), b""
        if inst in (SYNC_READ, SYNC_WRITE, FAST_SYNC_READ, BULK_READ, BULK_WRITE,
                    FAST_BULK_READ):
            return None, b""  # broadcast-only instructions: ignored when unicast
        return INSTRUCTION, b""

    def _broadcast2(self, inst: int, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        if inst == SYNC_WRITE:
            self._sync_write(params, t, True)
            return []
        if inst in (SYNC_READ, FAST_SYNC_READ):
            reads = self._read_lists.get(params)
            if reads is None:
                if len(params) < 5:
                    return []
                addr = params[0] | (params[1] << 8)
                length = params[2] | (params[3] << 8)
                reads = [(i, addr, length) for i in params[4:]]
                if len(self._read_lists) > 256:
                    self._read_lists.clear()
                self._read_lists[params] = reads
            if inst == SYNC_READ:
                return self._reads(reads, t)
            return self._fast_reads(reads, t, True)
        if inst in (BULK_READ, FAST_BULK_READ):
            if len(params) % 5 or not params:
                return []
            reads = [(params[k], params[k + 1] | (params[k + 2] << 8),
                      params[k + 3] | (params[k + 4] << 8)) for k in range(0, len(params), 5)]
            if len({r[0] for r in reads}) != len(reads):
                return []  # each ID may appear once
            if inst == BULK_READ:
                return self._reads(reads, t)
            return self._fast_reads(reads, t)
        if inst == BULK_WRITE:
            self._bulk_write(params, t)
            return []
        servos = self._all()
        if inst == PING:
            out = []
            for s in servos:
                s.sync(t)
                s.heard(t)
                if self._may_reply(s):
                    out.append((s, self._status(s, OK, s.mem[0:2] + s.mem[6:7])))
            return out
        if inst == FACTORY_RESET and params[:1] == b"\xff":
            return []  # broadcast factory reset of everything is ignored (FW 42+)
        for s in servos:
            s.sync(t)
            s.heard(t)
            err, _ = self._unicast2(s, inst, params, t)
            if err == OK and inst == REBOOT:
                s.reboot()
                self._version += 1
            elif err == OK and inst == FACTORY_RESET:
                s.factory_reset(params[0] if params else 0xFF)
                self._version += 1
        return []
