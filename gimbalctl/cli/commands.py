"""The CLI's commands: each takes the parsed arguments, calls the API, prints, returns 0.

Owns one ``cmd_*`` handler per subcommand (:data:`COMMANDS` maps the subcommand's name to it)
and the human and ``--json`` renderings of their results. Errors propagate as
:class:`~gimbalctl.errors.GimbalError`; :func:`gimbalctl.cli.main` maps them to exit codes.
Human output goes to stdout (progress to stderr); ``--json`` prints one JSON document on stdout
instead.

Goes through the public API only: ``gimbalctl`` (its top-level names), :mod:`gimbalctl.errors`,
:mod:`gimbalctl.formats`, the other ``gimbalctl.cli`` modules except the dispatcher, and the
``simulator`` package's public names (``gimbalctl sim``). Never the controller, the driver or
the planner's modules.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

import gimbalctl
from gimbalctl import Gimbal, MoveReport, Waypoint
from gimbalctl.cli.plotting import plot_trajectory, write_csv
from gimbalctl.cli.record import recording
from gimbalctl.cli.report import cmd_report
from gimbalctl.cli.targets import move_waypoint
from gimbalctl.cli.watch import cmd_watch
from gimbalctl.formats.config import default_config_path
from gimbalctl.formats.waypoints import load_waypoints

__all__ = [
    "COMMANDS",
    "cmd_demo",
    "cmd_home",
    "cmd_move",
    "cmd_plan",
    "cmd_run",
    "cmd_scan",
    "cmd_sim",
    "cmd_status",
    "cmd_torque",
]


def open_gimbal(args: argparse.Namespace, *, connect: bool = True) -> Gimbal:
    """Open the gimbal that ``--config``/``--port`` name (the built-in simulator by default)."""
    return gimbalctl.open(args.config, port=args.port, clock=args.clock, connect=connect)


def _emit(args: argparse.Namespace, document: dict[str, Any], text: str) -> None:
    print(json.dumps(document, indent=2) if args.json else text)


def _status_text(status: dict[str, Any]) -> str:
    joints = ", ".join(f"{n} {a:8.3f}°" for n, a in status["joints_deg"].items())
    q = ", ".join(f"{c:+.6f}" for c in status["quaternion_xyzw"])
    lines = [f"joints      {joints}", f"quaternion  (x, y, z, w) = ({q})"]
    for sid, s in status["servos"].items():
        errs = ", ".join(s["errors"]) or "ok"
        lines.append(
            f"servo {sid:>3}   {s['temperature_c']:.0f} °C  {s['voltage_v']:.1f} V  {errs}"
        )
    return "\n".join(lines)


def _report_dict(report: MoveReport) -> dict[str, Any]:
    return {
        "steps": report.steps,
        "planned_duration_s": round(report.planned_duration_s, 4),
        "elapsed_s": round(report.elapsed_s, 4),
        "late_steps": report.late_steps,
        "max_tracking_error_deg": round(math.degrees(report.max_tracking_error), 4),
        "final_error_deg": [round(math.degrees(e), 4) for e in report.final_error],
        "bus": report.bus,
    }


@contextmanager
def _progress(args: argparse.Namespace, total_s: float, label: str) -> Iterator[Any]:
    """A live progress bar on stderr for long moves (none with --json or off a terminal)."""
    if args.json or total_s < 1.0 or not sys.stderr.isatty():
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[pose]}"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(label, total=total_s, pose="")
        yield lambda t, text: bar.update(task, completed=t, pose=text)


def _move(
    args: argparse.Namespace, gimbal: Gimbal, waypoints: list[Waypoint], smooth: bool, label: str
) -> int:
    traj = gimbal.plan(waypoints, smooth=smooth)  # validated whole before anything moves
    print(f"{label}: moving, {traj.duration:.2f} s planned", file=sys.stderr, flush=True)
    with recording(args, gimbal), _progress(args, traj.duration, label) as update:
        on_step = None
        if update is not None:
            names = gimbal.servo_map.names

            def on_step(step: int, t: float, ticks: np.ndarray) -> None:
                if step % 5 == 0:
                    angles = np.degrees(gimbal.joints_from_ticks(ticks))
                    update(
                        t, "  ".join(f"{n} {a:7.2f}°" for n, a in zip(names, angles, strict=True))
                    )

        report = gimbal.run(traj, on_step=on_step)
    status = gimbal.status().as_dict()
    _emit(
        args,
        {"ok": True, "move": _report_dict(report), "status": status},
        f"done in {report.elapsed_s:.2f} s ({report.steps} steps, {report.late_steps} late, "
        f"tracking error <= {math.degrees(report.max_tracking_error):.2f}°)\n"
        + _status_text(status),
    )
    return 0


def cmd_scan(args: argparse.Namespace) -> int:
    """List the servos that answer (ID, model, firmware)."""
    with open_gimbal(args, connect=False) as gimbal:
        found = gimbal.scan()
    rows = [
        {
            "id": s.servo_id,
            "model": s.model_name,
            "model_number": s.model_number,
            "firmware": s.firmware,
        }
        for s in found
    ]
    text = (
        "\n".join(
            f"ID {r['id']:>3}  {r['model']:<12} model {r['model_number']:<5} "
            f"firmware {r['firmware']}"
            for r in rows
        )
        or "no servo answered"
    )
    _emit(args, {"ok": True, "servos": rows}, text)
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    """Print joint angles, camera orientation and servo health (``--watch``: until Ctrl-C)."""
    if getattr(args, "watch", False):
        return cmd_watch(args)
    with open_gimbal(args) as gimbal:
        status = gimbal.status().as_dict()
        report = gimbal.connect_report
        status["watchdog_cleared"] = list(report.watchdog_cleared) if report else []
    _emit(args, {"ok": True, "status": status}, _status_text(status))
    return 0


def cmd_move(args: argparse.Namespace) -> int:
    """Move to one orientation given by a flag (degrees at this edge)."""
    waypoint = move_waypoint(args)
    with open_gimbal(args) as gimbal:
        return _move(args, gimbal, [waypoint], False, "move")


def cmd_run(args: argparse.Namespace) -> int:
    """Follow a waypoint file."""
    tour = load_waypoints(args.waypoints)
    with open_gimbal(args) as gimbal:
        return _move(args, gimbal, list(tour.waypoints), tour.smooth, f"run {args.waypoints}")


def cmd_home(args: argparse.Namespace) -> int:
    """Move to the configured home pose."""
    with open_gimbal(args) as gimbal:
        return _move(args, gimbal, [Waypoint(gimbal.home_orientation)], False, "home")


def cmd_torque(args: argparse.Namespace) -> int:
    """Switch torque on or off."""
    with open_gimbal(args) as gimbal:
        gimbal.torque(args.state == "on")
    _emit(args, {"ok": True, "torque": args.state}, f"torque {args.state}")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a waypoint file from the home pose, without a bus; optionally plot or write CSV."""
    tour = load_waypoints(args.waypoints)
    with open_gimbal(args, connect=False) as gimbal:
        traj = gimbal.plan(list(tour.waypoints), smooth=tour.smooth)
        peak = np.abs(traj.velocities).max(axis=0) / gimbal.geometry.max_speeds
    if args.csv:
        write_csv(traj, args.csv)
    if args.plot:
        plot_trajectory(traj, args.plot)
    names = gimbal.servo_map.names
    doc = {
        "ok": True,
        "duration_s": round(traj.duration, 4),
        "samples": len(traj.t),
        "peak_speed_fraction": {n: round(float(p), 4) for n, p in zip(names, peak, strict=True)},
    }
    text = (
        f"{args.waypoints}: {len(tour.waypoints)} waypoints, {traj.duration:.3f} s, "
        f"{len(traj.t)} samples\npeak joint speed / limit: "
        + ", ".join(f"{n} {p:.0%}" for n, p in zip(names, peak, strict=True))
    )
    _emit(args, doc, text)
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    """Serve the config's simulated gimbal on a pty (default) or TCP, until SIGINT/SIGTERM."""
    import simulator  # only this command serves the simulator in a process of its own

    argv = ["--config", str(args.config or default_config_path())]
    argv += ["--tcp", str(args.tcp)] if args.tcp is not None else ["--pty"]
    return simulator.main(argv)


def cmd_demo(args: argparse.Namespace) -> int:
    """A tour on the in-process simulator (never hardware), with live progress and a summary."""
    tour_path = default_config_path().with_name("tour.toml")
    tour = load_waypoints(tour_path)
    with gimbalctl.open(args.config, port="sim", clock=args.clock) as gimbal:
        code = _move(args, gimbal, list(tour.waypoints), tour.smooth, "demo tour")
        if not args.json:
            goals = gimbal.simulated_goals()
            limits = gimbal.tick_limits
            outside = sum(not limits[sid][0] <= tick <= limits[sid][1] for sid, tick in goals)
            print(
                f"simulator: {len(goals)} goal positions received, {outside} outside the "
                "joint limits"
            )
    return code


#: Subcommand name -> its handler (the dispatcher calls ``COMMANDS[args.command](args)``).
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "scan": cmd_scan,
    "status": cmd_status,
    "move": cmd_move,
    "run": cmd_run,
    "plan": cmd_plan,
    "home": cmd_home,
    "torque": cmd_torque,
    "sim": cmd_sim,
    "demo": cmd_demo,
    "report": cmd_report,
}
