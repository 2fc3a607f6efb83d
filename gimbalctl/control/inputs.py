"""What a caller hands live control (and ``Gimbal.move_to``), checked at the call.

- Orientations: a :class:`Quaternion`, or (yaw, pitch, roll) of intrinsic ZYX, in rad (or in
  degrees with ``degrees=True``). Radians whose magnitude is beyond one turn are refused with a
  message suggesting ``degrees=True``: ``(0, 120, 0)`` meant as degrees would otherwise be
  read as 120 rad and silently land at pitch 35.5°.
- Angular velocities: three numbers, rad/s (deg/s with ``degrees=True``), refused beyond one
  turn per second in rad/s for the same reason; in the camera or the base frame.
- Joint rates of an angular velocity at given joints (:func:`joint_rates`), scaled down
  uniformly (direction kept) so that no joint exceeds its speed limit: a joystick at full
  deflection turns at the fastest speed the joints allow.

Owns :func:`as_quaternion`, :func:`as_xyzw`, :func:`angular_velocity`, :func:`joint_rates` and
:data:`FRAMES`. Imports the rotation maths, the planning geometry, kinematics and Jacobian,
and the error tree; no bus, no clock.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from gimbalctl.errors import InputError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.kinematics import fk
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.euler import euler_to_quat_one
from gimbalctl.rotation.quaternion import Quaternion, wrap_trusted

__all__ = ["FRAMES", "angular_velocity", "as_quaternion", "as_xyzw", "joint_rates"]

FRAMES = ("camera", "base")
"""The frames an angular velocity may be given in."""

_TURN = 2.0 * math.pi


_PLAIN = (float, int, np.float64)
"""Exact types a (yaw, pitch, roll) tuple or list may hold for the fast path of
:func:`_three_floats` (``float()`` of each is what ``np.asarray(..., dtype=float)`` gives)."""


def _three(values: ArrayLike, where: str, what: str) -> FloatArray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected {what}, got {values!r}") from None
    if array.shape != (3,):
        raise InputError(f"{where}: expected {what}, got {values!r}")
    _finite(array.tolist(), where)
    return array


def _finite(values: list[float], where: str) -> None:
    if not all(math.isfinite(v) for v in values):  # floats: cheaper than np.isfinite + np.all
        raise InputError(f"{where}: numbers must be finite, got {values!r}")


def _three_floats(values: ArrayLike, where: str, what: str) -> list[float]:
    """:func:`_three` as a list of 3 floats; a tuple or list of 3 plain numbers skips numpy."""
    if isinstance(values, tuple | list) and len(values) == 3:
        a, b, c = values
        if type(a) in _PLAIN and type(b) in _PLAIN and type(c) in _PLAIN:
            floats = [float(a), float(b), float(c)]
            a, b, c = floats
            if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
                raise InputError(f"{where}: numbers must be finite, got {floats!r}")
            return floats
    floats = _three(values, where, what).tolist()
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
    return wrap_trusted(np.array(_ypr_xyzw(orientation, degrees, where)))


def as_xyzw(
    orientation: Quaternion | ArrayLike, *, degrees: bool = False, where: str = "orientation"
) -> list[float]:
    """The components (x, y, z, w) of :func:`as_quaternion` ``(orientation)`` as 4 floats (the
    same numbers and checks, without building the Quaternion of a yaw, pitch, roll)."""
    if isinstance(orientation, Quaternion):
        xyzw: list[float] = _single(orientation, where).as_xyzw().tolist()
        return xyzw
    return list(_ypr_xyzw(orientation, degrees, where))


def _single(orientation: Quaternion, where: str) -> Quaternion:
    if not orientation.single:
        raise InputError(f"{where}: expected one orientation, got {len(orientation)}")
    return orientation


def _ypr_xyzw(
    orientation: ArrayLike, degrees: bool, where: str
) -> tuple[float, float, float, float]:
    unit = "deg" if degrees else "rad"
    values = _three_floats(orientation, where, f"a Quaternion or (yaw, pitch, roll) in {unit}")
    if not degrees and any(abs(v) > _TURN for v in values):
        raise InputError(
            f"{where}: (yaw, pitch, roll) = {values!r} rad is beyond one turn "
            "(2π rad); angles are radians: pass degrees=True to give degrees"
        )
    return euler_to_quat_one("ZYX", values, degrees)


def angular_velocity(
    value: ArrayLike, *, degrees: bool = False, where: str = "angular_velocity"
) -> FloatArray:
    """Three rates as rad/s (given in deg/s with ``degrees``). Raises InputError for a wrong
    shape, a non-finite number, or more than one turn per second given in rad/s."""
    unit = "deg/s" if degrees else "rad/s"
    omega = _three(value, where, f"(wx, wy, wz) in {unit}")
    if degrees:
        return np.radians(omega)
    if np.any(np.abs(omega) > _TURN):
        raise InputError(
            f"{where}: {omega.tolist()!r} rad/s is beyond one turn per second; rates are "
            "rad/s: pass degrees=True to give deg/s"
        )
    return omega


def joint_rates(
    geometry: GimbalGeometry, joints: FloatArray, omega: FloatArray, frame: str
) -> FloatArray:
    """Joint rates (rad/s, (3,)) that turn the camera at ``omega`` (rad/s, (3,)) in ``frame``
    (``"camera"`` or ``"base"``) at ``joints`` (rad), scaled down uniformly to the joints'
    speed limits. At gimbal lock the least-squares rates are used."""
    world = fk(geometry, joints).as_matrix() @ omega if frame == "camera" else omega
    a = axes(geometry, joints)
    if abs(np.linalg.det(a)) > 1e-9:
        rates = np.linalg.solve(a, world)
    else:
        rates = np.linalg.lstsq(a, world, rcond=1e-9)[0]
    scale = float(np.max(np.abs(rates) / geometry.max_speeds))
    return np.asarray(rates / scale if scale > 1.0 else rates, dtype=np.float64)
