"""``gimbalctl status --watch [--rate HZ]``: a refreshing view of the gimbal until Ctrl-C.

Joints (deg), camera quaternion and yaw/pitch/roll, and per servo temperature, voltage,
Hardware Error Status (and torque, where the status reports it), redrawn in place with
``rich`` at ``--rate`` Hz (default 4). Ctrl-C ends the view (exit 0: ending it is the normal way
out; nothing moves). With ``--json``, one JSON document per refresh, one per line; when stdout
is not a terminal (``> file``, ``| head -3``), one plain line per refresh (:func:`watch_line`).
Every line is flushed as it is written, and a reader that leaves (``head``) ends the command
(the dispatcher's broken-pipe exit).

Owns :func:`add_watch_options`, :func:`cmd_watch` and :func:`status_table`. Imports only the
standard library at the top (the parser imports this module); the public API and ``rich`` when
the command runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = ["add_watch_options", "cmd_watch", "status_table", "watch_line"]


def add_watch_options(status: argparse.ArgumentParser) -> None:
    """Add ``--watch`` and ``--rate HZ`` to the ``status`` subcommand's parser."""
    status.add_argument("--watch", action="store_true", help="refresh the view until Ctrl-C")
    status.add_argument(
        "--rate", type=float, default=4.0, metavar="HZ", help="refresh rate of --watch (4 Hz)"
    )


def status_table(status: dict[str, Any], t: float) -> Any:
    """A ``rich`` table of one status snapshot (``GimbalStatus.as_dict()``) at ``t`` s."""
    from rich.table import Table

    table = Table(title=f"gimbalctl status  (t = {t:.1f} s, Ctrl-C to stop)", title_justify="left")
    table.add_column("joint")
    table.add_column("value (angles in deg)", justify="right")
    for name, angle in status["joints_deg"].items():
        table.add_row(name, f"{angle:8.3f}")
    q = ", ".join(f"{c:+.5f}" for c in status["quaternion_xyzw"])
    ypr = ", ".join(f"{a:.2f}" for a in status["ypr_deg"])
    table.add_row("quaternion (x, y, z, w)", q)
    table.add_row("yaw, pitch, roll (deg)", ypr)
    for sid, s in status["servos"].items():
        torque = s.get("torque")
        torque_text = "" if torque is None else f"  torque {'on' if torque else 'off'}"
        errors = ", ".join(s["errors"]) or "ok"
        style = "bold red" if s["errors"] else None
        table.add_row(
            f"servo {sid}",
            f"{s['temperature_c']:.0f} °C  {s['voltage_v']:.1f} V  {errors}{torque_text}",
            style=style,
        )
    return table


def watch_line(status: dict[str, Any], t: float) -> str:
    """One plain line of a status snapshot at ``t`` s (``--watch`` into a file or a pipe)."""
    joints = "  ".join(f"{n} {a:8.3f}°" for n, a in status["joints_deg"].items())
    faults = [
        f"{sid}: {', '.join(s['errors'])}" for sid, s in status["servos"].items() if s["errors"]
    ]
    return f"t {t:7.2f} s  {joints}  servos {'; '.join(faults) or 'ok'}"


def cmd_watch(args: argparse.Namespace) -> int:
    """Refresh the status view at ``args.rate`` Hz until Ctrl-C (then exit 0)."""
    from gimbalctl.cli.session import open_gimbal
    from gimbalctl.errors import UsageError

    if not (math.isfinite(args.rate) and 0.1 <= args.rate <= 50.0):
        raise UsageError(f"status --rate {args.rate:g}: expected 0.1 to 50 Hz")
    period = 1.0 / args.rate
    with open_gimbal(args) as gimbal:
        clock = gimbal.clock
        start = clock.now()
        try:
            if args.json or not sys.stdout.isatty():
                while True:
                    status = gimbal.status().as_dict()
                    t = clock.now() - start
                    line = json.dumps({"t": round(t, 3), **status}) if args.json else None
                    print(line or watch_line(status, t), flush=True)
                    clock.sleep(period)
            from rich.live import Live

            status = gimbal.status().as_dict()
            with Live(status_table(status, 0.0), auto_refresh=False) as live:
                while True:
                    clock.sleep(period)
                    status = gimbal.status().as_dict()
                    live.update(status_table(status, clock.now() - start), refresh=True)
        except KeyboardInterrupt:
            return 0
