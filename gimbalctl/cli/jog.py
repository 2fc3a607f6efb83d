"""``gimbalctl jog``: drive the gimbal from the keyboard, live, in a terminal.

Keys (shown on screen): ← → pan (yaw about the base's vertical axis), ↑ ↓ tilt (about the
camera's y axis; ↑ looks up), ``[`` ``]`` roll (about the camera's optical axis), ``+`` ``-``
speed up / down, space stop, ``h`` home, ``q`` quit. With Shift (Shift+arrows, ``{`` ``}``)
a key is a fine step instead: the joint turns by :data:`FINE_STEP_DEG` (1°) and stops there
(yaw for pan, pitch for tilt, roll for roll; a step past a joint's range is refused with the
terminal's bell). Each key press is a rate command of the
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
import shutil
import sys
import time
from typing import Any

import gimbalctl
from gimbalctl.cli.record import add_record_option, recording
from gimbalctl.cli.track import was_moving
from gimbalctl.errors import UsageError

__all__ = ["FINE_KEYS", "FINE_STEP_DEG", "KEYS", "KEYS_HELP", "add_parser", "cmd_jog", "split_keys"]

#: Key (bytes as the terminal sends them) -> (label, unit rate (wx, wy, wz), frame).
KEYS: dict[bytes, tuple[str, tuple[float, float, float], str]] = {
    b"\x1b[D": ("pan left", (0.0, 0.0, 1.0), "base"),
    b"\x1b[C": ("pan right", (0.0, 0.0, -1.0), "base"),
    b"\x1b[A": ("tilt up", (0.0, -1.0, 0.0), "camera"),
    b"\x1b[B": ("tilt down", (0.0, 1.0, 0.0), "camera"),
    b"[": ("roll -", (-1.0, 0.0, 0.0), "camera"),
    b"]": ("roll +", (1.0, 0.0, 0.0), "camera"),
}
#: Fine-step key -> (label, joint index, sign): Shift+arrows (xterm's CSI 1;2 sequences), { }.
FINE_KEYS: dict[bytes, tuple[str, int, float]] = {
    b"\x1b[1;2D": ("pan left 1°", 0, 1.0),
    b"\x1b[1;2C": ("pan right 1°", 0, -1.0),
    b"\x1b[1;2A": ("tilt up 1°", 1, -1.0),
    b"\x1b[1;2B": ("tilt down 1°", 1, 1.0),
    b"{": ("roll - 1°", 2, -1.0),
    b"}": ("roll + 1°", 2, 1.0),
}
FINE_STEP_DEG = 1.0
KEYS_HELP = """\
keys:
  ← →  pan (yaw about the base's vertical)     ↑ ↓  tilt (↑ looks up)
  [ ]  roll (about the optical axis)           + -  speed up / down
  Shift+arrows, { }  fine step: 1° and stop    space stop, h home, q quit
a key is a rate for --key-timeout s: when the keys stop, the gimbal brakes to rest"""
_APP_MODE = {b"\x1bOA": b"\x1b[A", b"\x1bOB": b"\x1b[B", b"\x1bOC": b"\x1b[C", b"\x1bOD": b"\x1b[D"}
HELP = (  # two lines of at most 72 columns: no wrap mid-word in an 80-column terminal
    "jog: ← → pan, ↑ ↓ tilt, [ ] roll, Shift: 1° steps, + - speed, space stop,\r\n"
    "     h home, q quit (when the keys stop, the gimbal brakes)"
)
_SPEED_STEP = 1.5
_DRAW_S = 0.1


def add_parser(sub: Any) -> None:
    """Add ``jog`` to the subcommands ``sub`` (an argparse sub-parsers object)."""
    jog = sub.add_parser(
        "jog",
        help="drive the gimbal from the keyboard (arrows, [ ], + -, q)",
        description="Drive the gimbal from the keyboard, live, in a terminal.",
        epilog=KEYS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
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
            end = i + 2
            if buffer[i + 1 : i + 2] == b"[":  # CSI: parameters 0x30-0x3f, a final 0x40-0x7e
                while end < len(buffer) and 0x30 <= buffer[end] <= 0x3F and end - i < 16:
                    end += 1
                if end >= len(buffer):
                    break
            key = buffer[i : end + 1]
            keys.append(_APP_MODE.get(key, key))
            i = end + 1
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
    if args.json:
        raise UsageError(
            "jog is interactive (keys in, a redrawn line out): --json does not apply; "
            "`gimbalctl --json track` takes JSON lines and prints a JSON summary"
        )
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
                fine: list[float] | None = None  # the joint target of the last fine step
                while True:
                    if select.select([fd], [], [], _DRAW_S / 2)[0]:
                        chunk = os.read(fd, 64)
                        if not chunk:
                            break
                        keys, pending = split_keys(pending + chunk)
                        fine = _fine(live, keys, fine, out)
                        quit_now, speed = _handle(live, gimbal, keys, speed, top, args)
                        if quit_now:
                            break
                    if time.monotonic() >= next_draw:
                        width = shutil.get_terminal_size().columns - 1  # never wrap
                        out.write("\r\x1b[K" + _line(live, names, speed)[:width])
                        out.flush()
                        next_draw = time.monotonic() + _DRAW_S
                live.stop()
                live.wait(5.0)
            except KeyboardInterrupt as exc:  # the dispatcher says whether it was moving
                exc.was_moving = was_moving(live)  # type: ignore[attr-defined]
                raise
            finally:
                termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        print("\njog: holding " + _line(live, names, speed), file=out, flush=True)
    return 0


def _fine(
    live: gimbalctl.LiveControl, keys: list[bytes], fine: list[float] | None, out: Any
) -> list[float] | None:
    """Act on the fine-step keys among ``keys``: each turns one joint by
    :data:`FINE_STEP_DEG` from the last fine target (while live control still follows it) or
    from the present joints; returns the new fine target. A step past a range rings the bell."""
    for key in keys:
        if key not in FINE_KEYS:
            if key in KEYS or key in (b" ", b"h"):
                fine = None  # a rate, a stop or home: the next step starts from where it is
            continue
        _, joint, sign = FINE_KEYS[key]
        state = live.state()
        base = (
            list(fine)
            if fine is not None and state.mode == "target"
            else [float(a) for a in state.joints]
        )
        base[joint] += sign * math.radians(FINE_STEP_DEG)
        try:
            live.set_joint_target(base)
        except gimbalctl.GimbalError:
            out.write("\a")  # past the joint's range: refused, nothing moves
            continue
        fine = base
    return fine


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
