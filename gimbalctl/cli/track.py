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
2 instead, after braking). A line is at most :data:`MAX_LINE` bytes of UTF-8 (a longer one is
named and skipped without being held in memory), nests at most :data:`MAX_DEPTH` arrays or
objects and its integers have at most :data:`MAX_DIGITS` digits. At the end of input the last
target is finished (a rate is braked), the gimbal holds there and the command exits 0.
Ctrl-C / SIGTERM brake, hold and release the port (exit 130 / 143), as for ``move``.

Owns :func:`add_parser`, :func:`cmd_track` and :func:`parse_line`. Imports the public API, the
error tree and the file formats' orientation keys, numpy-free at import time (the parser
imports this module for ``--help``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import gimbalctl
from gimbalctl.cli.record import add_record_option, recording
from gimbalctl.errors import InputError, PlanError, ServoError, UsageError

__all__ = [
    "LINE_FORMAT",
    "MAX_DEPTH",
    "MAX_DIGITS",
    "MAX_LINE",
    "TARGET_KEYS",
    "TrackCommand",
    "add_parser",
    "cmd_track",
    "parse_line",
    "read_lines",
    "was_moving",
]

TARGET_KEYS = ("ypr_deg", "quat", "look_at", "rate_deg_s")
"""The keys a line may carry (exactly one), with how many numbers each takes below."""

_COUNTS = {"ypr_deg": 3, "quat": 4, "look_at": 3, "rate_deg_s": 3}
_ARRIVE_S = 10.0  # how long the end of input waits for the last target, s
MAX_LINE = 4096  # bytes of one input line; a longer one is refused (and not kept in memory)
MAX_DEPTH = 8  # arrays and objects nested in one line (a target line needs 2)
MAX_RATE_DEG_S = 10_000.0  # a rate line's largest component, deg/s (the joints' limits apply too)
MAX_DIGITS = 30  # digits of one integer in a line (a float has no such limit: 1e400 is inf)

LINE_FORMAT = """\
each input line is one JSON object with exactly one of:
  {"ypr_deg": [yaw, pitch, roll]}       intrinsic ZYX, degrees
  {"quat": [x, y, z, w]}                scalar last
  {"look_at": [x, y, z]}                a point to look at, m (base frame)
  {"rate_deg_s": [wx, wy, wz]}          a rate, deg/s; optional "frame": "camera" | "base"
a bad line is named on stderr and skipped (--strict: exit 2); at the end of input the last
target is finished and held, exit 0.  Example:
  printf '{"ypr_deg": [30, -10, 0]}\\n' | gimbalctl track"""


@dataclass(frozen=True)
class TrackCommand:
    """One parsed line: ``kind`` (a key of :data:`TARGET_KEYS`), ``values`` (its numbers),
    ``frame`` (for a rate)."""

    kind: str
    values: tuple[float, ...]
    frame: str = "camera"


def add_parser(sub: Any) -> None:
    """Add ``track`` to the subcommands ``sub`` (an argparse sub-parsers object)."""
    track = sub.add_parser(
        "track",
        help="follow targets read as JSON lines from stdin, live",
        description="Follow targets read as JSON lines from stdin, live.",
        epilog=LINE_FORMAT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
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
    if len(text) > MAX_LINE:
        raise InputError(f"{where}: longer than {MAX_LINE} characters")
    if _depth(text) > MAX_DEPTH:
        raise InputError(f"{where}: arrays or objects nested deeper than {MAX_DEPTH}")
    try:
        doc = json.loads(text, parse_int=lambda digits: _integer(digits, where))
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not JSON ({exc.msg} at column {exc.colno})") from None
    except RecursionError:  # _depth counts brackets; this is the backstop
        raise InputError(f"{where}: arrays or objects nested too deeply") from None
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
        or not all(math.isfinite(float(v)) for v in values)  # ints: at most MAX_DIGITS
    ):
        raise InputError(f"{where}: {key} must be {count} finite numbers, got {values!r}")
    if key == "rate_deg_s" and any(abs(v) > MAX_RATE_DEG_S for v in values):
        raise InputError(f"{where}: rate_deg_s beyond ±{MAX_RATE_DEG_S:g} deg/s, no gimbal's")
    frame = doc.get("frame", "camera")
    if "frame" in doc and key != "rate_deg_s":
        raise InputError(f"{where}: 'frame' goes with rate_deg_s only")
    if frame not in ("camera", "base"):
        raise InputError(f"{where}: frame must be 'camera' or 'base', got {frame!r}")
    return TrackCommand(key, tuple(float(v) for v in values), frame)


def was_moving(live: gimbalctl.LiveControl) -> bool:
    """Whether live control is moving or has a command not yet taken by its cycle (what an
    interrupt's message says: braked, or holding still)."""
    return bool(live.state().moving or live.cycle.pending)


def _integer(digits: str, where: str) -> int:
    """A JSON integer of at most :data:`MAX_DIGITS` digits (no huge-int conversion cost)."""
    if len(digits.lstrip("-")) > MAX_DIGITS:
        raise InputError(
            f"{where}: an integer of {len(digits.lstrip('-'))} digits; at most "
            f"{MAX_DIGITS} (use a float such as 1e40 for a big number)"
        )
    return int(digits)


def _depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in ``text`` (brackets inside strings count too:
    a target line has none)."""
    depth = deepest = 0
    for char in text:
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def read_lines(stream: Any) -> Iterator[tuple[int, str | InputError]]:
    """``(number, text)`` for each line of ``stream`` (1-based), or ``(number, InputError)``
    for a line longer than :data:`MAX_LINE` bytes (read past in bounded chunks, never held
    whole) or not UTF-8. Reads bytes from ``stream.buffer`` when the stream has one."""
    raw = getattr(stream, "buffer", stream)
    number = 0
    while True:
        chunk = raw.readline(MAX_LINE + 1)
        if not chunk:
            return
        number += 1
        if len(chunk) > MAX_LINE and not chunk.endswith(
            b"\n" if isinstance(chunk, bytes) else "\n"
        ):
            while chunk and not chunk.endswith(b"\n" if isinstance(chunk, bytes) else "\n"):
                chunk = raw.readline(MAX_LINE + 1)  # skip the rest of the line, bounded
            yield number, InputError(f"line {number}: longer than {MAX_LINE} bytes")
            continue
        if isinstance(chunk, bytes):
            try:
                chunk = chunk.decode("utf-8")
            except UnicodeDecodeError as exc:
                yield number, InputError(f"line {number}: not UTF-8 text (byte {exc.start + 1})")
                continue
        yield number, chunk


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
            try:
                _follow(args, live, counts, rejected, timeout)
            except KeyboardInterrupt as exc:  # the dispatcher says whether it was moving
                exc.was_moving = was_moving(live)  # type: ignore[attr-defined]
                raise
            if live.state().mode == "rate":
                live.stop()
            if not live.wait(_ARRIVE_S):
                raise ServoError(f"track: the gimbal did not come to rest within {_ARRIVE_S} s")
        status = gimbal.status().as_dict()
    _print_summary(args, counts, rejected, status)
    return 0


def _follow(
    args: argparse.Namespace,
    live: gimbalctl.LiveControl,
    counts: dict[str, int],
    rejected: list[dict[str, Any]],
    timeout: float,
) -> None:
    """Apply every line of stdin to ``live``, counting into ``counts`` and ``rejected``."""
    for number, line in read_lines(sys.stdin):
        counts["lines"] = number
        if isinstance(line, str) and not line.strip():
            continue
        try:
            if isinstance(line, InputError):
                raise line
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


def _print_summary(
    args: argparse.Namespace,
    counts: dict[str, int],
    rejected: list[dict[str, Any]],
    status: dict[str, Any],
) -> None:
    if args.json:
        doc = {"ok": True, "schema_version": 1, "command": "track"}
        doc |= {"warnings": list(getattr(args, "warning_log", [])), **counts}
        print(json.dumps({**doc, "rejected": rejected, "status": status}, indent=2))
        return
    joints = ", ".join(f"{n} {a:.2f}°" for n, a in status["joints_deg"].items())
    print(
        f"track: {counts['lines']} lines, {counts['targets']} targets, {counts['rates']} rates, "
        f"{len(rejected)} rejected; holding {joints}"
    )
