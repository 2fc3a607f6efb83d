"""Write a planned trajectory as CSV, or plot it (matplotlib, the optional ``plot`` extra).

The plot shows the joint angles with their limits and the waypoint times, the joint speeds
against their limits, and the camera path (the direction of the camera's x axis as azimuth and
elevation). Degrees in both outputs. The style helpers (:func:`pyplot`, :func:`mark_limits`,
:func:`mark_waypoints`, :func:`save_figure`) are shared with ``gimbalctl report --plot``, which
also thins its waypoint and retarget marks into bands (:class:`Marks`, :func:`mark_bands`).
:func:`check_output` validates a ``--csv``/``--plot`` argument before anything is planned (a
directory, a missing parent directory or an unknown image format is a usage error); ``-``
means stdout. The writers return the name they wrote, for the ``wrote FILE`` line.

Owns ``gimbalctl plan``'s ``--csv`` and ``--plot`` outputs; it stays in the CLI (not in
:mod:`gimbalctl.formats`, which reads files) because its messages name those flags and it is a
presentation of a plan, not a file format gimbalctl reads back. Uses the public API only
(``gimbalctl.Quaternion``, ``gimbalctl.Trajectory``) and :mod:`gimbalctl.errors`; matplotlib is
imported only when a plot is asked for.
"""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gimbalctl import Quaternion, Trajectory
from gimbalctl.errors import InputError, UsageError

__all__ = [
    "STDOUT",
    "Marks",
    "camera_direction",
    "check_output",
    "mark_bands",
    "mark_limits",
    "mark_waypoints",
    "merge_bands",
    "plot_formats",
    "plot_trajectory",
    "pyplot",
    "save_figure",
    "waypoint_times",
    "write_csv",
]

STDOUT = "-"


def pyplot(flag: str = "--plot") -> Any:
    """``matplotlib.pyplot`` on the Agg backend; UsageError naming ``flag`` if absent."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UsageError(f"{flag} needs matplotlib: pip install 'gimbalctl[plot]'") from None
    return plt


def plot_formats() -> list[str]:
    """The file suffixes (without the dot) matplotlib's Agg canvas can save."""
    pyplot()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return sorted(FigureCanvasAgg.get_supported_filetypes())


def check_output(flag: str, value: str, formats: Sequence[str] | None) -> str:
    """``value`` of ``flag`` if it can be written: ``-`` (stdout), or a file in an existing
    directory; with ``formats`` None, the file's suffix must be an image format matplotlib
    saves. Raises UsageError naming the flag otherwise."""
    if value == STDOUT:
        return value
    path = Path(value)
    if path.is_dir():
        raise UsageError(f"{flag} {value}: is a directory; give a file name in it")
    parent = path.parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {value}: the directory {str(parent)!r} does not exist")
    if formats is None:
        known = plot_formats()
        suffix = path.suffix.lower().removeprefix(".")
        if suffix not in known:
            what = f"unknown image format {suffix!r}" if suffix else "no file suffix"
            names = ", ".join(f".{k}" for k in known)
            raise UsageError(f"{flag} {value}: {what}; use one of {names}")
    return value


def mark_limits(ax: Any, lower_deg: float, upper_deg: float, color: Any) -> None:
    """Dotted horizontal lines at a joint's limits (deg); none for an unbounded side."""
    for value in (lower_deg, upper_deg):
        if np.isfinite(value):
            ax.axhline(value, color=color, linestyle=":", linewidth=1)


def mark_waypoints(ax: Any, times: Sequence[float]) -> None:
    """Thin dashed grey vertical lines at the waypoint (or live target) times, s."""
    for i, t in enumerate(times):
        ax.axvline(
            t,
            color="0.6",
            linestyle="--",
            linewidth=0.8,
            label="waypoint / target" if i == 0 else None,
        )


def save_figure(plt: Any, fig: Any, path: str | Path, flag: str = "--plot") -> str:
    """Save ``fig`` at ``path`` in the format of its suffix (PNG to stdout for ``-``) and close
    it; returns the name written. InputError naming ``flag`` on failure."""
    try:
        if str(path) == STDOUT:
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=100)
            sys.stdout.buffer.write(buffer.getvalue())
            sys.stdout.flush()
            return "<stdout>"
        fig.savefig(path, dpi=100)
    except OSError as exc:
        raise InputError(f"{flag} {path}: cannot write: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return str(path)


def waypoint_times(traj: Trajectory) -> list[float]:
    """The times (s) at which ``traj`` reaches (the end of) each of its waypoints."""
    index = traj.waypoint
    ends = [*np.flatnonzero(np.diff(index) != 0).tolist(), len(index) - 1]
    return [float(traj.t[i]) for i in ends]


def camera_direction(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation (deg) of the camera's x axis at every sample."""
    x_axis = Quaternion.from_xyzw(traj.quaternions).rotate(np.array([1.0, 0.0, 0.0]))
    azimuth = np.degrees(np.arctan2(x_axis[:, 1], x_axis[:, 0]))
    elevation = np.degrees(np.arcsin(np.clip(x_axis[:, 2], -1.0, 1.0)))
    return azimuth, elevation


def write_csv(traj: Trajectory, path: str | Path) -> str:
    """One row per sample: t (s), quaternion x, y, z, w, joint angles and speeds (deg, deg/s),
    to ``path`` or stdout (``-``); returns the name written."""
    names = traj.geometry.names
    header = ["t_s", "qx", "qy", "qz", "qw"]
    header += [f"{n}_deg" for n in names] + [f"{n}_deg_s" for n in names]
    rows = np.column_stack(
        [traj.t, traj.quaternions, np.degrees(traj.joints), np.degrees(traj.velocities)]
    )
    if str(path) == STDOUT:
        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(np.round(rows, 9).tolist())
        sys.stdout.flush()
        return "<stdout>"
    try:
        with Path(path).open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows(np.round(rows, 9).tolist())
    except OSError as exc:
        raise InputError(f"--csv {path}: cannot write: {exc.strerror or exc}") from None
    return str(path)


def plot_trajectory(traj: Trajectory, path: str | Path) -> str:
    """Save a plot of joint angles (limits and waypoints marked), joint speeds with their
    limits, and the camera path, in the format of the file's suffix (PNG to stdout for ``-``);
    returns the name written."""
    plt = pyplot()
    names, limits = traj.geometry.names, np.degrees(traj.geometry.max_speeds)
    lower, upper = np.degrees(traj.geometry.lower), np.degrees(traj.geometry.upper)
    fig, (ax_q, ax_v, ax_c) = plt.subplots(3, 1, figsize=(9, 10), constrained_layout=True)
    for k, name in enumerate(names):
        (line,) = ax_q.plot(traj.t, np.degrees(traj.joints[:, k]), label=name)
        mark_limits(ax_q, lower[k], upper[k], line.get_color())
        ax_v.plot(traj.t, np.degrees(traj.velocities[:, k]), color=line.get_color(), label=name)
        for sign in (1, -1):
            ax_v.axhline(sign * limits[k], color=line.get_color(), linestyle=":", linewidth=1)
    mark_waypoints(ax_q, waypoint_times(traj))
    ax_q.set(ylabel="joint angle (deg)", title="joint angles (dotted: limits, dashed: waypoints)")
    ax_v.set(xlabel="t (s)", ylabel="joint speed (deg/s)", title="joint speeds (dotted: limits)")
    azimuth, elevation = camera_direction(traj)
    ax_c.plot(azimuth, elevation, ".-", markersize=2)
    ax_c.set(xlabel="azimuth (deg)", ylabel="elevation (deg)", title="camera x axis direction")
    for ax in (ax_q, ax_v):
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    ax_c.grid(True, alpha=0.3)
    return save_figure(plt, fig, path)


#: Marks closer than this fraction of the time axis merge into one band (about 1 mm of a
#: 10-inch axis: closer lines are a grey curtain, not marks).
MARK_MERGE = 1.0 / 100.0
#: Bands kept while reading, at most (closer ones merge as more come).
MAX_BANDS = 4096


class Marks:
    """Times to mark on a plot (waypoints, retargets), kept as at most :data:`MAX_BANDS`
    bands ``[start, end]`` (s): a time close to the last band extends it, so a retarget every
    cycle for an hour costs a few kB, not a list of every time."""

    def __init__(self) -> None:
        self.bands: list[list[float]] = []
        self.gap = 0.0

    def add(self, t: float) -> None:
        """One more time, s (in any order: a time before the last band is merged in order)."""
        bands = self.bands
        if bands and bands[-1][0] - self.gap <= t <= bands[-1][1] + self.gap:
            bands[-1][0], bands[-1][1] = min(bands[-1][0], t), max(bands[-1][1], t)
        else:
            bands.append([t, t])
            if len(bands) > MAX_BANDS:
                self.gap = max(2.0 * self.gap, 1e-3)
                self.bands = merge_bands(bands, self.gap)

    def merged(self, span: float) -> list[list[float]]:
        """The bands merged to what a reader can tell apart on an axis ``span`` s wide."""
        return merge_bands(self.bands, max(self.gap, span * MARK_MERGE))


def merge_bands(bands: Sequence[Sequence[float]], gap: float) -> list[list[float]]:
    """``bands`` (``[start, end]``, s) sorted, with those less than ``gap`` s apart merged."""
    out: list[list[float]] = []
    for a, b in sorted((float(a), float(b)) for a, b in bands):
        if out and a - out[-1][1] <= gap:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def mark_bands(ax: Any, bands: Sequence[Sequence[float]], label: str = "waypoint / target") -> None:
    """A thin dashed grey line per lone mark, a light grey band per run of close marks (s)."""
    for i, (a, b) in enumerate(bands):
        name = label if i == 0 else None
        if b > a:
            ax.axvspan(a, b, color="0.6", alpha=0.15, linewidth=0, label=name)
        else:
            ax.axvline(a, color="0.6", linestyle="--", linewidth=0.8, label=name)
