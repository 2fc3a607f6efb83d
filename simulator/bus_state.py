"""Typing only: what the parts of :class:`simulator.bus.SimulatedBus` may assume of ``self``.

:class:`BusState` declares, once, the bus's state that the parts use (with its type) and the
methods one part calls on another. :mod:`simulator.dispatch2`, :mod:`simulator.dispatch1` and
:mod:`simulator.group` derive from it for the type checker only (``if TYPE_CHECKING``); at run
time they derive from ``object`` as before, so the bus's method resolution order and speed are
unchanged. Nothing imports this module at run time.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from simulator.faults import Faults
    from simulator.recorder import Recorder
    from simulator.servo import EmulatedServo

__all__ = ["BusState"]

_Replies = list[tuple["EmulatedServo", bytes]]  # status packets and the servo sending each
_Reads = list[tuple[int, int, int]]  # (ID, address, length) per servo of a Sync/Bulk Read


class BusState:
    """The bus as its parts see it: the state they share and the cross-part calls."""

    protocol: float  # 1.0 or 2.0
    fast_read_missing: str  # "truncate" or "silent"
    faults: Faults
    recorder: Recorder
    _hearing: dict[int, EmulatedServo]  # ID -> the servo that hears the bus's baud rate
    _version: int  # bumped when who hears what may have changed
    _read_lists: dict[bytes, _Reads]  # Sync Read params -> their reads
    _fast_heads: dict[tuple[int, int], tuple[bytes, int]]  # header, its CRC
    _position_heads: dict[int, tuple[bytes, int]]  # header, CRC six bytes on

    # ------------------------------------------------------------------ SimulatedBus
    @abstractmethod
    def _target(self, servo_id: int) -> EmulatedServo | None: ...
    @abstractmethod
    def _all(self) -> list[EmulatedServo]: ...
    @abstractmethod
    def _may_reply(self, servo: EmulatedServo) -> bool: ...
    @abstractmethod
    def _status(self, servo: EmulatedServo, err: int, params: bytes | bytearray = b"",
                reply_id: int | None = None) -> bytes: ...
    @abstractmethod
    def _goal_written(self, servo: EmulatedServo, value: int) -> None: ...
    @abstractmethod
    def _after_write(self, servo: EmulatedServo, addr: int) -> None: ...
    @abstractmethod
    def _write(self, servo: EmulatedServo, addr: int, data: bytes) -> int: ...
    @abstractmethod
    def _unicast(self, servo: EmulatedServo, sid: int, inst: int, params: bytes, t: float,
                 handler: Callable[[EmulatedServo, int, bytes, float],
                                   tuple[int | None, bytes | bytearray]],
                 ) -> tuple[int | None, _Replies]: ...

    # ------------------------------------------------------------------ GroupTransfers
    @abstractmethod
    def _sync_write(self, params: bytes, t: float, two: bool) -> None: ...
    @abstractmethod
    def _sync_write_goals(self, params: bytes, t: float) -> None: ...
    @abstractmethod
    def _bulk_write(self, params: bytes, t: float) -> None: ...
    @abstractmethod
    def _reads(self, reads: _Reads, t: float) -> _Replies: ...
    @abstractmethod
    def _fast_reads(self, reads: _Reads, t: float, same_length: bool = False) -> _Replies: ...
    @abstractmethod
    def _fast_positions(self, params: bytes, t: float) -> _Replies: ...
