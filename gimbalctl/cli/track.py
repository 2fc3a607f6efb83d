"""``gimbalctl track``: follow targets read as JSON lines from stdin, live.

Each line is one JSON object with exactly one of::

    {"ypr_deg": [yaw, pitch, roll]}          intrinsic ZYX, degrees
    {"quat": [x, y, z, w]}                   scalar last
    {"look_at": [x, y, z]}                   a point to look at, m (base frame)
    {"rate_deg_s": [wx, wy, wz]}             a rate, deg/s; optional "frame": "camera" | "base"

Any program can pipe targets (``producer | gimbalctl track``). Each target is followed at once
from the present state (jerk-limited, latest wins); a rate needs a new line within the dead-man
timeout (``--rate-timeout``, default 0.2 s) or the gimbal brakes to rest. A bad line is reported
on stderr with its line number and the motion holds the last valid target (``--strict``: exit
2 instead, after braking). At the end of input the last target is finished (a rate is braked),
the gimbal holds there and the command exits 0. Ctrl-C / SIGTERM brake, hold and release the
port (exit 130 / 143), as for ``move``.

Owns :func:`add_parser`, :func:`cmd_track` and :func:`parse_line`. Imports the public API, the
error tree and the file formats' orientation keys, numpy-free at import time (the parser
imports this module for ``--help``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from typing import Any

import gimbalctl
from gimbalctl.cli.record import add_record_option, recording
from gimbalctl.errors import InputError, PlanError, ServoError, UsageError

__all__ = ["TARGET_KEYS", "TrackCommand", "add_parser", "cmd_track", "parse_line"]

TARGET_KEYS = ("ypr_deg", "quat", "look_at", "rate_deg_s")
"""The keys a line may carry (exactly one), with how many numbers each takes below."""

_COUNTS = {"ypr_deg": 3, "quat": 4, "look_at": 3, "rate_deg_s": 3}
_ARRIVE_S = 10.0  # how long the end of input waits for the last target, s


@dataclass(frozen=True)
class TrackCommand:
    """One parsed line: ``kind`` (a key of :data:`TARGET_KEYS`), ``values`` (its numbers),
    ``frame`` (for a rate)."""

    kind: str
    values: tuple[float, ...]
    frame: str = "camera"


def add_parser(sub: Any) -> None:
    """Add ``track`` to the subcommands ``sub`` (an argparse sub-parsers object)."""
    track = sub.add_parser("track", help="follow targets read as JSON lines from stdin, live")
    add_record_option(track)
    track.add_argument(
        "--strict", action="store_true", help="exit 2 at the first bad line (default: skip it)"
    )
    track.add_argument(
        "--rate-timeout",
        type=float,
        default=0.2,
        metavar="S",
        help="dead-man timeout of rate lines (s, default 0.2)",
    )


def parse_line(text: str, number: int) -> TrackCommand:
    """The command of input line ``number`` (1-based); InputError naming the line if bad."""
    where = f"line {number}"
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not JSON ({exc.msg} at column {exc.colno})") from None
    if not isinstance(doc, dict):
        raise InputError(f'{where}: expected a JSON object such as {{"ypr_deg": [0, 10, 0]}}')
    keys = [k for k in TARGET_KEYS if k in doc]
    unknown = sorted(set(doc) - set(TARGET_KEYS) - {"frame"})
    if len(keys) != 1 or unknown:
        found = ", ".join(sorted(doc)) or "nothing"
        raise InputError(f"{where}: give exactly one of {', '.join(TARGET_KEYS)} (found {found})")
    key = keys[0]
    values = doc[key]
    count = _COUNTS[key]
    if (
        not isinstance(values, list)
        or len(values) != count
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        or not all(math.isfinite(v) for v in values)
    ):
        raise InputError(f"{where}: {key} must be {count} finite numbers, got {values!r}")
    frame = doc.get("frame", "camera")
    if "frame" in doc and key != "rate_deg_s":
        raise InputError(f"{where}: 'frame' goes with rate_deg_s only")
    if frame not in ("camera", "base"):
        raise InputError(f"{where}: frame must be 'camera' or 'base', got {frame!r}")
    return TrackCommand(key, tuple(float(v) for v in values), frame)


def _apply(live: gimbalctl.LiveControl, command: TrackCommand, where: str, timeout: float) -> None:
    from gimbalctl.formats.waypoints import orientation_from_spec  # numpy: not for --help

    if command.kind == "rate_deg_s":
        live.set_rate(command.values, frame=command.frame, degrees=True, timeout_s=timeout)
    else:
        live.set_target(orientation_from_spec(command.kind, command.values, where=where))


def cmd_track(args: argparse.Namespace) -> int:
    """Follow JSON lines from stdin (see the module docstring); 0 at the end of input."""
    timeout = args.rate_timeout
    if not (timeout > 0 and math.isfinite(timeout)):
        raise UsageError(f"--rate-timeout {timeout!r}: expected a positive number of seconds")
    counts = {"lines": 0, "targets": 0, "rates": 0}
    rejected: list[dict[str, Any]] = []
    from gimbalctl.cli.session import open_gimbal  # the API, only when it runs

    with open_gimbal(args, torque_on=True, live=True) as gimbal:
        with recording(args, gimbal), gimbal.live() as live:
            print("track: following JSON lines from stdin", file=sys.stderr, flush=True)
            for number, line in enumerate(sys.stdin, 1):
                counts["lines"] = number
                if not line.strip():
                    continue
                try:
                    command = parse_line(line, number)
                    _apply(live, command, f"line {number}", timeout)
                except (InputError, PlanError) as exc:
                    message = str(exc) if str(exc).startswith("line ") else f"line {number}: {exc}"
                    if args.strict:
                        raise UsageError(f"track: {message}") from exc
                    rejected.append({"line": number, "error": message})
                    print(f"track: {message} (holding the last valid target)", file=sys.stderr)
                    continue
                counts["rates" if command.kind == "rate_deg_s" else "targets"] += 1
            if live.state().mode == "rate":
                live.stop()
            if not live.wait(_ARRIVE_S):
                raise ServoError(f"track: the gimbal did not come to rest within {_ARRIVE_S} s")
        status = gimbal.status().as_dict()
    _print_summary(args, counts, rejected, status)
    return 0


def _print_summary(
    args: argparse.Namespace,
    counts: dict[str, int],
    rejected: list[dict[str, Any]],
    status: dict[str, Any],
) -> None:
    if args.json:
        print(json.dumps({"ok": True, **counts, "rejected": rejected, "status": status}, indent=2))
        return
    joints = ", ".join(f"{n} {a:.2f}°" for n, a in status["joints_deg"].items())
    print(
        f"track: {counts['lines']} lines, {counts['targets']} targets, {counts['rates']} rates, "
        f"{len(rejected)} rejected; holding {joints}"
    )
