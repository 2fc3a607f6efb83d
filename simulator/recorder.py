"""A recorder of every instruction packet the bus received and every goal position written.

Owns: :class:`Recorder`, :class:`InstructionRecord`, :class:`GoalRecord`. Imports nothing of the
simulator.
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

__all__ = ["GoalRecord", "InstructionRecord", "Recorder"]


class InstructionRecord(NamedTuple):
    """One instruction packet: time (s), ID (0xFE broadcast), instruction code, params, CRC ok."""

    t: float
    servo_id: int
    instruction: int
    params: bytes
    ok: bool


class GoalRecord(NamedTuple):
    """One accepted Goal Position write: time (s), servo ID, goal (ticks), instruction code."""

    t: float
    servo_id: int
    position: int
    instruction: int


class Recorder:
    """Keeps the last ``maxlen`` instructions and goal positions (bounded, for long runs).

    Parameters
    ----------
    maxlen : int
        Entries kept per list (the oldest are dropped first).
    """

    def __init__(self, maxlen: int = 200_000) -> None:
        self.enabled = True
        self.instructions: deque[InstructionRecord] = deque(maxlen=maxlen)
        self.goals: deque[GoalRecord] = deque(maxlen=maxlen)

    def goals_for(self, servo_id: int) -> list[GoalRecord]:
        """The recorded goal positions of ``servo_id``, oldest first."""
        return [g for g in self.goals if g.servo_id == servo_id]

    def instructions_with(self, instruction: int) -> list[InstructionRecord]:
        """The recorded packets with instruction code ``instruction``, oldest first."""
        return [r for r in self.instructions if r.instruction == instruction]

    def clear(self) -> None:
        """Forget everything recorded so far."""
        self.instructions.clear()
        self.goals.clear()

    def __repr__(self) -> str:
        return f"Recorder({len(self.instructions)} instructions, {len(self.goals)} goals)"
