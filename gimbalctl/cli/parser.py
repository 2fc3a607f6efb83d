"""The ``gimbalctl`` argument parser: every subcommand and flag, each flag by its own name.

Owns the argparse tree (:func:`build_parser`), the global options (:data:`GLOBAL_OPTIONS`:
``--config``, ``--port``, ``--json``, ``-v``; accepted before or after the subcommand), the table
of orientation flags (:data:`ORIENTATION_FLAGS`: the option string as the user types it, the
waypoint kind it means, how many numbers it takes) and the one rewrite of ``argv`` that lets
those flags take a negative first number (:func:`normalise_argv`). A malformed argument raises
:class:`~gimbalctl.errors.UsageError`; nothing here exits but ``--help`` and ``--version``.

A new subcommand lives in its own module ``gimbalctl/cli/<name>.py`` with ``add_parser(sub)``
(and ``cmd_<name>(args) -> int``, registered in :data:`gimbalctl.cli.commands.COMMANDS`); it
is added here with one line in :func:`build_parser`. Every subcommand's parser gets the global
options by itself (:class:`CommandParser`), so nothing else is needed.

Imports only the standard library, :mod:`gimbalctl.errors` and the cheap parser halves of
other CLI modules (``gimbalctl --help`` must stay cheap): not numpy, not the API.
"""

from __future__ import annotations

import argparse
import difflib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from gimbalctl import __version__
from gimbalctl.cli import calibrate, completion, doctor, jog, record, report, setup, track, watch
from gimbalctl.cli import mavlink as mavlink_cli
from gimbalctl.cli import ros2 as ros2_cli
from gimbalctl.errors import UsageError

__all__ = [
    "GLOBAL_OPTIONS",
    "ORIENTATION_FLAGS",
    "CommandParser",
    "OrientationFlag",
    "Parser",
    "build_parser",
    "normalise_argv",
]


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

#: (option strings, argparse keywords) of the options accepted before or after any subcommand.
GLOBAL_OPTIONS: tuple[tuple[tuple[str, ...], dict[str, Any]], ...] = (
    (
        ("--config",),
        {
            "metavar": "FILE",
            "help": "gimbal TOML file or packaged name (default: the built-in "
            "simulator, which remembers its servos between runs)",
        },
    ),
    (
        ("--port",),
        {"help": "override the port: /dev/ttyUSB0, socket://127.0.0.1:P, sim"},
    ),
    (("--json",), {"action": "store_true", "help": "print one JSON document on stdout"}),
    (
        ("-v", "--verbose"),
        {"action": "count", "help": "also print bus counters and timings (on stderr)"},
    ),
)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that raises :class:`UsageError` instead of exiting on bad input;
    an invalid choice (a mistyped subcommand) gets the nearest valid one ("did you mean")."""

    def error(self, message: str) -> NoReturn:
        typo = re.match(r"argument .*: invalid choice: '(.*)' \(choose from (.*)\)$", message)
        if typo:
            choices = re.findall(r"'([^']*)'", typo.group(2))
            near = difflib.get_close_matches(typo.group(1), choices, n=1, cutoff=0.6)
            if near:
                message += f"; did you mean '{near[0]}'?"
        raise UsageError(f"{self.prog}: {message}")

    def parse_args(self, args: Any = None, namespace: Any = None) -> Any:
        """As argparse's, but an unknown flag gets the nearest one of its subcommand
        (``move --sped 10``: "did you mean '--speed'?")."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            self.error(_unrecognized(self, parsed, extras))
        return parsed


class CommandParser(Parser):
    """A subcommand's parser: it takes the global options too (``gimbalctl status --json``).

    Their defaults are suppressed here, so a global option given before the subcommand is not
    reset by the subcommand's parser; a subcommand may define an option of the same name,
    which then wins (``conflict_handler="resolve"``).
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("conflict_handler", "resolve")
        super().__init__(**kwargs)
        group = self.add_argument_group("global options (also before the subcommand)")
        for flags, options in GLOBAL_OPTIONS:
            group.add_argument(*flags, **options, default=argparse.SUPPRESS)


def _unrecognized(parser: argparse.ArgumentParser, parsed: Any, extras: list[str]) -> str:
    """argparse's "unrecognized arguments" message, with the nearest flag of the subcommand
    (or of the top level) for the first unknown one."""
    message = f"unrecognized arguments: {' '.join(extras)}"
    flags = [s for a in parser._actions for s in a.option_strings]
    command = getattr(parsed, "command", None)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            message = f"{command}: {message}"
            flags += [s for a in action.choices[command]._actions for s in a.option_strings]
    unknown = next((e.split("=", 1)[0] for e in extras if e.startswith("-")), None)
    names = {flag.lstrip("-"): flag for flag in flags}
    near = difflib.get_close_matches(unknown.lstrip("-"), names, n=1, cutoff=0.6) if unknown else []
    return message + (f"; did you mean '{names[near[0]]}'?" if near else "")


def build_parser() -> Parser:
    """The whole ``gimbalctl`` command line (global flags, then one subcommand)."""
    parser = Parser(
        prog="gimbalctl",
        description="Move a Dynamixel camera gimbal (or its built-in simulator). Without "
        "--config or --port, the built-in simulated gimbal is used; it remembers where its "
        "servos are between runs (a state file under $XDG_STATE_HOME/gimbalctl; "
        "'gimbalctl sim --reset' forgets it).",
        epilog="exit codes: 0 ok, 2 usage/config error, 3 plan refused (limits), "
        "4 bus or servo fault, 130 Ctrl-C, 143 SIGTERM (servos stopped first)",
    )
    parser.add_argument("--version", action="version", version=f"gimbalctl {__version__}")
    for flags, options in GLOBAL_OPTIONS:
        parser.add_argument(*flags, **options)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=CommandParser)

    sub.add_parser("scan", help="list the servos on the bus (ID, model, firmware)")
    status = sub.add_parser("status", help="joint angles, camera orientation, torque, servo health")
    watch.add_watch_options(status)
    move = sub.add_parser("move", help="move the camera to one orientation")
    for option in ORIENTATION_FLAGS:
        move.add_argument(option.flag, dest=option.dest, metavar=option.metavar, help=option.help)
    timing = move.add_mutually_exclusive_group()
    timing.add_argument("--duration", type=float, metavar="S", help="move duration (s)")
    timing.add_argument("--speed", type=float, metavar="DEG_S", help="camera speed (deg/s)")
    move.add_argument(
        "--relative",
        nargs="?",
        const="camera",
        choices=["camera", "base"],
        metavar="camera|base",
        help="rotate by the orientation from where the camera is: about the camera's own "
        "axes (camera, the default) or the base's",
    )
    move.add_argument(
        "--dry-run", action="store_true", help="plan and print the move; no bus, nothing moves"
    )
    record.add_record_option(move)
    run = sub.add_parser("run", help="follow the waypoints of a TOML file")
    run.add_argument("waypoints", help="waypoint TOML file or packaged name (tour, zenith)")
    record.add_record_option(run)
    plan = sub.add_parser("plan", help="plan a waypoint file without moving (no bus)")
    plan.add_argument("waypoints", help="waypoint TOML file or packaged name (tour, zenith)")
    plan.add_argument(
        "--plot", metavar="FILE", help="plot joints, speeds and camera path (.png, .svg, .pdf)"
    )
    plan.add_argument(
        "--csv", metavar="FILE", help="write the sampled trajectory as CSV (-: stdout)"
    )
    sub.add_parser("home", help="move to the configured home pose")
    torque = sub.add_parser("torque", help="switch the servos' torque on or off")
    torque.add_argument("state", choices=["on", "off"])
    sim = sub.add_parser(
        "sim",
        help="serve the config's simulated gimbal for other processes; --reset forgets the "
        "built-in simulator's remembered state",
    )
    where = sim.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="on a pseudo-terminal (default)")
    where.add_argument("--tcp", type=int, metavar="PORT", help="on TCP 127.0.0.1:PORT")
    where.add_argument(
        "--reset",
        action="store_true",
        help="forget where the built-in simulator's servos are (delete its state file), exit",
    )
    sim.add_argument("--factory", action="store_true", help="factory-fresh servos, one at a time")
    demo = sub.add_parser(
        "demo", help="a tour with live progress: on a fresh in-process simulator, or on --port"
    )
    record.add_record_option(demo)
    report.add_parser(sub)
    track.add_parser(sub)
    jog.add_parser(sub)
    mavlink_cli.add_parser(sub)
    ros2_cli.add_parser(sub)
    for command in (doctor, setup, calibrate):  # first time with real servos (README)
        command.add_parser(sub)
    completion.add_parser(sub)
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
