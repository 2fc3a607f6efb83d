"""Orientations as users write them (CLI flags, waypoint files) -> quaternions and waypoints.

One orientation is given by exactly one of these keys (degrees at this edge):

============== ======================================= =========================================
key            value                                   meaning
============== ======================================= =========================================
``ypr_deg``    ``[yaw, pitch, roll]``                  intrinsic ZYX: Rz(yaw) · Ry(pitch) · Rx(roll)
``quat``       ``[x, y, z, w]``                        quaternion, scalar last
``quat_wxyz``  ``[w, x, y, z]``                        quaternion, scalar first
``axis_angle`` ``{axis = [x, y, z], angle_deg = a}``   rotation by ``a`` about ``axis``
``look_at``    ``[x, y, z]``                           camera x axis toward this point, level
============== ======================================= =========================================

A waypoint file is TOML: optional top-level ``smooth`` (bool), then ``[[waypoint]]`` tables,
each with one orientation key and optionally ``hold_s`` (s), and ``duration_s`` (s) or
``speed_deg_s`` (camera speed, deg/s). Quaternions far from unit norm (> 1e-3) warn
:class:`~gimbalctl.errors.NonUnitQuaternionWarning` (usually a typo or the wrong order), then
are normalised. Every error names the file and key, e.g. ``tour.toml: waypoint[2].quat``.

Every number of an orientation is checked by the input boundary,
:mod:`gimbalctl.rotation.inputs` (count, finite, zero or non-unit quaternions, zero axes), the
same functions and wording as the API's and the CLI's; this module adds only the TOML types
and the keys. A ``look_at`` point is checked there and turned into an orientation by
:func:`gimbalctl.planning.lookat.look_at`.

Owns the orientation keys (:data:`ORIENTATION_KEYS`, :func:`orientation_from_spec`, also used
by the CLI's flags) and waypoint files (:func:`load_waypoints`); re-exports the boundary's
:func:`~gimbalctl.rotation.inputs.numbers` for the CLI (which imports only the public API and
the formats). Imports the TOML reader, the error tree, the rotation maths and its input
boundary, and planning's input types (``Waypoint``, look-at); must not import the driver, the
controller, ``Gimbal``, the CLI or the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from gimbalctl.errors import ConfigError, InputError
from gimbalctl.formats.tomlreader import TableReader, nearest, read_toml
from gimbalctl.planning.lookat import look_at
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation import inputs
from gimbalctl.rotation.inputs import numbers
from gimbalctl.rotation.quaternion import Quaternion

__all__ = [
    "ORIENTATION_KEYS",
    "WaypointFile",
    "load_waypoints",
    "numbers",
    "orientation_from_spec",
]

_T = TypeVar("_T")

ORIENTATION_KEYS = ("ypr_deg", "quat", "quat_wxyz", "axis_angle", "look_at")


@dataclass(frozen=True)
class WaypointFile:
    """A parsed waypoint file: ``waypoints`` in order and the ``smooth`` path flag."""

    source: str
    waypoints: tuple[Waypoint, ...]
    smooth: bool


def orientation_from_spec(kind: str, values: Sequence[float], where: str = "") -> Quaternion:
    """One orientation from a key of the table above and its numbers, checked by the input
    boundary (:mod:`gimbalctl.rotation.inputs`).

    Parameters
    ----------
    kind : str
        ``ypr_deg``, ``quat``, ``quat_wxyz``, ``axis_angle_deg`` (ax, ay, az, degrees) or
        ``look_at``.
    values : sequence of float
        The numbers, in the key's order; degrees for the ``_deg`` kinds, metres for look-at.
    where : str
        Where the value came from, for messages (e.g. ``"--quat"``).
    """
    if kind == "ypr_deg":
        return inputs.ypr(values, degrees=True, where=where)
    if kind == "quat":
        return inputs.quaternion(values, order="xyzw", where=where)
    if kind == "quat_wxyz":
        return inputs.quaternion(values, order="wxyz", where=where)
    if kind == "axis_angle_deg":
        v = numbers(values, 4, where=where, what="4 numbers (ax, ay, az, degrees)")
        return inputs.axis_angle(v[:3], v[3], degrees=True, where=where)
    if kind == "look_at":
        target = inputs.point(values, where=where)
        try:
            return look_at(target)
        except InputError as exc:
            raise InputError(f"{where}: {exc}" if where else str(exc)) from None
    raise InputError(f"{where}: unknown orientation kind {kind!r}")


MAX_HOLD_S = 3600.0  # a waypoint's hold, s
MAX_DURATION_S = 10_000.0  # a segment's duration, s (a plan holds at most 1,000,000 samples)


def _waypoint(t: TableReader, index: int) -> Waypoint:
    present = [k for k in ORIENTATION_KEYS if t.has(k)]
    if not present:  # a misspelt orientation key is the likely reason: name it
        others = ("hold_s", "duration_s", "speed_deg_s")
        for key in t.given():
            near = nearest(key, ORIENTATION_KEYS) if key not in others else None
            if near is not None:
                raise t.error(
                    key,
                    f"unknown key; did you mean {near!r}? (a waypoint takes exactly one of "
                    f"{', '.join(ORIENTATION_KEYS)})",
                )
    if len(present) != 1:
        raise t.error(
            present[1] if len(present) > 1 else "ypr_deg",
            f"give exactly one of {', '.join(ORIENTATION_KEYS)} (found {present or 'none'})",
        )
    key = present[0]
    where = f"{t.path}: {t.key(key)}"
    if key == "axis_angle":
        sub = t.table("axis_angle")
        axis = _checked(sub, "axis", lambda w: numbers(sub.array("axis"), 3, where=w))
        values = [*axis, sub.number("angle_deg")]
        sub.finish()
        orientation = _checked(t, key, lambda w: orientation_from_spec("axis_angle_deg", values, w))
        given = f"{{axis = {_listed(values[:3])}, angle_deg = {values[3]:g}}}"
    else:
        raw = t.array(key)
        orientation = _checked(t, key, lambda w: orientation_from_spec(key, raw, w))
        given = _listed([float(v) for v in raw])
    if t.has("duration_s") and t.has("speed_deg_s"):
        raise t.error("speed_deg_s", "give duration_s or speed_deg_s, not both")
    hold = t.number("hold_s", 0.0, low=0.0, high=MAX_HOLD_S, unit="s")
    duration = (
        t.number("duration_s", positive=True, high=MAX_DURATION_S, unit="s")
        if t.has("duration_s")
        else None
    )
    speed = (
        t.number("speed_deg_s", low=0.01, high=10_000.0, unit="deg/s")
        if t.has("speed_deg_s")
        else None
    )
    speed_rad = None if speed is None else math.radians(speed)
    if speed_rad == 0.0:  # a subnormal speed in deg/s underflows to 0 rad/s
        raise t.error("speed_deg_s", f"{speed!r} is too small to be a speed")
    t.finish()
    label = f"{where} = {given}"  # the file, the index and the value as written, for refusals
    return Waypoint(orientation, hold=hold, duration=duration, speed=speed_rad, label=label)


def _checked(t: TableReader, key: str, call: Callable[[str], _T]) -> _T:
    """``call(where)`` for the key ``key`` of ``t``; the boundary's InputError becomes a
    ConfigError naming the file and the key."""
    where = f"{t.path}: {t.key(key)}"
    try:
        return call(where)
    except InputError as exc:
        message = str(exc).removeprefix(f"{where}: ")
        raise ConfigError(message, path=t.path, key=t.key(key)) from None


def _listed(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def load_waypoints(path: str | Path) -> WaypointFile:
    """Read and validate a waypoint file (see the module docstring for its keys)."""
    source = str(path)
    top = TableReader(read_toml(path), source)
    smooth = top.boolean("smooth", False)
    waypoints = tuple(_waypoint(t, i) for i, t in enumerate(top.tables("waypoint")))
    top.finish()
    return WaypointFile(source, waypoints, smooth)
