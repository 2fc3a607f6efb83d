"""What the CLI prints: one JSON document per command (``--json``), or text for a person.

Every JSON document is an object with ``ok`` (bool), ``schema_version`` (:data:`SCHEMA_VERSION`,
raised when a field changes meaning or goes away; new fields may appear without it),
``command`` (the subcommand, or null when the command line did not parse) and ``warnings``
(list of str); the rest depends on the command, and ``gimbalctl/cli/output.schema.json`` (JSON
Schema 2020-12) describes all of it. Shapes are uniform: a per-joint value is an object keyed
by joint name (``{"yaw": ..., "pitch": ..., "roll": ...}``), a per-servo value an object keyed
by the servo ID as a string, a vector (quaternion x, y, z, w; yaw, pitch, roll) a list.
Degrees and seconds, as the key's suffix says.

Owns :data:`SCHEMA_VERSION`, :func:`document`, :func:`emit`, :func:`note` and the renderings of
a status, a move report and a plan. Imports numpy and the public API's types only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from gimbalctl import Gimbal, MoveReport, Quaternion, Trajectory, Waypoint

__all__ = [
    "SCHEMA_VERSION",
    "document",
    "emit",
    "note",
    "plan_dict",
    "pose_text",
    "report_dict",
    "status_text",
]

SCHEMA_VERSION = 1


def document(command: str | None, ok: bool, warnings: Sequence[str] = (), **fields: Any) -> dict:
    """A JSON document with the common fields first."""
    return {
        "ok": ok,
        "schema_version": SCHEMA_VERSION,
        "command": command,
        "warnings": list(warnings),
        **fields,
    }


def emit(args: argparse.Namespace, text: str, **fields: Any) -> None:
    """Print the command's result: ``text`` for a person, or (``--json``) one document of
    ``fields`` with ``ok`` true, on stdout (or on stderr when stdout carries data, ``-``)."""
    stream = sys.stderr if getattr(args, "stdout_taken", False) else sys.stdout
    if args.json:
        doc = document(args.command, True, getattr(args, "warning_log", []), **fields)
        print(json.dumps(doc, indent=2), file=stream)
    else:
        print(text, file=stream)


def note(args: argparse.Namespace, text: str, *, verbose: int = 0) -> None:
    """A line for the person on stderr (only with ``-v`` given ``verbose`` times or more)."""
    if (getattr(args, "verbose", None) or 0) >= verbose:
        print(text, file=sys.stderr, flush=True)


def pose_text(joints_deg: dict[str, float]) -> str:
    """``yaw 12.30°, pitch -4.00°, roll 0.00°``."""
    return ", ".join(f"{n} {a:.2f}°" for n, a in joints_deg.items())


def status_text(status: dict[str, Any]) -> str:
    """The human rendering of a status document."""
    joints = ", ".join(f"{n} {a:8.3f}°" for n, a in status["joints_deg"].items())
    q = ", ".join(f"{c:+.6f}" for c in status["quaternion_xyzw"])
    lines = [f"joints      {joints}", f"quaternion  (x, y, z, w) = ({q})"]
    if status.get("cycles"):
        lines.append(f"cycles      {status['cycles']} ({status.get('late_cycles', 0)} late)")
    for sid, s in status["servos"].items():
        errs = ", ".join(s["errors"]) or "ok"
        torque = {True: "torque on ", False: "torque OFF", None: "torque ?  "}[s["torque"]]
        lines.append(
            f"servo {sid:>3}   {torque}  {s['temperature_c']:.0f} °C  {s['voltage_v']:.1f} V  "
            f"{errs}"
        )
    return "\n".join(lines)


def report_dict(report: MoveReport, names: Sequence[str]) -> dict[str, Any]:
    """A move report as JSON (per-joint values keyed by joint name)."""
    return {
        "steps": report.steps,
        "planned_duration_s": round(report.planned_duration_s, 4),
        "elapsed_s": round(report.elapsed_s, 4),
        "late_steps": report.late_steps,
        "max_tracking_error_deg": round(math.degrees(report.max_tracking_error), 4),
        "final_error_deg": {
            n: round(math.degrees(e), 4) for n, e in zip(names, report.final_error, strict=True)
        },
        "torque_switched_on": list(report.torque_switched_on),
        "bus": report.bus,
    }


#: Samples within this of the closest approach to a waypoint count as arriving there, rad.
ARRIVAL_TOL = 1e-8


def _arrival(traj: Trajectory, k: int, waypoint: Waypoint) -> float:
    """When the camera reaches waypoint ``k``: the first sample, from the segment toward it to
    the first sample of the next, that is as close to it as any (s, to one sample period)."""
    labels = traj.waypoint
    ours = np.flatnonzero(labels == k)
    later = np.flatnonzero(labels > k)
    lo = int(ours[0]) if len(ours) else int(later[0]) if len(later) else len(labels) - 1
    hi = int(later[0]) if len(later) else len(labels) - 1
    angles = np.atleast_1d(
        Quaternion.from_xyzw(traj.quaternions[lo : hi + 1]).angle_to(waypoint.orientation)
    )
    first = int(np.flatnonzero(angles <= angles.min() + ARRIVAL_TOL)[0])
    return float(traj.t[lo + first])


def plan_dict(gimbal: Gimbal, traj: Trajectory, waypoints: Sequence[Waypoint]) -> dict[str, Any]:
    """A plan as JSON: duration, samples, per-joint peak speeds (deg/s and as a fraction of
    the limit), and per waypoint its arrival and departure times (s, to one sample period:
    the first sample at the waypoint, and that plus its hold) and, where the planner says,
    the kind of path that leads to it."""
    names = gimbal.servo_map.names
    peak = np.abs(traj.velocities).max(axis=0)
    fraction = peak / gimbal.geometry.max_speeds
    paths = getattr(traj, "paths", None)  # the planner's path kind per segment, when it has one
    rows = []
    for k, waypoint in enumerate(waypoints):
        ypr = waypoint.orientation.as_euler("ZYX", degrees=True)
        arrival = _arrival(traj, k, waypoint)
        row: dict[str, Any] = {
            "index": k,
            "arrival_s": round(arrival, 4),
            "departure_s": round(min(arrival + waypoint.hold, traj.duration), 4),
            "hold_s": round(waypoint.hold, 4),
            "ypr_deg": [round(float(a), 4) for a in ypr],
        }
        if paths is not None and k < len(paths):
            row["path"] = str(paths[k])
        rows.append(row)
    return {
        "duration_s": round(traj.duration, 4),
        "samples": len(traj.t),
        "rate_hz": gimbal.config.control.rate_hz,
        "peak_speed_deg_s": {
            n: round(math.degrees(float(p)), 4) for n, p in zip(names, peak, strict=True)
        },
        "peak_speed_fraction": {
            n: round(float(p), 4) for n, p in zip(names, fraction, strict=True)
        },
        "waypoints": rows,
    }
