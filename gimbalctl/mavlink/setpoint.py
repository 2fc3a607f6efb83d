"""From a GIMBAL_DEVICE_SET_ATTITUDE setpoint to the joint angles the gimbal can reach.

All maths here is in gimbalctl's frames (REP 103 base/camera, NWU earth; see :mod:`.frames`).
A setpoint quaternion is relative to a reference frame that its flags pick:

- yaw: relative to north when YAW_IN_EARTH_FRAME is set (or, for old managers that set
  neither YAW_IN_*_FRAME flag, when YAW_LOCK is set), else relative to the vehicle's heading;
- roll and pitch: relative to the horizon when ROLL_LOCK / PITCH_LOCK is set, else relative
  to the vehicle's body (the gimbal's base, which is what its servos measure).

With the vehicle's attitude ``V`` (body -> earth, from AUTOPILOT_STATE_FOR_GIMBAL_DEVICE) and
its heading ``H = Rz(yaw(V))``, the camera's earth attitude is ``E = H·q`` (``E = q`` in the
earth frame) when roll and pitch are locked to the horizon, and ``E = V·q`` (``E = V·H⁻¹·q``
for an earth-frame yaw) when they follow the vehicle; one of the two locked takes that Euler
angle (ZYX) from the first and the others from the second. The servo target is then
``V⁻¹·E``. Without a recent vehicle attitude the locks cannot be kept: the setpoint is taken
relative to the gimbal's base (follow) and :class:`Resolved` says so.

A setpoint that the joint ranges cannot reach is brought to the nearest reachable joint angles
(per joint) and the joints that had to stop at their range are reported (AT_*_LIMIT).

Owns :class:`Resolved`, :func:`resolve`, :func:`reachable_joints` and :func:`joint_axes`
(rates live in :mod:`.rates`). Imports the rotation maths, the planning kinematics and
pymavlink's flag constants; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pymavlink.dialects.v20 import common as mav

from gimbalctl.errors import LimitError
from gimbalctl.mavlink.rates import euler_rates_to_base  # re-exported: it lived here before
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import ik, ik_one
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion, unit_array

__all__ = [
    "LOCK_FLAGS",
    "Resolved",
    "euler_rates_to_base",
    "joint_axes",
    "reachable_joints",
    "resolve",
    "yaw_in_earth_frame",
]

LOCK_FLAGS = (
    mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK
    | mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
    | mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
)
_AXIS_NAMES = {"x": "roll", "y": "pitch", "z": "yaw"}


def yaw_in_earth_frame(flags: int) -> bool:
    """Whether a setpoint's yaw is relative to north (MAVLink's rules for old managers too)."""
    if flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME:
        return True
    if flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME:
        return False
    return bool(flags & mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK)


@dataclass(frozen=True)
class Resolved:
    """A setpoint turned into a servo target.

    Attributes: ``body`` (the camera orientation relative to the gimbal's base); ``flags`` (the
    GIMBAL_DEVICE_FLAGS that are in effect: the requested locks that could be kept, and the yaw
    frame used); ``fallback`` (True when locks were asked for but no recent vehicle attitude
    was known, so the setpoint was followed relative to the base).
    """

    body: Quaternion
    flags: int
    fallback: bool


def _heading(vehicle: Quaternion) -> Quaternion:
    yaw = float(vehicle.as_euler("ZYX")[0])
    return Quaternion.from_euler("ZYX", [yaw, 0.0, 0.0])


def resolve(setpoint: Quaternion, flags: int, vehicle: Quaternion | None) -> Resolved:
    """The base-relative target of ``setpoint`` under ``flags`` (GIMBAL_DEVICE_FLAGS).

    Parameters
    ----------
    setpoint : Quaternion
        The setpoint, converted to gimbalctl's frames (:func:`.frames.from_mavlink_q`).
    flags : int
        The setpoint's GIMBAL_DEVICE_FLAGS.
    vehicle : Quaternion or None
        The vehicle's attitude (body -> NWU earth), or None when no recent one is known.
    """
    earth_yaw = yaw_in_earth_frame(flags)
    roll_lock = bool(flags & mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK)
    pitch_lock = bool(flags & mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK)
    wants_vehicle = earth_yaw or roll_lock or pitch_lock
    if vehicle is None:
        active = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
        return Resolved(setpoint, active, fallback=wants_vehicle)
    heading = _heading(vehicle)
    horizon = setpoint if earth_yaw else heading * setpoint
    follow = vehicle * (heading.inverse() * setpoint if earth_yaw else setpoint)
    if roll_lock and pitch_lock:
        earth = horizon
    elif not (roll_lock or pitch_lock):
        earth = follow
    else:
        h, f = horizon.as_euler("ZYX"), follow.as_euler("ZYX")
        ypr = [h[0], h[1] if pitch_lock else f[1], h[2] if roll_lock else f[2]]
        earth = Quaternion.from_euler("ZYX", ypr)
    active = flags & (mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK)
    if earth_yaw:
        active |= mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    else:
        active |= mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    return Resolved(vehicle.inverse() * earth, active, fallback=False)


def joint_axes(geometry: GimbalGeometry) -> tuple[str, str, str]:
    """The MAVLink axis name (``"roll"``, ``"pitch"``, ``"yaw"``) of each joint, from the
    letters of the axis chain (x is roll, y pitch, z yaw)."""
    a, b, c = (_AXIS_NAMES[letter] for letter in geometry.sequence.lower())
    return (a, b, c)


def reachable_joints(
    geometry: GimbalGeometry, target: Quaternion, present: ArrayLike
) -> tuple[FloatArray, tuple[bool, bool, bool]]:
    """Joint angles (rad) for ``target`` nearest ``present`` (rad), and which joints stop at
    their range.

    When the ranges admit the orientation, the exact IK solution and no joint at its limit
    (planning's single-orientation :func:`~gimbalctl.planning.kinematics.ik_one`: the numbers
    of ``ik``, a tenth of its time, which is most of a setpoint's MAVLink latency).
    Otherwise the solution without ranges, each joint brought to the admissible angle nearest
    its wanted angle on the circle, and True for every joint so stopped.
    """
    seed = np.asarray(present, dtype=np.float64)
    try:
        joints = ik_one(geometry, unit_array(target).tolist(), seed.tolist())
        return np.array(joints, dtype=np.float64), (False, False, False)
    except LimitError:
        pass
    free = np.asarray(ik(geometry.without_angle_limits(), target, seed), dtype=np.float64)
    lower, upper = geometry.lower, geometry.upper
    out = free.copy()
    stopped = [False, False, False]
    for j in range(3):
        if lower[j] - 1e-9 <= free[j] <= upper[j] + 1e-9:
            out[j] = min(max(free[j], lower[j]), upper[j])
            continue
        wanted = float(free[j])
        candidates = [min(max(wanted + k * 2 * math.pi, lower[j]), upper[j]) for k in (-1, 0, 1)]
        out[j] = min(candidates, key=lambda v: abs(_wrap(v - wanted)))
        stopped[j] = True
    return out, (stopped[0], stopped[1], stopped[2])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
