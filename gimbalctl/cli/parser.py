"""The ``gimbalctl`` argument parser: every subcommand and flag, each flag by its own name.

Owns the argparse tree (:func:`build_parser`), the table of orientation flags
(:data:`ORIENTATION_FLAGS`: the option string as the user types it, the waypoint kind it
means, how many numbers it takes) and the one rewrite of ``argv`` that lets those flags take a
negative first number (:func:`normalise_argv`). A malformed argument raises
:class:`~gimbalctl.errors.UsageError`; nothing here exits.

Imports only the standard library and :mod:`gimbalctl.errors` (``gimbalctl --help`` must stay
cheap): not numpy, not the API, not the other CLI modules but those that add their own
subcommand's arguments and import only the standard library at the top (record, report, watch).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NoReturn

from gimbalctl.cli import record, report, watch
from gimbalctl.errors import UsageError

__all__ = ["ORIENTATION_FLAGS", "OrientationFlag", "Parser", "build_parser", "normalise_argv"]


@dataclass(frozen=True)
class OrientationFlag:
    """One flag that gives an orientation.

    Attributes: ``flag`` (the option string exactly as typed, e.g. ``"--axis-angle"``; every
    message about the value names it), ``dest`` (the attribute argparse stores the text in),
    ``kind`` (the orientation kind of
    :func:`~gimbalctl.formats.waypoints.orientation_from_spec`), ``count`` (how many
    comma-separated numbers), ``metavar`` and ``help`` (for ``--help``).
    """

    flag: str
    dest: str
    kind: str
    count: int
    metavar: str
    help: str


ORIENTATION_FLAGS = (
    OrientationFlag("--ypr", "ypr", "ypr_deg", 3, "Y,P,R", "yaw, pitch, roll in degrees"),
    OrientationFlag("--quat", "quat", "quat", 4, "X,Y,Z,W", "quaternion, scalar last"),
    OrientationFlag(
        "--quat-wxyz", "quat_wxyz", "quat_wxyz", 4, "W,X,Y,Z", "quaternion, scalar first"
    ),
    OrientationFlag(
        "--axis-angle",
        "axis_angle",
        "axis_angle_deg",
        4,
        "AX,AY,AZ,DEG",
        "axis and angle in degrees",
    ),
    OrientationFlag(
        "--look-at", "look_at", "look_at", 3, "X,Y,Z", "point the camera at this point (m)"
    ),
)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises :class:`UsageError` instead of exiting on bad input."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> Parser:
    """The whole ``gimbalctl`` command line (global flags, then one subcommand)."""
    parser = Parser(
        prog="gimbalctl",
        description="Move a Dynamixel camera gimbal (or its built-in simulator).",
        epilog="exit codes: 0 ok, 2 usage/config error, 3 plan refused (limits), "
        "4 bus or servo fault, 130 Ctrl-C, 143 SIGTERM (servos stopped first)",
    )
    parser.add_argument("--config", help="gimbal TOML file (default: the built-in simulator)")
    parser.add_argument("--port", help="override the port: /dev/ttyUSB0, socket://127.0.0.1:P, sim")
    parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    sub.add_parser("scan", help="list the servos on the bus (ID, model, firmware)")
    status = sub.add_parser("status", help="joint angles, camera orientation, servo health")
    watch.add_watch_options(status)
    move = sub.add_parser("move", help="move the camera to one orientation")
    for option in ORIENTATION_FLAGS:
        move.add_argument(option.flag, dest=option.dest, metavar=option.metavar, help=option.help)
    timing = move.add_mutually_exclusive_group()
    timing.add_argument("--duration", type=float, metavar="S", help="move duration (s)")
    timing.add_argument("--speed", type=float, metavar="DEG_S", help="camera speed (deg/s)")
    record.add_record_option(move)
    run = sub.add_parser("run", help="follow the waypoints of a TOML file")
    run.add_argument("waypoints", help="waypoint TOML file")
    record.add_record_option(run)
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
    demo = sub.add_parser("demo", help="a tour on the in-process simulator, with live progress")
    record.add_record_option(demo)
    report.add_parser(sub)
    return parser


def normalise_argv(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``FLAG VALUE`` joined to ``FLAG=VALUE`` for every orientation flag.

    Their values may start with ``-`` (negative degrees): ``--ypr -10,5,0`` is read as
    ``--ypr=-10,5,0`` instead of argparse taking ``-10,5,0`` for an option.
    """
    value_flags = {option.flag for option in ORIENTATION_FLAGS}
    out: list[str] = []
    items = list(argv)
    i = 0
    while i < len(items):
        token = items[i]
        if token in value_flags and i + 1 < len(items):
            out.append(f"{token}={items[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out
