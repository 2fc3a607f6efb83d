"""The numbers every part of an emulated servo shares: status error numbers, alarm bits, baud-rate
codes and sign conversion (written from the e-Manual's control tables).

Owns: these constants and the two integer conversions. Imports nothing; every other servo module
and the bus import from here, never the reverse. Struct layouts of registers stay in the modules
that unpack them (an imported Struct is slower to call on Python 3.11).
"""

from __future__ import annotations

__all__ = [
    "ACCESS",
    "AX_SPEED_UNIT",
    "CRC",
    "INSTRUCTION",
    "LENGTH",
    "LIMIT",
    "OK",
    "ONE_TURN",
    "POSITION_MODES",
    "RANGE",
    "RESULT_FAIL",
    "X_BAUDS",
    "to_signed",
    "to_unsigned",
]

# Protocol 2.0 status error numbers (the Protocol 1.0 layer maps them onto its bitmask)
OK, RESULT_FAIL, INSTRUCTION, CRC, RANGE, LENGTH, LIMIT, ACCESS = 0, 1, 2, 3, 4, 5, 6, 7

# Shutdown / Hardware Error Status bits (X series)
HW_VOLTAGE, HW_OVERHEAT, HW_ENCODER, HW_SHOCK, HW_OVERLOAD = 0x01, 0x04, 0x08, 0x10, 0x20
# Protocol 1.0 alarm bits (AX-12A Shutdown / Alarm LED / status ERR)
AX_VOLTAGE, AX_ANGLE, AX_OVERHEAT, AX_RANGE, AX_CHECKSUM, AX_OVERLOAD, AX_INSTRUCTION = (
    0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40)

# X series Baud Rate register value -> bps
X_BAUDS = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
           6: 4_000_000, 7: 4_500_000}

POSITION_MODES = (3, 4, 5)  # Operating Mode: position, extended position, current-based position
ONE_TURN = 4096  # X series ticks per revolution
AX_SPEED_UNIT = 0.111 * 1228.8 / 60000.0  # ticks/ms per Moving Speed unit (0.111 rev/min)



def to_unsigned(value: int, size: int) -> int:
    """``value`` as the raw ``size``-byte register contents (two's complement)."""
    return value & ((1 << (8 * size)) - 1)


def to_signed(raw: int, size: int) -> int:
    """The raw ``size``-byte register contents ``raw`` read as a signed number."""
    bits = 8 * size
    return raw - (1 << bits) if raw >> (bits - 1) else raw
