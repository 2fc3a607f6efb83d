"""Parsed flags -> what to move to: the orientation flag's numbers, then a checked waypoint.

Owns the reading of flag values (comma-separated finite numbers) and the checks of ``move``'s
flags. Every message names the flag exactly as the user typed it (``--axis-angle``, never a
name rebuilt from the orientation kind): the name comes from
:data:`gimbalctl.cli.parser.ORIENTATION_FLAGS`. Degrees at this edge; the waypoint holds radians.

Imports the public API (``gimbalctl``), :mod:`gimbalctl.errors`, :mod:`gimbalctl.formats` and
the parser's flag table; not the commands or the dispatcher, nor the planner's insides.
"""

from __future__ import annotations

import argparse
import math

from gimbalctl import Waypoint
from gimbalctl.cli.parser import ORIENTATION_FLAGS, OrientationFlag
from gimbalctl.errors import InputError, UsageError
from gimbalctl.formats.waypoints import numbers as checked_numbers
from gimbalctl.formats.waypoints import orientation_from_spec

__all__ = ["move_waypoint", "numbers", "orientation_flag"]


def numbers(flag: str, text: str, count: int) -> list[float]:
    """``count`` comma-separated finite numbers from the value ``text`` of ``flag``: the text
    is split here, the count and finiteness are checked by the orientation input boundary
    (:func:`gimbalctl.formats.waypoints.numbers`, as for the API and the files)."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected {count} comma-separated numbers") from None
    try:
        return checked_numbers(values, count, where=f"{flag} {text!r}")
    except InputError as exc:
        raise UsageError(str(exc)) from None


def orientation_flag(args: argparse.Namespace) -> tuple[OrientationFlag, list[float]]:
    """The one orientation flag given, and its numbers (raises unless exactly one is given)."""
    given = [(option, getattr(args, option.dest)) for option in ORIENTATION_FLAGS]
    given = [(option, text) for option, text in given if text is not None]
    if len(given) != 1:
        names = ", ".join(option.flag for option in ORIENTATION_FLAGS)
        raise UsageError(f"move: give exactly one of {names}")
    option, text = given[0]
    return option, numbers(option.flag, text, option.count)


MAX_DURATION_S = 10_000.0  # a move longer than this cannot be held as one plan, s


def move_waypoint(args: argparse.Namespace) -> Waypoint:
    """The waypoint of ``move``: its orientation flag, ``--duration`` (s) or ``--speed``
    (deg/s, held as rad/s). Bad input raises UsageError or InputError naming the flag."""
    option, values = orientation_flag(args)
    ranges = (
        ("--duration", args.duration, 0.0, MAX_DURATION_S, "s"),
        ("--speed", args.speed, 0.01, 10_000.0, "deg/s"),
    )
    for flag, value, low, high, unit in ranges:
        if value is not None and not (low < value <= high or (low and value == low)):
            raise UsageError(
                f"{flag} {value!r}: expected {'more than 0' if not low else f'at least {low:g}'} "
                f"and at most {high:g} {unit}"
            )
    target = orientation_from_spec(option.kind, values, where=option.flag)
    speed = None if args.speed is None else math.radians(args.speed)
    label = f"{option.flag} {getattr(args, option.dest)}"  # as typed, for refusals
    return Waypoint(target, duration=args.duration, speed=speed, label=label)
