"""``gimbalctl report FILE.mcap [--plot FILE.png] [--json]``: what a recorded run did.

The summary (duration, cycles, late cycles, worst and RMS tracking error per joint, peak speeds
against the limits, camera speed, health, faults, channels) comes from
``gimbalctl.summarise_recording``; the picture has, per joint, the commanded and the present
angle over time with the joint's limits (dotted) and the waypoint times (dashed), then the
tracking error and the camera speed, in the style of ``plan --plot``. Degrees and seconds.

Owns :func:`add_parser`, :func:`cmd_report` and :func:`plot_recording`. Imports only the
standard library at the top (the parser imports this module); the public API
(``gimbalctl.read_recording``, ``summarise_recording``, ``Recording``) and
:mod:`gimbalctl.cli.plotting` when the command runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gimbalctl import Recording

__all__ = ["add_parser", "cmd_report", "plot_recording", "summary_text"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``report`` to the subcommands ``sub`` (an argparse subparsers action)."""
    report = sub.add_parser("report", help="summarise (and plot) a recorded run (MCAP)")
    report.add_argument("recording", metavar="FILE.mcap", help="a file written by --record")
    report.add_argument("--plot", metavar="FILE.png", help="commanded vs present, error, speed")
    report.add_argument(
        "--json", dest="report_json", action="store_true", help="print the summary as JSON"
    )
    return report


def cmd_report(args: argparse.Namespace) -> int:
    """Read a recording, print its summary (text or JSON), optionally write the plot."""
    import gimbalctl

    recording = gimbalctl.read_recording(args.recording)
    summary = gimbalctl.summarise_recording(recording)
    if args.plot:
        plot_recording(recording, args.plot)
        summary["plot"] = str(args.plot)
    if args.json or args.report_json:
        print(json.dumps({"ok": True, "report": summary}, indent=2))
    else:
        print(summary_text(summary))
    return 0


def _joints(values: dict[str, float | None], fmt: str = "{:.3f}") -> str:
    return "  ".join(f"{n} {'-' if v is None else fmt.format(v)}" for n, v in values.items())


def summary_text(s: dict[str, Any]) -> str:
    """The human rendering of a summary from ``gimbalctl.summarise_recording``."""
    sources = ", ".join(f"{k} {v}" for k, v in s["cycles_by_source"].items()) or "none"
    speed = s["peak_speed_deg_s"]
    peaks = "  ".join(
        f"{n} {_num(speed['commanded'][n])} / {_num(speed['measured'][n])} / "
        f"{_num(speed['limit'][n])}"
        for n in speed["limit"]
    )
    lines = [
        f"{s['file']}: {s['duration_s']:.3f} s, {s['cycles']} cycles ({sources}) at "
        f"{s['rate_hz']:g} Hz, {s['late_cycles']} late, {s['moves']} moves, "
        f"{s['events']} events, {s['dropped']} dropped",
        f"tracking error worst (deg)   {_joints(s['tracking_error_deg']['worst'])}",
        f"tracking error RMS (deg)     {_joints(s['tracking_error_deg']['rms'])}",
        f"peak speed (deg/s) commanded / measured / limit:  {peaks}",
        "peak camera speed (deg/s)    commanded "
        f"{_num(s['peak_camera_speed_deg_s']['commanded'])}, measured "
        f"{_num(s['peak_camera_speed_deg_s']['measured'])}",
    ]
    for sid, h in s["health"].items():
        lines.append(
            f"servo {sid:>3}   max {h['max_temperature_c']:.0f} °C  min {h['min_voltage_v']:.1f} V"
            f"  {', '.join(h['errors']) or 'ok'}"
        )
    faults = s["faults"]
    lines.append("faults       " + ("none" if not faults else f"{len(faults)}"))
    lines += [f"  t = {f['t']:8.3f} s  {f['kind']}: {f['text']}" for f in faults]
    lines.append(
        "channels     "
        + (
            ", ".join(f"{t} ({c['schema']}) {c['messages']}" for t, c in s["channels"].items())
            or "none"
        )
    )
    return "\n".join(lines)


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def plot_recording(rec: Recording, path: str | Path) -> None:
    """Save a PNG: per joint commanded vs present angle (limits dotted, waypoints dashed), the
    tracking error per joint, and the camera speed (commanded and measured). Degrees, s."""
    import numpy as np

    import gimbalctl
    from gimbalctl.cli.plotting import mark_limits, mark_waypoints, pyplot, save_figure

    plt = pyplot()
    t0 = float(rec.t[0]) if len(rec.t) else 0.0
    t = rec.t - t0
    waypoints = [w - t0 for w in rec.waypoint_times]
    n = len(rec.names)
    fig, axes = plt.subplots(n + 2, 1, figsize=(10, 3 * (n + 2)), sharex=True)
    fig.set_layout_engine("constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    lower, upper = np.degrees(rec.lower), np.degrees(rec.upper)
    for k, name in enumerate(rec.names):
        ax, color = axes[k], colors[k % len(colors)]
        ax.plot(t, np.degrees(rec.goal[:, k]), color=color, linewidth=1.5, label="commanded")
        ax.plot(
            t,
            np.degrees(rec.present[:, k]),
            color="black",
            linewidth=0.8,
            linestyle="-",
            alpha=0.7,
            label="present (read back)",
        )
        mark_limits(ax, lower[k], upper[k], color)
        mark_waypoints(ax, waypoints)
        ax.set(ylabel=f"{name} (deg)", title=f"{name}: commanded vs present (dotted: limits)")
    ax_e = axes[n]
    for k, name in enumerate(rec.names):
        ax_e.plot(t, np.degrees(rec.error[:, k]), color=colors[k % len(colors)], label=name)
    mark_waypoints(ax_e, waypoints)
    ax_e.set(ylabel="error (deg)", title="tracking error: present - previous goal")
    ax_s = axes[n + 1]
    for which, label, style in (("goal_quat", "commanded", "-"), ("quat", "measured", ":")):
        ts, speed = gimbalctl.camera_speed(rec, which)
        ax_s.plot(ts - t0, np.degrees(speed), linestyle=style, label=label)
    mark_waypoints(ax_s, waypoints)
    ax_s.set(
        xlabel="t (s) since the first cycle",
        ylabel="camera speed (deg/s)",
        title="camera angular speed",
    )
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(f"{rec.path.name}: {len(rec.t)} cycles at {rec.rate_hz:g} Hz")
    save_figure(plt, fig, path)
