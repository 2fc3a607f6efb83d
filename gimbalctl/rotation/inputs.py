"""The input boundary for orientations: what a user hands gimbalctl, checked once, here.

Every front end turns orientations and rates through these functions: the API
(``Gimbal.move_to``, live control's ``set_target``/``set_rate``), the waypoint files and the
CLI's flags (through :func:`gimbalctl.formats.waypoints.orientation_from_spec`). Each check has
one wording, whoever calls it, and every message starts with ``where`` (the argument, the flag
as typed, or the file and key):

- count and shape: ``{where}: expected {what}, got N numbers: {values!r}`` (a flat sequence of
  the wrong length) or ``{where}: expected {what}, got {values!r}`` (anything else);
- finite: ``{where}: numbers must be finite, got [...]``;
- radians beyond one turn (2π rad, or 2π rad/s for rates) are refused with a hint to pass
  ``degrees=True``: ``(0, 120, 0)`` meant as degrees would otherwise be read as 120 rad and
  silently land at pitch 35.5°; degrees are never refused for their size;
- quaternions: zero norm refused, far from unit norm (> 1e-3) warned
  (:class:`~gimbalctl.errors.NonUnitQuaternionWarning`) and normalised
  (:meth:`Quaternion.from_user`).

Orientations are a :class:`Quaternion`, or (yaw, pitch, roll) of intrinsic ZYX (R = Rz(yaw) ·
Ry(pitch) · Rx(roll)), in rad, or deg with ``degrees=True``; quaternion components (x, y, z, w)
or, by name, (w, x, y, z); an axis and an angle. A point to look at is checked here
(:func:`point`) and turned into an orientation by :func:`gimbalctl.planning.lookat.look_at`:
that needs the planning wing, which the rotation maths must not import.

:func:`as_quaternion` and :func:`as_xyzw` are on the live control hot path (``set_target`` every
cycle): a tuple or list of three plain numbers skips numpy.

Owns :func:`as_quaternion`, :func:`as_xyzw`, :func:`angular_velocity`, :func:`numbers`,
:func:`ypr`, :func:`quaternion`, :func:`axis_angle` and :func:`point`. Imports the error tree,
:mod:`.euler` and :mod:`.quaternion`; must not import ``planning/``, the driver, the file
formats, the CLI or anything above the rotation maths.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.errors import InputError
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.euler import euler_to_quat_one
from gimbalctl.rotation.quaternion import Quaternion, wrap_trusted

__all__ = [
    "angular_velocity",
    "as_quaternion",
    "as_xyzw",
    "axis_angle",
    "numbers",
    "point",
    "quaternion",
    "ypr",
]

_TURN = 2.0 * math.pi


_PLAIN = (float, int, np.float64)
"""Exact types a (yaw, pitch, roll) tuple or list may hold for the fast path of
:func:`_three_floats` (``float()`` of each is what ``np.asarray(..., dtype=float)`` gives)."""


def numbers(values: ArrayLike, count: int, *, where: str, what: str = "") -> list[float]:
    """Exactly ``count`` finite numbers as floats (``what`` names them in the message; default
    ``"{count} numbers"``). Raises InputError naming ``where`` for a wrong count or shape, a
    value that is no number, or a non-finite number."""
    floats: list[float] = _array(values, count, where, what or f"{count} numbers").tolist()
    return floats


def _array(values: ArrayLike, count: int, where: str, what: str) -> FloatArray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected {what}, got {values!r}") from None
    except OverflowError:  # an int beyond the float range (TOML integers have no size limit)
        raise InputError(f"{where}: expected {what}, got a number beyond the float range") from None
    if array.shape != (count,):
        got = f"{array.size} number{'s' * (array.size != 1)}: " if array.ndim == 1 else ""
        raise InputError(f"{where}: expected {what}, got {got}{values!r}")
    _finite(array.tolist(), where)
    return array


def _finite(values: list[float], where: str) -> None:
    if not all(math.isfinite(v) for v in values):  # floats: cheaper than np.isfinite + np.all
        raise InputError(f"{where}: numbers must be finite, got {values!r}")


def _three_floats(values: ArrayLike, where: str, what: str) -> list[float]:
    """:func:`_array` of 3 as a list of floats; a tuple or list of 3 plain numbers skips numpy."""
    if isinstance(values, tuple | list) and len(values) == 3:
        a, b, c = values
        if type(a) in _PLAIN and type(b) in _PLAIN and type(c) in _PLAIN:
            try:  # free unless raised (zero-cost exceptions)
                floats = [float(a), float(b), float(c)]
            except OverflowError:  # an int beyond the float range: _array's message
                return _array(values, 3, where, what).tolist()
            a, b, c = floats
            if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
                raise InputError(f"{where}: numbers must be finite, got {floats!r}")
            return floats
    floats = _array(values, 3, where, what).tolist()
    return floats


def as_quaternion(
    orientation: Quaternion | ArrayLike, *, degrees: bool = False, where: str = "orientation"
) -> Quaternion:
    """A :class:`Quaternion` as is, or (yaw, pitch, roll) (rad, or deg with ``degrees``) of
    intrinsic ZYX as a Quaternion. Raises InputError naming ``where`` for a wrong shape, a
    non-finite number, or radians beyond one turn."""
    if isinstance(orientation, Quaternion):
        return _single(orientation, where)
    # = Quaternion.from_euler("ZYX", values, degrees=degrees), without its array set-up
    return wrap_trusted(np.array(_ypr_xyzw(orientation, degrees, where, _EITHER)))


def as_xyzw(
    orientation: Quaternion | ArrayLike, *, degrees: bool = False, where: str = "orientation"
) -> list[float]:
    """The components (x, y, z, w) of :func:`as_quaternion` ``(orientation)`` as 4 floats (the
    same numbers and checks, without building the Quaternion of a yaw, pitch, roll)."""
    if isinstance(orientation, Quaternion):
        xyzw: list[float] = _single(orientation, where).as_xyzw().tolist()
        return xyzw
    return list(_ypr_xyzw(orientation, degrees, where, _EITHER))


def ypr(values: ArrayLike, *, degrees: bool = False, where: str = "ypr") -> Quaternion:
    """(yaw, pitch, roll) of intrinsic ZYX (rad, or deg with ``degrees``) as a Quaternion: the
    numbers and checks of :func:`as_quaternion`, for a front end that takes angles only."""
    return wrap_trusted(np.array(_ypr_xyzw(values, degrees, where, _ANGLES)))


# what a (yaw, pitch, roll) parser expects, in rad and in deg (indexed by ``degrees``)
_EITHER = ("a Quaternion or (yaw, pitch, roll) in rad", "a Quaternion or (yaw, pitch, roll) in deg")
_ANGLES = ("(yaw, pitch, roll) in rad", "(yaw, pitch, roll) in deg")


def _single(orientation: Quaternion, where: str) -> Quaternion:
    if not orientation.single:
        raise InputError(f"{where}: expected one orientation, got {len(orientation)}")
    return orientation


def _ypr_xyzw(
    orientation: ArrayLike, degrees: bool, where: str, what: tuple[str, str]
) -> tuple[float, float, float, float]:
    values = _three_floats(orientation, where, what[degrees])
    if not degrees and any(abs(v) > _TURN for v in values):
        raise InputError(
            f"{where}: (yaw, pitch, roll) = {values!r} rad is beyond one turn "
            "(2π rad); angles are radians: pass degrees=True to give degrees"
        )
    return euler_to_quat_one("ZYX", values, degrees)


def quaternion(values: ArrayLike, *, order: str = "xyzw", where: str = "quaternion") -> Quaternion:
    """Four components in ``order`` (``"xyzw"`` or ``"wxyz"``) as a unit Quaternion: refused
    when not 4 finite numbers or zero; warned when far from unit norm, then normalised."""
    return Quaternion.from_user(numbers(values, 4, where=where), order=order, where=where)


def axis_angle(
    axis: ArrayLike, angle: float, *, degrees: bool = False, where: str = "axis_angle"
) -> Quaternion:
    """The rotation by ``angle`` (rad, or deg with ``degrees``) about ``axis`` (3 numbers, not
    normalised): refused for a zero axis, a non-finite number, or radians beyond one turn."""
    v = numbers(axis, 3, where=where, what="an axis of 3 numbers")
    a = numbers([angle], 1, where=where, what="one angle")[0]
    vector = np.asarray(v)
    if not np.linalg.norm(vector) > 0:
        raise InputError(f"{where}: the axis {v} has zero length")
    if not degrees and abs(a) > _TURN:
        raise InputError(
            f"{where}: angle {a!r} rad is beyond one turn (2π rad); angles are radians: "
            "pass degrees=True to give degrees"
        )
    return Quaternion.from_axis_angle(vector, math.radians(a) if degrees else a)


def point(values: ArrayLike, *, where: str = "point") -> FloatArray:
    """A point (x, y, z) to look at, as a float64 array (3,): refused unless 3 finite numbers.
    :func:`gimbalctl.planning.lookat.look_at` turns it into an orientation."""
    return _array(values, 3, where, "a point (x, y, z)")


def angular_velocity(
    value: ArrayLike, *, degrees: bool = False, where: str = "angular_velocity"
) -> FloatArray:
    """Three rates as rad/s (given in deg/s with ``degrees``). Raises InputError for a wrong
    shape, a non-finite number, or more than one turn per second given in rad/s."""
    unit = "deg/s" if degrees else "rad/s"
    omega = _array(value, 3, where, f"(wx, wy, wz) in {unit}")
    if degrees:
        return np.radians(omega)
    if np.any(np.abs(omega) > _TURN):
        raise InputError(
            f"{where}: {omega.tolist()!r} rad/s is beyond one turn per second; rates are "
            "rad/s: pass degrees=True to give deg/s"
        )
    return omega
