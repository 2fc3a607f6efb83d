"""Protocol 1.0 instruction dispatch (AX-12A): a received packet to the servos it addresses and
their status packets; Sync Write and Bulk Read go to :mod:`simulator.group`.

Owns: :class:`Protocol1Dispatch`, a part of :class:`simulator.bus.SimulatedBus` (a mixin; the
bus holds the state and picks ``_handle1`` once, for a Protocol 1.0 bus). Must not import the
bus (it imports this); the servo only for typing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simulator import framing
from simulator.instructions import (
    ACTION,
    BROADCAST,
    BULK_READ,
    FACTORY_RESET,
    PING,
    READ,
    REG_WRITE,
    SYNC_WRITE,
    WRITE,
    answers_to,
)
from simulator.registers import INSTRUCTION, LENGTH, OK

if TYPE_CHECKING:
    from simulator.servo import EmulatedServo

__all__ = ["Protocol1Dispatch"]


if TYPE_CHECKING:
    from simulator.bus_state import BusState
else:
    BusState = object  # typing only: the bus's shared state and the other parts' methods


class Protocol1Dispatch(BusState):
    """Protocol 1.0 packets of :class:`simulator.bus.SimulatedBus`."""

    def _handle1(self, pkt: framing.Packet, t: float) -> list[tuple[EmulatedServo, bytes]]:
        sid, inst, params = pkt.servo_id, pkt.instruction, pkt.params
        if not pkt.ok:
            servo = self._target(sid)
            if servo is None:
                return []
            servo.sync(t)
            if answers_to(servo, inst) and self._may_reply(servo):
                return [(servo, framing.status1(servo.id, 0x10 | servo.p1_alarm_bits()))]
            return []
        if sid == BROADCAST:
            if inst == SYNC_WRITE:
                self._sync_write(params, t, False)
                return []
            if inst == BULK_READ:
                return self._bulk_read1(params, t)
            for s in self._all():
                s.sync(t)
                s.heard(t)
                if self._unicast1(s, inst, params, t)[0] == OK and inst == FACTORY_RESET:
                    s.factory_reset(0xFF)
                    self._version += 1
            return []
        servo = self._target(sid)
        if servo is None:
            return []
        err, out = self._unicast(servo, sid, inst, params, t, self._unicast1)
        if inst == FACTORY_RESET and err == OK:
            servo.factory_reset(0xFF)  # after the status: it still carries the old ID
            self._version += 1
        return out

    def _unicast1(self, servo: EmulatedServo, inst: int, params: bytes,
                  t: float) -> tuple[int | None, bytes]:
        n = len(params)
        if inst == PING:
            return OK, b""
        if inst == READ:
            if n != 2:
                return LENGTH, b""
            err, data = servo.bus_read(params[0], params[1])
            return err, data
        if inst == WRITE:
            if n < 2:
                return LENGTH, b""
            return self._write(servo, params[0], params[1:]), b""
        if inst == REG_WRITE:
            if n < 2:
                return LENGTH, b""
            return servo.reg_write(params[0], params[1:]), b""
        if inst == ACTION:
            reg = servo.registered
            err = servo.action()
            if err == OK and reg is not None:
                self._after_write(servo, reg[0])
            return err, b""
        if inst == FACTORY_RESET:
            return OK, b""  # executed by the caller after the status is built
        if inst in (SYNC_WRITE, BULK_READ):
            return None, b""
        return INSTRUCTION, b""

    def _bulk_read1(self, params: bytes, t: float) -> list[tuple[EmulatedServo, bytes]]:
        if not params or params[0] != 0x00 or (len(params) - 1) % 3:
            return []
        reads, seen = [], set()
        for k in range(1, len(params), 3):
            if params[k + 1] not in seen:  # a repeated ID: only its first entry counts
                seen.add(params[k + 1])
                reads.append((params[k + 1], params[k + 2], params[k]))
        return self._reads(reads, t)
