"""Packet check values, written from the e-Manual.

Protocol 2.0: CRC-16 with polynomial 0x8005 (x^16 + x^15 + x^2 + 1), initial value 0, MSB first,
no reflection, no final XOR (CRC-16/UMTS; check value of b"123456789" is 0xFEE8).
Protocol 1.0: checksum = ~(ID + LEN + INST/ERR + params) & 0xFF.

Speed: the CRC is linear, so two bytes can be folded at once through a 65536-entry table
(``T16[r ^ (b1 << 8 | b2)]``), built on first use (~30 ms); it halves the Python loop, but it is
big (~2.5 MB with its ints) and its lookups miss the CPU caches when other code (the SDK's) runs
in between, so packets shorter than ``_LONG`` bytes use the 256-entry table. Linearity
also lets a short message of fixed length be checked without a loop: the CRC from register r of
bytes b0..b(n-1) is ``Z_n(r) ^ P_(n-1)[b0] ^ … ^ P_0[b(n-1)]``, where ``P_k[b]`` is the CRC of b
followed by k zero bytes and ``Z_n`` runs n zero bytes through the register
(:func:`position_tables`, :func:`zero_run`, :func:`register_tables`).

Owns: the CRC-16 and checksum functions and their tables. Imports nothing of the simulator.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["CRC_TABLE", "checksum1", "crc16", "crc16_bytewise", "position_tables",
           "register_tables", "zero_run"]


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


# The e-Manual's byte-at-a-time table: CRC_TABLE[i] is i << 8 run through 8 steps of 0x8005.
# Public so that hot loops elsewhere run a short CRC inline, one byte b at a time:
#     crc = ((crc << 8) & 0xFFFF) ^ CRC_TABLE[(crc >> 8) ^ b]
CRC_TABLE = _make_table()
_WORDS: list[int] = []  # T16 indexed and valued in native (little-endian) byte order
_LITTLE = sys.byteorder == "little"
_LONG = 64  # from this length on, crc16 folds two bytes at a time


def _swap(x: int) -> int:
    return ((x & 0xFF) << 8) | (x >> 8)


def _build_words() -> list[int]:
    t = CRC_TABLE
    out = []
    for i in range(65536):
        x = _swap(i)
        x = ((x << 8) & 0xFFFF) ^ t[x >> 8]
        x = ((x << 8) & 0xFFFF) ^ t[x >> 8]
        out.append(_swap(x))
    return out


def crc16_bytewise(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 (0x8005) of ``data`` one byte at a time (the e-Manual's table algorithm)."""
    table = CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 (0x8005) of ``data``, continuing from ``crc`` (0 to start)."""
    n = len(data)
    if n < _LONG or not _LITTLE:
        if n < 4:
            table = CRC_TABLE
            for b in data:
                crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
            return crc
        # two bytes at a time through two 256-entry tables (see _FOLD_HI)
        words = _BE_WORDS.get(n >> 1)
        if words is None:
            words = _BE_WORDS[n >> 1] = struct.Struct(f">{n >> 1}H").unpack_from
        hi, lo = _FOLD_HI, _FOLD_LO
        for w in words(data):
            x = crc ^ w
            crc = hi[x >> 8] ^ lo[x & 0xFF]
        if n & 1:
            crc = ((crc << 8) & 0xFFFF) ^ CRC_TABLE[(crc >> 8) ^ data[-1]]
        return crc
    t16 = _WORDS or _fill_words()
    r = _swap(crc)
    for w in memoryview(data)[:n & ~1].cast("H"):
        r = t16[r ^ w]
    crc = _swap(r)
    if n & 1:
        crc = ((crc << 8) & 0xFFFF) ^ CRC_TABLE[(crc >> 8) ^ data[-1]]
    return crc


def _fill_words() -> list[int]:
    _WORDS.extend(_build_words())
    return _WORDS


def checksum1(data: bytes | bytearray | memoryview) -> int:
    """Protocol 1.0 checksum of ``data`` (the bytes from ID to the last parameter)."""
    return ~sum(data) & 0xFF


def zero_run(crc: int, k: int) -> int:
    """The register after ``k`` zero bytes, from ``crc``."""
    table = CRC_TABLE
    for _ in range(k):
        crc = ((crc << 8) & 0xFFFF) ^ table[crc >> 8]
    return crc


def position_tables(n: int) -> tuple[tuple[int, ...], ...]:
    """``P_0 … P_(n-1)``: ``P_k[b]`` is the CRC (from 0) of byte b followed by k zero bytes."""
    return tuple(tuple(zero_run(CRC_TABLE[b], k) for b in range(256)) for k in range(n))


def register_tables(update: Callable[[int], int]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(hi, lo) tables of a map ``update`` that is linear over GF(2) on the 16-bit register
    (a run of zero bytes; the register's own bytes fed back in): ``update(r) ==
    hi[r >> 8] ^ lo[r & 0xFF]``."""
    return (tuple(update(h << 8) for h in range(256)), tuple(update(lo) for lo in range(256)))


# Two bytes b1 b2 fed to register r leave zero_run(r ^ (b1 << 8 | b2), 2), a map linear in its
# 16-bit argument x, so it splits into a table for x's high byte and one for its low byte.
_FOLD_HI = tuple(zero_run(h << 8, 2) for h in range(256))
_FOLD_LO = tuple(zero_run(lo, 2) for lo in range(256))
_BE_WORDS: dict[int, Callable[[Any], tuple[int, ...]]] = {}  # word count -> ">nH" unpack_from
