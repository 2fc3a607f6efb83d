"""``gimbalctl report FILE.mcap [--plot FILE.png] [--json]``: what a recorded run did.

The file is read in one streaming pass (``scan_recording``) into the summary
(``Summariser``: duration, cycles, late cycles, worst and RMS tracking error per joint, peak
speeds against the limits, camera speed, health, faults, stops, channels) and, with
``--plot``, into :class:`PlotSeries`, which keeps at most :data:`MAX_POINTS` cycles (every
k-th, k doubling as the file goes on) and the waypoint and retarget times as bands; so memory
stays bounded whatever the file's length. The picture has, per joint, the commanded and the
present angle over time with the joint's limits (dotted) and the waypoints and retargets
(dashed lines, grey bands where they crowd), then the tracking error and the camera speed, in
the style of ``plan --plot``. Degrees, and seconds since the first cycle everywhere.

A cut or damaged recording is summarised up to the damage, with one warning line saying where
reading stopped (``warnings`` in ``--json``); a file that is not a recording, a wrong field or
an oversized chunk is one error line (exit 2). ``--json`` prints the common envelope
(:func:`gimbalctl.cli.output.emit`) with the summary under ``report``.

Owns :func:`add_parser`, :func:`cmd_report`, :func:`plot_recording`, :func:`summary_text`
and :class:`PlotSeries`. Imports only the standard library at the top (the parser imports this
module); the recording wing, :mod:`gimbalctl.cli.output` and :mod:`gimbalctl.cli.plotting`
when the command runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from gimbalctl import ReadInfo, Recording

    GimbalMeta = Any  # gimbalctl.recording's checked metadata and batches of cycles
    Cycles = Any

__all__ = ["MAX_POINTS", "PlotSeries", "add_parser", "cmd_report", "plot_recording", "summary_text"]

#: Cycles a plot keeps at most (more than a 10-inch figure can show).
MAX_POINTS = 20_000


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``report`` to the subcommands ``sub`` (an argparse subparsers action)."""
    report = sub.add_parser("report", help="summarise (and plot) a recorded run (MCAP)")
    report.add_argument("recording", metavar="FILE.mcap", help="a file written by --record")
    report.add_argument("--plot", metavar="FILE.png", help="commanded vs present, error, speed")
    report.add_argument(
        "--json", dest="report_json", action="store_true", help="print the summary as JSON"
    )
    return report


class _Both:
    """The reader's sink: the summary, and the plot when there is one."""

    def __init__(self, summary: Any, plot: PlotSeries | None) -> None:
        self.summary, self.plot = summary, plot

    def begin(self, meta: GimbalMeta) -> None:
        self.summary.begin(meta)
        if self.plot is not None:
            self.plot.begin(meta)

    def cycles(self, batch: Cycles) -> None:
        self.summary.cycles(batch)

    def event(self, event: dict[str, Any]) -> None:
        self.summary.event(event)
        if self.plot is not None:
            self.plot.event(event)

    def health(self, read: dict[str, Any]) -> None:
        self.summary.health(read)


def cmd_report(args: argparse.Namespace) -> int:
    """Read a recording, print its summary (text or JSON), optionally write the plot."""
    from gimbalctl import Summariser, scan_recording
    from gimbalctl.cli.output import emit
    from gimbalctl.cli.plotting import check_output

    if args.plot:
        check_output("--plot", args.plot, None)
    plot = PlotSeries() if args.plot else None
    summariser = Summariser(on_rows=None if plot is None else plot.rows)
    info = scan_recording(args.recording, _Both(summariser, plot))
    summary = summariser.result(info)
    stopped = info.stop_text()
    if stopped is not None:
        log = getattr(args, "warning_log", None)
        if isinstance(log, list):
            log.append(stopped)
    if plot is not None:
        summary["plot"] = plot.save(args.plot, info)
    args.json = bool(getattr(args, "json", False) or args.report_json)
    if stopped is not None and not args.json:
        print(f"warning: {stopped}", file=sys.stderr)
    emit(args, summary_text(summary), report=summary)
    return 0


def _joints(values: dict[str, float | None], fmt: str = "{:.3f}") -> str:
    return "  ".join(f"{n} {'-' if v is None else fmt.format(v)}" for n, v in values.items())


def _events(label: str, group: dict[str, Any]) -> list[str]:
    lines = [f"{label:<13}" + ("none" if not group["count"] else str(group["count"]))]
    lines += [f"  t = {e['t_s']:8.3f} s  {e['kind']}: {e['text']}" for e in group["listed"]]
    if group["count"] > len(group["listed"]):
        lines.append(f"  ... and {group['count'] - len(group['listed'])} more")
    return lines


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
        f"{s['retargets']} retargets, {s['events']} events, {s['dropped']} dropped",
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
    lines += _events("faults", s["faults"])
    lines += _events("stops", s["stops"])
    if s["limits"]["count"]:
        lines += _events("limits", s["limits"])
    lines.append(
        "channels     "
        + (
            ", ".join(f"{t} ({c['schema']}) {c['messages']}" for t, c in s["channels"].items())
            or "none"
        )
    )
    lines.append("times        s since the first cycle")
    return "\n".join(lines)


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


class PlotSeries:
    """The cycles a plot shows, at most :data:`MAX_POINTS` of them (every ``stride``-th; the
    stride doubles when they would be more), and the waypoint and retarget marks as bands."""

    def __init__(self) -> None:
        import numpy as np

        from gimbalctl.cli.plotting import Marks

        self.np = np
        self.meta: GimbalMeta | None = None
        self.marks = Marks()
        self.stride = 1
        self.parts: list[np.ndarray] = []  # (k, 13): index, t, goal 3, present 3, error 3, cam 2
        self.kept = 0
        self.total = 0

    def begin(self, meta: GimbalMeta) -> None:
        self.meta = meta

    def event(self, event: dict[str, Any]) -> None:
        if event["kind"] == "plan":
            for w in event["data"].get("waypoint_t", []):
                self.marks.add(event["t"] + w)
        elif event["kind"] == "retarget":
            self.marks.add(event["t"])

    def rows(self, batch: Cycles, commanded: np.ndarray, measured: np.ndarray) -> None:
        np = self.np
        n = len(batch.t)
        index = np.arange(batch.first, batch.first + n)
        keep = index % self.stride == 0
        self.total = batch.first + n
        block = np.column_stack(
            [index, batch.t, batch.goal, batch.present, batch.error, commanded, measured]
        )[keep]
        self.parts.append(block)
        self.kept += len(block)
        while self.kept > MAX_POINTS:
            self.stride *= 2
            whole = np.concatenate(self.parts)
            whole = whole[whole[:, 0] % self.stride == 0]
            self.parts, self.kept = [whole], len(whole)

    def save(self, path: str | Path, info: ReadInfo) -> str:
        """Draw and save the figure; returns the name written."""
        np = self.np
        from gimbalctl.cli.plotting import mark_bands, mark_limits, pyplot, save_figure

        meta = info.meta
        data = np.concatenate(self.parts) if self.parts else np.zeros((0, 13))
        t0 = float(data[0, 1]) if len(data) else 0.0
        t = data[:, 1] - t0
        span = float(t[-1] - t[0]) if len(t) > 1 else 1.0
        bands = [[a - t0, b - t0] for a, b in self.marks.merged(span)]
        plt = pyplot()
        n = len(meta.names)
        fig, axes = plt.subplots(n + 2, 1, figsize=(10, 3 * (n + 2)), sharex=True)
        fig.set_layout_engine("constrained")
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        lower, upper = np.degrees(meta.lower), np.degrees(meta.upper)
        for k, name in enumerate(meta.names):
            ax, color = axes[k], colors[k % len(colors)]
            ax.plot(t, np.degrees(data[:, 2 + k]), color=color, linewidth=1.5, label="commanded")
            ax.plot(
                t,
                np.degrees(data[:, 5 + k]),
                color="black",
                linewidth=0.8,
                alpha=0.7,
                label="present (read back)",
            )
            mark_limits(ax, lower[k], upper[k], color)
            mark_bands(ax, bands)
            ax.set(ylabel=f"{name} (deg)", title=f"{name}: commanded vs present (dotted: limits)")
        ax_e = axes[n]
        for k, name in enumerate(meta.names):
            ax_e.plot(t, np.degrees(data[:, 8 + k]), color=colors[k % len(colors)], label=name)
        mark_bands(ax_e, bands)
        ax_e.set(ylabel="error (deg)", title="tracking error: present - previous goal")
        ax_s = axes[n + 1]
        for col, label, style in ((11, "commanded", "-"), (12, "measured", ":")):
            ax_s.plot(t, np.degrees(data[:, col]), linestyle=style, label=label)
        mark_bands(ax_s, bands)
        ax_s.set(
            xlabel="t (s) since the first cycle",
            ylabel="camera speed (deg/s)",
            title="camera angular speed",
        )
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize="small")
        shown = "" if self.stride == 1 else f", every {self.stride}th shown"
        cut = "" if info.complete else " (read up to the damage)"
        fig.suptitle(
            f"{info.path.name}: {self.total} cycles at {meta.rate_hz:g} Hz{shown}{cut}"
        )
        return save_figure(plt, fig, path)


def plot_recording(rec: Recording, path: str | Path) -> str:
    """Save a PNG of a recording read whole (``read_recording``): per joint commanded vs
    present angle (limits dotted, waypoints dashed or banded), the tracking error per joint,
    and the camera speed (commanded and measured). Degrees, s. Returns the name written."""
    from gimbalctl import Summariser

    if rec.info is None:
        raise ValueError("a Recording without its ReadInfo (use read_recording)")
    plot = PlotSeries()
    summary = Summariser(on_rows=plot.rows)
    summary.begin(rec.info.meta)
    plot.begin(rec.info.meta)
    for event in rec.events:
        plot.event(event)
    summary.cycles(rec.batch())
    return plot.save(path, rec.info)
