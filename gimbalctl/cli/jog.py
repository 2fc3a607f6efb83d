"""``gimbalctl jog``: drive the gimbal from the keyboard, live, in a terminal.

Keys (shown on screen): ← → pan (yaw about the base's vertical axis), ↑ ↓ tilt (about the
camera's y axis; ↑ looks up), ``[`` ``]`` roll (about the camera's optical axis), ``+`` ``-``
speed up / down, space stop, ``h`` home, ``q`` quit. Each key press is a rate command of the
live rate mode with a dead-man timeout (``--key-timeout``, default 0.5 s: a terminal repeats a
held key only after about half a second, so 0.2 s would stutter): when the keys stop, the gimbal
brakes to rest, jerk-limited. The live joint angles are redrawn ten times a second on one line.

The terminal is put in cbreak mode (keys arrive one by one, Ctrl-C still interrupts) and
restored on every exit. Ctrl-C / SIGTERM brake, hold and release the port (exit 130 / 143).

Owns :func:`add_parser`, :func:`cmd_jog`, :data:`KEYS` and :func:`split_keys`. Imports the
public API and the error tree only (numpy-free at import time: the parser imports it).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from typing import Any

import gimbalctl
from gimbalctl.cli.record import add_record_option, recording
from gimbalctl.errors import UsageError

__all__ = ["KEYS", "add_parser", "cmd_jog", "split_keys"]

#: Key (bytes as the terminal sends them) -> (label, unit rate (wx, wy, wz), frame).
KEYS: dict[bytes, tuple[str, tuple[float, float, float], str]] = {
    b"\x1b[D": ("pan left", (0.0, 0.0, 1.0), "base"),
    b"\x1b[C": ("pan right", (0.0, 0.0, -1.0), "base"),
    b"\x1b[A": ("tilt up", (0.0, -1.0, 0.0), "camera"),
    b"\x1b[B": ("tilt down", (0.0, 1.0, 0.0), "camera"),
    b"[": ("roll -", (-1.0, 0.0, 0.0), "camera"),
    b"]": ("roll +", (1.0, 0.0, 0.0), "camera"),
}
_APP_MODE = {b"\x1bOA": b"\x1b[A", b"\x1bOB": b"\x1b[B", b"\x1bOC": b"\x1b[C", b"\x1bOD": b"\x1b[D"}
HELP = (
    "jog: ← → pan, ↑ ↓ tilt, [ ] roll, + - speed, space stop, h home, q quit "
    "(keys stop -> the gimbal brakes)"
)
_SPEED_STEP = 1.5
_DRAW_S = 0.1


def add_parser(sub: Any) -> None:
    """Add ``jog`` to the subcommands ``sub`` (an argparse sub-parsers object)."""
    jog = sub.add_parser("jog", help="drive the gimbal from the keyboard (arrows, [ ], + -, q)")
    add_record_option(jog)
    jog.add_argument(
        "--speed", type=float, default=30.0, metavar="DEG_S", help="start speed (deg/s)"
    )
    jog.add_argument(
        "--key-timeout",
        type=float,
        default=0.5,
        metavar="S",
        help="dead-man: brake this long after the last key (s, default 0.5)",
    )


def split_keys(buffer: bytes) -> tuple[list[bytes], bytes]:
    """The whole keys at the start of ``buffer`` (an escape sequence is one key) and the rest
    (an unfinished escape sequence)."""
    keys: list[bytes] = []
    i = 0
    while i < len(buffer):
        if buffer[i : i + 1] == b"\x1b":
            if len(buffer) - i < 3:
                break
            key = buffer[i : i + 3]
            keys.append(_APP_MODE.get(key, key))
            i += 3
        else:
            keys.append(buffer[i : i + 1])
            i += 1
    return keys, buffer[i:]


def _line(live: gimbalctl.LiveControl, names: tuple[str, ...], speed: float) -> str:
    state = live.state()
    joints = "  ".join(
        f"{n} {math.degrees(a):+8.2f}°" for n, a in zip(names, state.joints, strict=True)
    )
    limits = [n for n, hit in zip(names, state.at_limit, strict=True) if hit]
    end = f"  at limit: {', '.join(limits)}" if limits else ""
    motion = "moving" if state.moving else "rest"
    return f"{joints}  speed {speed:5.1f}°/s  {state.mode:8s} {motion:6s}{end}"


def _checked(args: argparse.Namespace) -> None:
    for flag, value in (("--speed", args.speed), ("--key-timeout", args.key_timeout)):
        if not (value > 0 and math.isfinite(value)):
            raise UsageError(f"{flag} {value!r}: expected a positive number")
    if not sys.stdin.isatty():
        raise UsageError("jog: needs a terminal on stdin (use `gimbalctl track` from a program)")


def cmd_jog(args: argparse.Namespace) -> int:
    """Keyboard rate control in a terminal (see the module docstring); 0 on ``q``."""
    import termios
    import tty

    _checked(args)
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    out = sys.stdout
    from gimbalctl.cli.session import open_gimbal  # the API, only when it runs

    with open_gimbal(args, torque_on=True, live=True) as gimbal:
        names = gimbal.servo_map.names
        top = math.degrees(float(max(gimbal.geometry.max_speeds)))
        speed = min(args.speed, top)
        with recording(args, gimbal), gimbal.live() as live:
            tty.setcbreak(fd)
            try:
                print(HELP, file=out, flush=True)
                pending, next_draw = b"", 0.0
                while True:
                    if select.select([fd], [], [], _DRAW_S / 2)[0]:
                        chunk = os.read(fd, 64)
                        if not chunk:
                            break
                        keys, pending = split_keys(pending + chunk)
                        quit_now, speed = _handle(live, gimbal, keys, speed, top, args)
                        if quit_now:
                            break
                    if time.monotonic() >= next_draw:
                        out.write("\r\x1b[K" + _line(live, names, speed))
                        out.flush()
                        next_draw = time.monotonic() + _DRAW_S
                live.stop()
                live.wait(5.0)
            finally:
                termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        print("\njog: holding " + _line(live, names, speed), file=out, flush=True)
    return 0


def _handle(
    live: gimbalctl.LiveControl,
    gimbal: gimbalctl.Gimbal,
    keys: list[bytes],
    speed: float,
    top: float,
    args: argparse.Namespace,
) -> tuple[bool, float]:
    """Act on ``keys`` at ``speed`` (deg/s, at most ``top``); (quit?, the new speed)."""
    for key in keys:
        if key == b"q":
            return True, speed
        if key in KEYS:
            _, unit, frame = KEYS[key]
            rate = tuple(u * speed for u in unit)
            live.set_rate(rate, frame=frame, degrees=True, timeout_s=args.key_timeout)
        elif key in (b"+", b"="):
            speed = min(speed * _SPEED_STEP, top)
        elif key in (b"-", b"_"):
            speed = max(speed / _SPEED_STEP, 1.0)
        elif key == b" ":
            live.stop()
        elif key == b"h":
            live.set_target(gimbal.home_orientation)
    return False, speed
