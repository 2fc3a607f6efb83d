"""The CLI's commands: each takes the parsed arguments, calls the API, prints, returns 0.

Owns one ``cmd_*`` handler per subcommand (:data:`COMMANDS` maps the subcommand's name to it),
how a command opens its gimbal (:func:`open_gimbal`: the built-in simulator remembers its
servos between runs, see :mod:`~gimbalctl.cli.simstate`) and the interrupted-move report.
Errors propagate as :class:`~gimbalctl.errors.GimbalError`; :func:`gimbalctl.cli.main` maps
them to exit codes. Human output goes to stdout (progress and notes to stderr); ``--json``
prints one JSON document on stdout instead (:mod:`~gimbalctl.cli.output`).

Goes through the public API only: ``gimbalctl`` (its top-level names), :mod:`gimbalctl.errors`,
:mod:`gimbalctl.formats`, the other ``gimbalctl.cli`` modules except the dispatcher, and the
``simulator`` package's public names (``gimbalctl sim``). Never the controller, the driver or
the planner's modules.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

import gimbalctl
from gimbalctl import Gimbal, Trajectory, Waypoint
from gimbalctl.cli import simstate
from gimbalctl.cli.calibrate import cmd_calibrate
from gimbalctl.cli.completion import script
from gimbalctl.cli.doctor import cmd_doctor
from gimbalctl.cli.jog import cmd_jog
from gimbalctl.cli.mavlink import cmd_mavlink
from gimbalctl.cli.output import emit, note, plan_dict, report_dict, status_text
from gimbalctl.cli.parser import build_parser
from gimbalctl.cli.plotting import check_output, plot_trajectory, write_csv
from gimbalctl.cli.progress import PlanProgress
from gimbalctl.cli.record import recording
from gimbalctl.cli.report import cmd_report
from gimbalctl.cli.ros2 import cmd_ros2
from gimbalctl.cli.session import open_gimbal
from gimbalctl.cli.setup import cmd_setup
from gimbalctl.cli.targets import move_waypoint
from gimbalctl.cli.track import cmd_track
from gimbalctl.cli.watch import cmd_watch
from gimbalctl.errors import UsageError
from gimbalctl.formats.config import default_config_path
from gimbalctl.formats.waypoints import load_waypoints

__all__ = [
    "COMMANDS",
    "cmd_completion",
    "cmd_demo",
    "cmd_home",
    "cmd_move",
    "cmd_plan",
    "cmd_run",
    "cmd_scan",
    "cmd_sim",
    "cmd_status",
    "cmd_torque",
    "open_gimbal",
]


#: How ``Trajectory.paths`` kinds read in human output.
_PATH_WORDS = {
    "shortest": "shortest arc",
    "long": "long arc",
    "via": "via-orientation",
    "joint": "joint-space path",
    "spline": "smooth spline",
}


def _paths_text(paths: tuple[str, ...]) -> str:
    """The path kind of each waypoint's segment, e.g. ``"waypoint 0: long arc"``."""
    return ", ".join(f"waypoint {i}: {_PATH_WORDS.get(k, k)}" for i, k in enumerate(paths))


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


def _stopped_pose(gimbal: Gimbal) -> dict[str, Any] | None:
    """The status after an interrupted move, or None when the bus cannot say."""
    try:
        return gimbal.status().as_dict()
    except gimbalctl.GimbalError:
        return None


def _stream(args: argparse.Namespace, gimbal: Gimbal, traj: Trajectory, label: str) -> int:
    names = gimbal.servo_map.names
    note(args, f"{label}: moving, {traj.duration:.2f} s planned ({_paths_text(traj.paths)})")
    try:
        with recording(args, gimbal), _progress(args, traj.duration, label) as update:
            on_step = None
            if update is not None:

                def on_step(step: int, t: float, joints: np.ndarray) -> None:
                    if step % 5 == 0:
                        angles = np.degrees(joints)
                        update(
                            t,
                            "  ".join(f"{n} {a:7.2f}°" for n, a in zip(names, angles, strict=True)),
                        )

            report = gimbal.run(traj, on_step=on_step)
        if report.torque_switched_on:
            ids = ", ".join(map(str, report.torque_switched_on))
            note(args, f"note: torque was off on servo ID {ids}; switched on for the move")
        status = gimbal.status().as_dict()
    except KeyboardInterrupt as exc:  # the dispatcher says where the gimbal stopped
        exc.stopped_at = _stopped_pose(gimbal)  # type: ignore[attr-defined]
        raise
    counters = ", ".join(f"{k} {v}" for k, v in report.bus.items())
    note(args, f"bus: {counters}; {report.health_checks} health reads", verbose=1)
    emit(
        args,
        f"done in {report.elapsed_s:.2f} s ({report.steps} steps, {report.late_steps} late, "
        f"tracking error <= {np.degrees(report.max_tracking_error):.2f}°)\n" + status_text(status),
        move=report_dict(report, names),
        paths=list(traj.paths),
        status=status,
    )
    return 0


def _plan(
    args: argparse.Namespace,
    gimbal: Gimbal,
    waypoints: list[Waypoint],
    smooth: bool,
    start: np.ndarray | None = None,
) -> Trajectory:
    started = time.perf_counter()
    with PlanProgress() as progress:  # shown only when planning takes more than a second
        traj = gimbal.plan(waypoints, smooth=smooth, start=start, progress=progress)
    note(args, f"planned {len(traj.t)} samples in {time.perf_counter() - started:.3f} s", verbose=1)
    return traj


def _relative(args: argparse.Namespace, gimbal: Gimbal, waypoint: Waypoint, start: Any) -> Waypoint:
    """``waypoint`` turned from a rotation by (``--relative``) into where that puts the camera:
    applied about the camera's axes (``q · r``) or the base's (``r · q``) from the pose at
    ``start`` (joints, rad)."""
    if args.relative is None:
        return waypoint
    here = gimbalctl.fk(gimbal.geometry, start)
    by = waypoint.orientation
    target = here * by if args.relative == "camera" else by * here
    return Waypoint(target, hold=waypoint.hold, duration=waypoint.duration, speed=waypoint.speed)


def _dry_start(args: argparse.Namespace, gimbal: Gimbal) -> tuple[np.ndarray, str]:
    """Where a dry run starts: the built-in simulator's remembered pose, else home."""
    state = getattr(args, "remembered", None)
    if state is not None:
        ticks = [state.positions[sid] for sid in gimbal.config.servo_ids]
        return gimbal.joints_from_ticks(ticks), "remembered"
    return gimbal.home_joints, "home"


def cmd_scan(args: argparse.Namespace) -> int:
    """List the servos that answer (ID, model, firmware)."""
    with open_gimbal(args, connect=False) as gimbal:
        found = gimbal.scan()
    servos = {
        str(s.servo_id): {
            "model": s.model_name,
            "model_number": s.model_number,
            "firmware": s.firmware,
        }
        for s in found
    }
    text = (
        "\n".join(
            f"ID {sid:>3}  {r['model']:<12} model {r['model_number']:<5} firmware {r['firmware']}"
            for sid, r in servos.items()
        )
        or "no servo answered"
    )
    emit(args, text, servos=servos)
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    """Print joint angles, camera orientation, torque and servo health (``--watch``: until
    Ctrl-C)."""
    if getattr(args, "watch", False):
        return cmd_watch(args)
    with open_gimbal(args) as gimbal:
        status = gimbal.status().as_dict()
        report = gimbal.connect_report
        status["watchdog_cleared"] = list(report.watchdog_cleared) if report else []
    emit(args, status_text(status), status=status)
    return 0


def cmd_move(args: argparse.Namespace) -> int:
    """Move to one orientation given by a flag (degrees at this edge); ``--relative`` from
    where the camera is, ``--dry-run`` plans and prints without a bus."""
    waypoint = move_waypoint(args)
    if args.dry_run:
        with open_gimbal(args, connect=False) as gimbal:
            start, origin = _dry_start(args, gimbal)
            waypoints = [_relative(args, gimbal, waypoint, start)]
            traj = _plan(args, gimbal, waypoints, False, start)
            plan = plan_dict(gimbal, traj, waypoints)
        text = (
            f"dry run (no bus, from the {origin} pose): {traj.duration:.3f} s, "
            f"{len(traj.t)} samples; peak joint speed "
            + ", ".join(f"{n} {v:.1f}°/s" for n, v in plan["peak_speed_deg_s"].items())
        )
        emit(args, text, dry_run=True, start=origin, plan=plan)
        return 0
    with open_gimbal(args) as gimbal:
        start = gimbal.joints()
        waypoints = [_relative(args, gimbal, waypoint, start)]
        return _stream(args, gimbal, _plan(args, gimbal, waypoints, False, start), "move")


def cmd_run(args: argparse.Namespace) -> int:
    """Follow a waypoint file."""
    tour = load_waypoints(gimbalctl.find_config(args.waypoints))
    with open_gimbal(args) as gimbal:
        traj = _plan(args, gimbal, list(tour.waypoints), tour.smooth)
        return _stream(args, gimbal, traj, f"run {args.waypoints}")


def cmd_home(args: argparse.Namespace) -> int:
    """Move to the configured home pose."""
    with open_gimbal(args) as gimbal:
        traj = _plan(args, gimbal, [Waypoint(gimbal.home_orientation)], False)
        return _stream(args, gimbal, traj, "home")


def cmd_torque(args: argparse.Namespace) -> int:
    """Switch torque on or off."""
    with open_gimbal(args) as gimbal:
        gimbal.torque(args.state == "on")
        torque = {str(sid): on for sid, on in gimbal.status().torque.items()}
    emit(args, f"torque {args.state}", torque=torque)
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a waypoint file from the home pose, without a bus; optionally plot or write CSV."""
    csv_path = check_output("--csv", args.csv, ("csv",)) if args.csv else None
    plot_path = check_output("--plot", args.plot, None) if args.plot else None
    if args.csv == "-" and args.plot == "-":
        raise UsageError("--csv - and --plot -: only one of them can write to stdout")
    if "-" in (args.csv, args.plot):
        if args.json:
            raise UsageError("--json and '-' (stdout) both write to stdout: give a file name")
        args.stdout_taken = True  # the summary goes to stderr
    tour = load_waypoints(gimbalctl.find_config(args.waypoints))
    with open_gimbal(args, connect=False) as gimbal:
        traj = _plan(args, gimbal, list(tour.waypoints), tour.smooth, gimbal.home_joints)
        plan = plan_dict(gimbal, traj, tour.waypoints)
    wrote = []
    if csv_path is not None:
        wrote.append(write_csv(traj, csv_path))
    if plot_path is not None:
        wrote.append(plot_trajectory(traj, plot_path))
    for name in wrote:
        note(args, f"wrote {name}")
    text = (
        f"{args.waypoints}: {len(tour.waypoints)} waypoints, {traj.duration:.3f} s, "
        f"{len(traj.t)} samples\npeak joint speed: "
        + ", ".join(
            f"{n} {v:.1f}°/s ({plan['peak_speed_fraction'][n]:.0%} of its limit)"
            for n, v in plan["peak_speed_deg_s"].items()
        )
        + "\narrivals: "
        + ", ".join(f"#{w['index']} {w['arrival_s']:.2f} s" for w in plan["waypoints"])
        + f"\npaths: {_paths_text(traj.paths)}"
    )
    emit(args, text, wrote=wrote, paths=list(traj.paths), **plan)
    return 0


def cmd_sim(args: argparse.Namespace) -> int:
    """Serve the config's simulated gimbal on a pty (default) or TCP, until SIGINT/SIGTERM;
    ``--reset`` forgets the built-in simulator's remembered state instead."""
    if args.reset:
        path, existed = simstate.reset()
        text = f"forgot the simulator state ({path})" if existed else f"no state to forget ({path})"
        emit(args, text, state_file=str(path), removed=existed)
        return 0
    if args.tcp is not None and not 0 <= args.tcp <= 65535:
        shown = args.tcp if abs(args.tcp) < 10**9 else "(a number that long)"
        raise UsageError(f"--tcp {shown}: expected a TCP port number, 0 to 65535")
    import simulator  # only this command serves the simulator in a process of its own

    config = default_config_path() if args.config is None else gimbalctl.find_config(args.config)
    argv = ["--config", str(config)]
    argv += ["--tcp", str(args.tcp)] if args.tcp is not None else ["--pty"]
    argv += ["--factory"] if args.factory else []
    return simulator.main(argv, signal_status=True)  # Ctrl-C: 130, SIGTERM: 143


def cmd_demo(args: argparse.Namespace) -> int:
    """The demo tour with live progress and a summary: on a fresh in-process simulator (never
    the remembered one), or with ``--port`` on the servos there, like ``run tour``."""
    tour = load_waypoints(gimbalctl.find_config("tour"))
    if args.port not in (None, "sim"):  # real servos (or another process's simulator)
        with open_gimbal(args) as gimbal:
            traj = _plan(args, gimbal, list(tour.waypoints), tour.smooth)
            return _stream(args, gimbal, traj, "demo tour")
    with gimbalctl.open(args.config, port="sim", clock=args.clock) as gimbal:
        traj = _plan(args, gimbal, list(tour.waypoints), tour.smooth)
        code = _stream(args, gimbal, traj, "demo tour")
        if not args.json:
            goals = gimbal.simulated_goals()
            limits = gimbal.tick_limits
            outside = sum(not limits[sid][0] <= tick <= limits[sid][1] for sid, tick in goals)
            print(
                f"simulator: {len(goals)} goal positions received, {outside} outside the "
                "joint limits"
            )
    return code


def cmd_completion(args: argparse.Namespace) -> int:
    """Print the shell completion script, generated from the parser."""
    if args.json:
        raise UsageError("completion prints a shell script; --json does not apply")
    sys.stdout.write(script(build_parser(), args.shell))
    return 0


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
    "doctor": cmd_doctor,
    "setup": cmd_setup,
    "calibrate": cmd_calibrate,
    "completion": cmd_completion,
    "track": cmd_track,
    "jog": cmd_jog,
    "mavlink": cmd_mavlink,
    "ros2": cmd_ros2,
    "report": cmd_report,
}
