"""COMMAND_LONG and COMMAND_INT as one thing: a command and its seven parameters.

COMMAND_LONG carries seven floats. COMMAND_INT carries param1-4 as floats, param5 and param6
as the int32 fields ``x`` and ``y`` and param7 as the float ``z``; common.xml scales x and y
(degrees·10⁷, metres·10⁴) only for commands that carry a position. None of the commands the
device accepts does (all are ``hasLocation="false"``), so x and y are read as the plain
integer values of param5 and param6 (MAVSDK sends the manager flags of
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW in ``x``), and INT32_MAX, COMMAND_INT's "unset", reads as
NaN like an unset float parameter. Every command the device accepts is accepted in both.

Owns :class:`Command`, :func:`command_of`, :func:`whole` and :data:`INT32_MAX`. Imports
nothing of gimbalctl; pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["INT32_MAX", "Command", "command_of", "whole"]

INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class Command:
    """One received command: ``command`` (MAV_CMD), ``params`` (param1..param7 as floats,
    NaN when unset), ``source`` (sender's system, component) and ``kind`` (``"COMMAND_LONG"``
    or ``"COMMAND_INT"``)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source: tuple[int, int]
    kind: str

    def param(self, index: int) -> float:
        """Parameter ``index`` (1..7), as in common.xml."""
        return self.params[index - 1]


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def command_of(msg: Any) -> Command:
    """The :class:`Command` of a decoded COMMAND_LONG or COMMAND_INT."""
    kind = msg.get_type()
    if kind == "COMMAND_INT":
        ints = [math.nan if int(v) == INT32_MAX else float(int(v)) for v in (msg.x, msg.y)]
        values = [msg.param1, msg.param2, msg.param3, msg.param4, *ints, msg.z]
    else:
        values = [getattr(msg, f"param{i}") for i in range(1, 8)]
    p = tuple(_float(v) for v in values)
    source = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
    return Command(int(msg.command), (p[0], p[1], p[2], p[3], p[4], p[5], p[6]), source, kind)


def whole(value: float, low: int, high: int) -> int | None:
    """``value`` as an int when it is a whole number in ``low..high``; None otherwise (NaN,
    infinities and fractions included)."""
    if not math.isfinite(value) or value != int(value) or not low <= value <= high:
        return None
    return int(value)
