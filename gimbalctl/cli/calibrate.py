"""``gimbalctl calibrate``: measure each joint's zero tick (torque off, the camera set level and
forward by hand) and confirm its direction with a small guided motion, then write both into the
config file, keeping its comments and layout. ``--yes`` for scripts: no questions, the present
positions are taken as the zero pose and the directions are kept.

Owns the subcommand's arguments (:func:`add_parser`), :func:`cmd_calibrate` and the wording of
each axis's positive sense (REP 103: yaw turns left, pitch tilts down, roll lifts the left
side). Goes through the public API only (:meth:`gimbalctl.Gimbal.calibrator`, the formats).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

import gimbalctl
from gimbalctl.errors import ConfigError, UsageError

__all__ = ["POSITIVE", "add_parser", "ask", "cmd_calibrate", "refuse_packaged"]

ask: Callable[[str], str] = input
"""How a question is put to the person (tests replace it)."""

# what a positive rotation about each axis looks like on a camera gimbal (REP 103 frame)
POSITIVE = {
    "z": "turn LEFT (counter-clockwise seen from above)",
    "y": "tilt DOWN (the lens toward the floor)",
    "x": "roll with its LEFT side going UP (clockwise seen from behind the camera)",
}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``calibrate`` to the subcommands ``sub``."""
    p: argparse.ArgumentParser = sub.add_parser(
        "calibrate", help="measure zero ticks and directions; write them to --config"
    )
    p.add_argument(
        "--yes",
        action="store_true",
        help="no questions: take the present positions as level and forward, keep directions",
    )
    return p


def _yes(question: str) -> bool:
    while True:
        answer = ask(f"{question} [y/n] ").strip().lower()
        if answer in ("y", "yes"):
            return True
        if answer in ("n", "no"):
            return False


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Measure, confirm, write the config; prints what changed."""
    from gimbalctl.formats.configedit import edit_config

    if args.config is None:
        raise UsageError("calibrate writes the config: give your file with --config")
    refuse_packaged(args.config)
    g = gimbalctl.open(args.config, port=args.port, clock=args.clock, connect=False)
    joints = g.config.joints
    zeros: dict[str, int] = {}
    directions = {j.name: j.direction for j in joints}
    try:
        with g.calibrator() as cal:
            if not args.yes:
                ask(
                    "Torque is off. Set the camera level and pointing forward by hand, "
                    "then press Enter "
                )
            measured = cal.zero_ticks()
            for index, joint in enumerate(joints):
                zeros[joint.name] = measured[joint.servo_id]
                if args.yes:
                    continue
                ticks = cal.jog_ticks(joint.servo_id)
                sense = POSITIVE[g.config.sequence[index].lower()]
                print(f"{joint.name}: a small move (servo ID {joint.servo_id}) ...")
                cal.jog(joint.servo_id, ticks)
                said_yes = _yes(f"Did the camera {sense}?")
                cal.jog_back(joint.servo_id)
                directions[joint.name] = (1 if ticks > 0 else -1) * (1 if said_yes else -1)
            changes = {
                j.name: {"zero_tick": zeros[j.name], "direction": directions[j.name]}
                for j in joints
            }
            try:
                edit_config(args.config, joints=changes)
            except ConfigError as exc:
                raise ConfigError(
                    f"{exc}; the horn sits too far from the servo's middle for this range: "
                    "remount it a spline nearer tick 2048, or narrow min_deg/max_deg"
                ) from None
            # the servos' position limits as the new config's ranges say (written on exit)
            cal.set_limits(gimbalctl.Gimbal(gimbalctl.load_config(args.config)).tick_limits)
    finally:
        g.close()
    lines = []
    for k, j in enumerate(joints):
        ticks_per_deg = float(g.servo_map.ticks_per_rad[k]) * math.pi / 180.0
        off = (zeros[j.name] - j.zero_tick) / ticks_per_deg
        flip = " (direction reversed)" if directions[j.name] != j.direction else ""
        lines.append(
            f"{j.name:6} zero_tick {j.zero_tick} -> {zeros[j.name]} "
            f"({off:+.1f} deg), direction {directions[j.name]:+d}{flip}"
        )
    lines.append(f"wrote {args.config}")
    document = {"zero_tick": zeros, "direction": directions, "written": str(args.config)}
    print(json.dumps(document, indent=2) if args.json else "\n".join(lines))
    return 0


def refuse_packaged(config: str) -> None:
    """A shipped example config is not the user's file to write (UsageError with the fix)."""
    from gimbalctl.formats.packaged import find_config, is_packaged

    if is_packaged(find_config(config)):
        raise UsageError(
            f"--config {config}: that is a config shipped with gimbalctl; copy it first "
            f"(cp {find_config(config)} my-gimbal.toml) and give the copy"
        )
