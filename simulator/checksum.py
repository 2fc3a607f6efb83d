"""Packet check values, written from the e-Manual.

Protocol 2.0: CRC-16 with polynomial 0x8005 (x^16 + x^15 + x^2 + 1), initial value 0, MSB first,
no reflection, no final XOR (CRC-16/UMTS; check value of b"123456789" is 0xFEE8).
Protocol 1.0: checksum = ~(ID + LEN + INST/ERR + params) & 0xFF.
"""

from __future__ import annotations

__all__ = ["checksum1", "crc16"]


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _make_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 (0x8005) of ``data``, continuing from ``crc`` (0 to start)."""
    table = _TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def checksum1(data: bytes | bytearray | memoryview) -> int:
    """Protocol 1.0 checksum of ``data`` (the bytes from ID to the last parameter)."""
    return ~sum(data) & 0xFF
