"""Summarise a recording: what a person asks first about a run.

Duration, cycles (by source), late cycles, worst and RMS tracking error per joint, peak joint
speeds (commanded and measured) against their limits, the peak camera speed, the servos'
health extremes, faults and stops, and what the recorder dropped. Degrees at this edge (the
keys say so), seconds.

Definitions: a cycle is *late* when it started more than one control period after the
previous cycle was due (interval > 2 periods), not counting the first cycle of a move; the
tracking error of a cycle is its present angle minus the previous cycle's goal (the servos were
read right after the new goal was written); speeds are finite differences between consecutive
cycles of one move (gaps longer than 2 periods are not differentiated across).

Owns :func:`summarise_recording` and :func:`camera_speed`. Imports the
:class:`~.reader.Recording` type and numpy only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gimbalctl.recording.reader import Recording
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["camera_speed", "summarise_recording"]


def _move_starts(rec: Recording) -> set[int]:
    """Indexes of the first cycle after each ``move_start`` event."""
    starts = [e["t"] for e in rec.events if e["kind"] == "move_start"]
    return {int(i) for i in np.searchsorted(rec.t, starts)}


def _contiguous(rec: Recording) -> np.ndarray:
    """(N-1,) True where cycle i+1 follows cycle i within one move (no gap, no new move)."""
    if len(rec.t) < 2:
        return np.zeros(0, bool)
    ok = np.diff(rec.t) <= 2.0 / rec.rate_hz
    ok &= np.diff(rec.t) > 0
    for i in _move_starts(rec):
        if 0 < i < len(rec.t):
            ok[i - 1] = False
    return ok


def _rates(values: FloatArray, t: FloatArray, ok: np.ndarray) -> FloatArray:
    """Finite-difference rates of (N, k) ``values`` at the contiguous steps, (M, k)."""
    if len(t) < 2:
        return np.zeros((0, values.shape[1]))
    return (np.diff(values, axis=0) / np.diff(t)[:, None])[ok]


def camera_speed(rec: Recording) -> tuple[FloatArray, FloatArray]:
    """(times s, camera angular speed rad/s) of the measured orientation between cycles."""
    if len(rec.t) < 2:
        return np.zeros(0), np.zeros(0)
    dots = np.abs(np.sum(rec.quat[1:] * rec.quat[:-1], axis=1))
    angle = 2.0 * np.arccos(np.clip(dots, 0.0, 1.0))
    dt = np.diff(rec.t)
    speed = np.divide(angle, dt, out=np.full_like(angle, np.nan), where=dt > 0)
    speed[~_contiguous(rec)] = np.nan
    return rec.t[1:], speed


def _deg(values: FloatArray) -> list[float | None]:
    return [None if not math.isfinite(v) else round(math.degrees(v), 4) for v in values]


def _per_joint(rec: Recording, values: FloatArray) -> dict[str, float | None]:
    return dict(zip(rec.names, _deg(values), strict=True))


def summarise_recording(rec: Recording) -> dict[str, Any]:
    """A JSON-ready summary of ``rec`` (see the module docstring for the definitions)."""
    n = len(rec.t)
    ok = _contiguous(rec)
    starts = _move_starts(rec)
    intervals = np.diff(rec.t)
    late = sum(1 for i in range(1, n) if intervals[i - 1] > 2.0 / rec.rate_hz and i not in starts)
    error = rec.error[np.all(np.isfinite(rec.error), axis=1)]
    worst = np.abs(error).max(axis=0) if len(error) else np.full(3, np.nan)
    rms = np.sqrt(np.mean(error**2, axis=0)) if len(error) else np.full(3, np.nan)
    commanded = np.abs(_rates(rec.goal, rec.t, ok))
    read = np.all(np.isfinite(rec.present), axis=1)
    both = ok & read[1:] & read[:-1] if n > 1 else ok
    measured = np.abs(_rates(np.nan_to_num(rec.present), rec.t, both))
    peak_cmd = commanded.max(axis=0) if len(commanded) else np.full(3, np.nan)
    peak_meas = measured.max(axis=0) if len(measured) else np.full(3, np.nan)
    _, cam = camera_speed(rec)
    cam = cam[np.isfinite(cam)]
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
        "peak_camera_speed_deg_s": _deg(np.array([cam.max() if len(cam) else np.nan]))[0],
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
