"""The ``gimbalctl`` command line: parse, call the API, print. Degrees at this edge only.

Exit codes: 0 ok, 2 usage or config error, 3 refused plan (limits), 4 bus or servo fault,
130 interrupted by Ctrl-C, 143 terminated by SIGTERM (in both cases the servos were braked
and stopped first).

Heavy modules (the SDK, the simulator, rich, matplotlib) are imported inside the commands
that need them, so ``gimbalctl --help`` costs little more than importing numpy.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NoReturn

from gimbalctl.errors import (
    BusError,
    ConfigError,
    GimbalError,
    InputError,
    PlanError,
    ServoError,
    Terminated,
    UsageError,
)

if TYPE_CHECKING:
    from gimbalctl.clock import Clock
    from gimbalctl.gimbal import Gimbal

__all__ = ["main"]

EXIT_OK, EXIT_USAGE, EXIT_REFUSED, EXIT_FAULT = 0, 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + SIGINT, 128 + SIGTERM

# Flags whose value may start with '-' (negative degrees): "--ypr -10,5,0" is read as
# "--ypr=-10,5,0" instead of argparse taking "-10,5,0" for an option.
_VALUE_FLAGS = ("--ypr", "--quat", "--quat-wxyz", "--axis-angle", "--look-at")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def _floats(flag: str, text: str, count: int) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected {count} comma-separated numbers") from None
    if len(values) != count:
        raise UsageError(f"{flag} {text!r}: expected {count} numbers, got {len(values)}")
    if any(v != v or v in (float("inf"), float("-inf")) for v in values):
        raise UsageError(f"{flag} {text!r}: numbers must be finite")
    return values


def _target_from_args(args: argparse.Namespace) -> tuple[str, list[float]]:
    """The one orientation the user gave, as (kind, numbers); kinds as in waypoint files."""
    given = [
        (flag, kind, value, count)
        for flag, kind, value, count in (
            ("--ypr", "ypr_deg", args.ypr, 3),
            ("--quat", "quat", args.quat, 4),
            ("--quat-wxyz", "quat_wxyz", args.quat_wxyz, 4),
            ("--axis-angle", "axis_angle_deg", args.axis_angle, 4),
            ("--look-at", "look_at", args.look_at, 3),
        )
        if value is not None
    ]
    if len(given) != 1:
        raise UsageError(
            "move: give exactly one of --ypr, --quat, --quat-wxyz, --axis-angle, --look-at"
        )
    flag, kind, value, count = given[0]
    return kind, _floats(flag, value, count)


def _build_parser() -> _Parser:
    parser = _Parser(
        prog="gimbalctl",
        description="Move a Dynamixel camera gimbal (or its built-in simulator).",
        epilog="exit codes: 0 ok, 2 usage/config error, 3 plan refused (limits), "
        "4 bus or servo fault, 130 Ctrl-C, 143 SIGTERM (servos stopped first)",
    )
    parser.add_argument("--config", help="gimbal TOML file (default: the built-in simulator)")
    parser.add_argument("--port", help="override the port: /dev/ttyUSB0, socket://127.0.0.1:P, sim")
    parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sub.add_parser("scan", help="list the servos on the bus (ID, model, firmware)")
    sub.add_parser("status", help="joint angles, camera orientation, servo health")
    move = sub.add_parser("move", help="move the camera to one orientation")
    move.add_argument("--ypr", metavar="Y,P,R", help="yaw, pitch, roll in degrees")
    move.add_argument("--quat", metavar="X,Y,Z,W", help="quaternion, scalar last")
    move.add_argument("--quat-wxyz", metavar="W,X,Y,Z", help="quaternion, scalar first")
    move.add_argument("--axis-angle", metavar="AX,AY,AZ,DEG", help="axis and angle in degrees")
    move.add_argument("--look-at", metavar="X,Y,Z", help="point the camera at this point (m)")
    timing = move.add_mutually_exclusive_group()
    timing.add_argument("--duration", type=float, metavar="S", help="move duration (s)")
    timing.add_argument("--speed", type=float, metavar="DEG_S", help="camera speed (deg/s)")
    run = sub.add_parser("run", help="follow the waypoints of a TOML file")
    run.add_argument("waypoints", help="waypoint TOML file")
    plan = sub.add_parser("plan", help="plan a waypoint file without moving (no bus)")
    plan.add_argument("waypoints", help="waypoint TOML file")
    plan.add_argument("--plot", metavar="FILE.png", help="plot joints, speeds and camera path")
    plan.add_argument("--csv", metavar="FILE", help="write the sampled trajectory as CSV")
    sub.add_parser("home", help="move to the configured home pose")
    torque = sub.add_parser("torque", help="switch the servos' torque on or off")
    torque.add_argument("state", choices=["on", "off"])
    sim = sub.add_parser("sim", help="serve the simulated gimbal of the config")
    where = sim.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="on a pseudo-terminal (default)")
    where.add_argument("--tcp", type=int, metavar="PORT", help="on TCP 127.0.0.1:PORT")
    sub.add_parser("demo", help="a tour on the in-process simulator, with live progress")
    return parser


def _normalise_argv(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    items = list(argv)
    i = 0
    while i < len(items):
        token = items[i]
        if token in _VALUE_FLAGS and i + 1 < len(items):
            out.append(f"{token}={items[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While a command runs in the main thread, SIGTERM raises :class:`Terminated` (a
    KeyboardInterrupt), so the move brakes and the port is released as on Ctrl-C."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _exit_code(exc: BaseException) -> int:
    if isinstance(exc, UsageError | ConfigError | InputError):
        return EXIT_USAGE
    if isinstance(exc, PlanError):
        return EXIT_REFUSED
    if isinstance(exc, BusError | ServoError):
        return EXIT_FAULT
    return EXIT_FAULT


def main(argv: Sequence[str] | None = None, *, clock: Clock | None = None) -> int:
    """Run the CLI; returns the exit code (see the module docstring).

    Parameters
    ----------
    argv : sequence of str or None
        The arguments (default ``sys.argv[1:]``).
    clock : Clock or None
        Inject a clock (tests: the simulator's virtual clock); default the wall clock.
    """
    try:
        args = _build_parser().parse_args(_normalise_argv(sys.argv[1:] if argv is None else argv))
        args.clock = clock
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    from gimbalctl.cli import commands  # numpy and the rest only once the arguments are good

    handler: Callable[[argparse.Namespace], Any] = getattr(commands, f"cmd_{args.command}")
    try:
        with _sigterm_as_interrupt():
            result = handler(args)
    except Terminated:
        print("terminated (a move in progress was braked and stopped)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("interrupted (a move in progress was braked and stopped)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except GimbalError as exc:
        if args.json:
            print(json.dumps({"ok": False, "error": str(exc), "kind": type(exc).__name__}))
        print(f"error: {exc}", file=sys.stderr)
        return _exit_code(exc)
    return int(result or 0)


def target_from_args(args: argparse.Namespace) -> tuple[str, list[float]]:
    """Public for :mod:`gimbalctl.cli.commands`: the orientation of ``move`` as (kind, numbers)."""
    return _target_from_args(args)


def open_gimbal(args: argparse.Namespace, *, connect: bool = True) -> Gimbal:
    """Open the gimbal that ``--config``/``--port`` name (the built-in simulator by default)."""
    from gimbalctl.gimbal import open as open_

    return open_(args.config, port=args.port, clock=args.clock, connect=connect)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
