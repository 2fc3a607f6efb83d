"""Instruction codes of both protocols (e-Manual) and who answers which: Status Return Level.

Owns: the codes, the broadcast ID, the firmware that knows Fast Sync/Bulk Read, and
:func:`replies`. Must not import the bus or its dispatch (they import from here); the servo
only for typing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from simulator.servo import EmulatedServo

__all__ = [
    "ACTION",
    "BACKUP",
    "BROADCAST",
    "BULK_READ",
    "BULK_WRITE",
    "CLEAR",
    "FACTORY_RESET",
    "FAST_BULK_READ",
    "FAST_MIN_FW",
    "FAST_SYNC_READ",
    "PING",
    "READ",
    "REBOOT",
    "REG_WRITE",
    "STATUS",
    "SYNC_READ",
    "SYNC_WRITE",
    "WRITE",
    "answers_to",
]

BROADCAST = 0xFE
# Protocol 2.0 instructions
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR, BACKUP = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x20)
STATUS = 0x55
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A
FAST_MIN_FW = 45  # X430/540 firmware that knows Fast Sync/Bulk Read (e-Manual)
READ_KIND = frozenset({READ, SYNC_READ, FAST_SYNC_READ, BULK_READ, FAST_BULK_READ})


def answers_to(servo: EmulatedServo, inst: int) -> bool:
    """Whether ``servo`` answers instruction ``inst`` at its Status Return Level: 0 = Ping only,
    1 = Ping and reads, 2 = everything."""
    if inst == PING:
        return True
    level = servo.status_return_level
    return level >= 2 or (level == 1 and inst in READ_KIND)
