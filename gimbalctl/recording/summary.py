"""Summarise a recording: what a person asks first about a run.

Duration, cycles (by source), late cycles, worst and RMS tracking error per joint, peak joint
speeds (commanded and measured) against their limits, the peak camera speed, the servos'
health extremes, faults and stops, and what the recorder dropped. Degrees at this edge (the
keys say so), seconds.

Definitions: a cycle is *late* when it started more than one control period after the
previous cycle was due (interval > 2 periods), not counting the first cycle of a move; the
tracking error of a cycle is its present angle minus the previous cycle's goal (the servos were
read right after the new goal was written); commanded speeds are differences of consecutive
samples over the control period (planned samples are uniform in plan time, whatever the loop's
jitter), measured speeds differences over :data:`MEASURED_LAG` cycles over the loop clock's
time (a one-tick step in one period would read as 8.8 deg/s); never across a move's start or a
pause (:func:`_segments`).

Owns :func:`summarise_recording` and :func:`camera_speed`. Imports the
:class:`~.reader.Recording` type and numpy only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gimbalctl.recording.reader import Recording
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["camera_speed", "joint_speeds", "summarise_recording"]


def _move_starts(rec: Recording) -> set[int]:
    """Indexes of the first cycle after each ``move_start`` event."""
    starts = [e["t"] for e in rec.events if e["kind"] == "move_start"]
    return {int(i) for i in np.searchsorted(rec.t, starts)}


#: Cycles apart that measured speeds are taken over (smooths the 1-tick quantisation).
MEASURED_LAG = 5
#: A pause in the cycles longer than this starts a new segment (no loop ran in between), s.
PAUSE_S = 0.5


def _segments(rec: Recording) -> np.ndarray:
    """(N,) segment number of every cycle: a new one at each move start and after a pause."""
    new = np.zeros(len(rec.t), bool)
    new[1:] = np.diff(rec.t) > PAUSE_S
    for i in _move_starts(rec):
        if 0 < i < len(rec.t):
            new[i] = True
    return np.cumsum(new)


def _lagged(rec: Recording, lag: int, nominal: bool) -> tuple[np.ndarray, np.ndarray, FloatArray]:
    """(i, j, dt): index pairs ``lag`` cycles apart in one segment and their time apart (s):
    ``lag`` control periods when ``nominal`` (commanded samples are uniform in plan time),
    else the loop clock's."""
    n = len(rec.t)
    if n <= lag:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    i = np.arange(n - lag)
    j = i + lag
    seg = _segments(rec)
    keep = seg[i] == seg[j]
    dt = np.full(len(i), lag / rec.rate_hz) if nominal else rec.t[j] - rec.t[i]
    keep &= dt > 0
    return i[keep], j[keep], dt[keep]


def joint_speeds(rec: Recording, which: str = "goal") -> tuple[FloatArray, FloatArray]:
    """(times s, (M, 3) joint speeds rad/s): commanded (``which="goal"``, between consecutive
    samples, at the control period) or measured (``"present"``, over :data:`MEASURED_LAG`
    cycles on the loop clock, where read)."""
    commanded = which == "goal"
    i, j, dt = _lagged(rec, 1 if commanded else MEASURED_LAG, commanded)
    values = rec.goal if commanded else rec.present
    speeds = (values[j] - values[i]) / dt[:, None]
    read = np.all(np.isfinite(speeds), axis=1)
    return rec.t[j][read], speeds[read]


def camera_speed(rec: Recording, which: str = "quat") -> tuple[FloatArray, FloatArray]:
    """(times s, camera angular speed rad/s): commanded (``which="goal_quat"``, consecutive
    samples at the control period) or measured (``"quat"``, over :data:`MEASURED_LAG` cycles on
    the loop clock)."""
    commanded = which == "goal_quat"
    i, j, dt = _lagged(rec, 1 if commanded else MEASURED_LAG, commanded)
    q = rec.goal_quat if commanded else rec.quat
    dots = np.abs(np.sum(q[j] * q[i], axis=1))
    return rec.t[j], 2.0 * np.arccos(np.clip(dots, 0.0, 1.0)) / dt


def _deg(values: FloatArray) -> list[float | None]:
    return [None if not math.isfinite(v) else round(math.degrees(v), 4) for v in values]


def _per_joint(rec: Recording, values: FloatArray) -> dict[str, float | None]:
    return dict(zip(rec.names, _deg(values), strict=True))


def summarise_recording(rec: Recording) -> dict[str, Any]:
    """A JSON-ready summary of ``rec`` (see the module docstring for the definitions)."""
    n = len(rec.t)
    starts = _move_starts(rec)
    intervals = np.diff(rec.t)
    late = sum(1 for i in range(1, n) if intervals[i - 1] > 2.0 / rec.rate_hz and i not in starts)
    error = rec.error[np.all(np.isfinite(rec.error), axis=1)]
    worst = np.abs(error).max(axis=0) if len(error) else np.full(3, np.nan)
    rms = np.sqrt(np.mean(error**2, axis=0)) if len(error) else np.full(3, np.nan)
    peak_cmd, peak_meas = (_peak(np.abs(joint_speeds(rec, w)[1]), 3) for w in ("goal", "present"))
    cam_peaks = np.array([_peak(camera_speed(rec, w)[1], 0) for w in ("goal_quat", "quat")])
    sources: dict[str, int] = {}
    for s in rec.source:
        sources[s] = sources.get(s, 0) + 1
    start = min([*rec.t[:1].tolist(), *[e["t"] for e in rec.events]], default=0.0)
    end = max([*rec.t[-1:].tolist(), *[e["t"] for e in rec.events]], default=0.0)
    return {
        "file": str(rec.path),
        "duration_s": round(end - start, 4),
        "cycles": n,
        "cycles_by_source": sources,
        "rate_hz": rec.rate_hz,
        "late_cycles": late,
        "moves": sum(1 for e in rec.events if e["kind"] == "move_start"),
        "tracking_error_deg": {
            "worst": _per_joint(rec, worst),
            "rms": _per_joint(rec, rms),
        },
        "peak_speed_deg_s": {
            "commanded": _per_joint(rec, peak_cmd),
            "measured": _per_joint(rec, peak_meas),
            "limit": _per_joint(rec, rec.max_speeds),
        },
        "peak_camera_speed_deg_s": dict(
            zip(("commanded", "measured"), _deg(cam_peaks), strict=True)
        ),
        "health": _health(rec),
        "faults": [
            {"t": round(e["t"], 4), "kind": e["kind"], "text": e["text"]}
            for e in rec.events
            if e["kind"] in ("fault", "stop", "watchdog", "limit")
        ],
        "events": len(rec.events),
        "dropped": int(rec.metadata.get("recording", {}).get("dropped", "0")),
        "channels": {
            topic: {"messages": rec.counts[topic], "schema": rec.schemas.get(topic, "")}
            for topic in sorted(rec.counts)
        },
    }


def _peak(values: FloatArray, width: int) -> Any:
    """Column maxima of ``values`` (NaN when there are none); a scalar when ``width`` is 0."""
    if width == 0:
        return float(values.max()) if len(values) else math.nan
    return values.max(axis=0) if len(values) else np.full(width, math.nan)


def _health(rec: Recording) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for read in rec.health:
        for servo in read["servos"]:
            s = out.setdefault(
                str(servo["id"]),
                {"max_temperature_c": -math.inf, "min_voltage_v": math.inf, "errors": []},
            )
            s["max_temperature_c"] = max(s["max_temperature_c"], servo["temperature_c"])
            s["min_voltage_v"] = min(s["min_voltage_v"], servo["voltage_v"])
            s["errors"] += [e for e in servo["errors"] if e not in s["errors"]]
    return out
