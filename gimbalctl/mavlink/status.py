"""What the gimbal device reports: failure flags, the status attitude, the information fields.

Failure flags (GIMBAL_DEVICE_ERROR_FLAGS) come from the servos' health: a servo missing from
the latest health read is COMMS_ERROR; an input-voltage alarm POWER_ERROR; overheating,
overload or electrical shock MOTOR_ERROR; a motor-encoder alarm ENCODER_ERROR; a joint at
its range AT_ROLL/PITCH/YAW_LIMIT (by the joint's axis letter: x roll, y pitch, z yaw).

Owns :func:`failure_flags`, :func:`status_frame`, :func:`cap_flags`, :func:`axis_ranges`,
:func:`firmware_version` and :func:`device_uid`. Imports the rotation maths, the geometry,
the servo health type and pymavlink's constants; no I/O.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Mapping, Sequence

from pymavlink.dialects.v20 import common as mav

from gimbalctl.control.state import ServoHealth
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation.quaternion import Quaternion

__all__ = [
    "AXIS_LIMIT_FLAGS",
    "axis_ranges",
    "cap_flags",
    "device_uid",
    "failure_flags",
    "firmware_version",
    "status_frame",
]

AXIS_LIMIT_FLAGS = {
    "roll": mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_ROLL_LIMIT,
    "pitch": mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT,
    "yaw": mav.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT,
}
_HEALTH_FLAGS = (
    ("voltage", mav.GIMBAL_DEVICE_ERROR_FLAGS_POWER_ERROR),
    ("overheating", mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
    ("overload", mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
    ("electrical shock", mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
    ("encoder", mav.GIMBAL_DEVICE_ERROR_FLAGS_ENCODER_ERROR),
)
_AXIS_CAPS = {
    "roll": (
        mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_AXIS
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_FOLLOW
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_ROLL_LOCK
    ),
    "pitch": (
        mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_AXIS
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_FOLLOW
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_PITCH_LOCK
    ),
    "yaw": (
        mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_AXIS
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_FOLLOW
        | mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_YAW_LOCK
        | mav.GIMBAL_DEVICE_CAP_FLAGS_SUPPORTS_YAW_IN_EARTH_FRAME
    ),
}


def failure_flags(
    servo_ids: Sequence[int],
    health: Mapping[int, ServoHealth],
    axes: Sequence[str],
    at_limit: Iterable[bool],
) -> int:
    """GIMBAL_DEVICE_ERROR_FLAGS of the servos ``servo_ids`` (joint order), their latest
    ``health`` (servo ID -> health; a missing ID is a silent servo, an empty map means not
    read yet), each joint's axis name
    ``axes`` and whether each joint is at its range ``at_limit``."""
    flags = 0
    for servo_id in servo_ids if health else ():  # empty: not read yet
        record = health.get(servo_id)
        if record is None:
            flags |= mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
            continue
        for error in record.errors:
            for word, flag in _HEALTH_FLAGS:
                if word in error:
                    flags |= flag
    for axis, stopped in zip(axes, at_limit, strict=True):
        if stopped:
            flags |= AXIS_LIMIT_FLAGS[axis]
    return flags


def status_frame(body: Quaternion, vehicle: Quaternion | None, earth_yaw: bool) -> Quaternion:
    """The camera attitude to report, in gimbalctl's frames: ``body`` (relative to the base,
    from the servos) turned into the earth frame (``earth_yaw``) or the vehicle-heading frame
    with the vehicle's attitude; relative to the base when the attitude is unknown."""
    if vehicle is None:
        return body
    earth = vehicle * body
    if earth_yaw:
        return earth
    yaw = float(vehicle.as_euler("ZYX")[0])
    return Quaternion.from_euler("ZYX", [-yaw, 0.0, 0.0]) * earth


def cap_flags(geometry: GimbalGeometry, axes: Sequence[str], retract: bool) -> int:
    """GIMBAL_DEVICE_CAP_FLAGS that are true of this gimbal: neutral always, retract when a
    retract pose is configured; axis, follow and lock (with the autopilot's attitude) for each
    joint's axis; infinite yaw only when the yaw joint is continuous."""
    flags = mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_NEUTRAL
    if retract:
        flags |= mav.GIMBAL_DEVICE_CAP_FLAGS_HAS_RETRACT
    for axis, joint in zip(axes, geometry.joints, strict=True):
        flags |= _AXIS_CAPS[axis]
        if axis == "yaw" and joint.continuous and axes.count("yaw") == 1:
            flags |= mav.GIMBAL_DEVICE_CAP_FLAGS_SUPPORTS_INFINITE_YAW
    return flags


def axis_ranges(geometry: GimbalGeometry, axes: Sequence[str]) -> dict[str, tuple[float, float]]:
    """(min, max) in rad of roll, pitch and yaw in MAVLink's FRD frame (pitch and yaw change
    sign, so their ends swap). NaN for an axis that no joint, or more than one, turns, and
    for a continuous joint."""
    out = {}
    for axis in ("roll", "pitch", "yaw"):
        joints = [j for a, j in zip(axes, geometry.joints, strict=True) if a == axis]
        if len(joints) != 1 or joints[0].continuous:
            out[axis] = (math.nan, math.nan)
            continue
        lo, hi = joints[0].min_angle, joints[0].max_angle
        out[axis] = (lo, hi) if axis == "roll" else (-hi, -lo)
    return out


def firmware_version(version: str) -> int:
    """MAVLink's packed version (dev << 24 | patch << 16 | minor << 8 | major) of a
    ``"major.minor.patch"`` string; missing or non-numeric parts count as 0."""
    parts = [int(p) if p.isdigit() else 0 for p in version.split(".")[:3]]
    major, minor, patch = [*parts, 0, 0, 0][:3]
    return ((patch & 0xFF) << 16) | ((minor & 0xFF) << 8) | (major & 0xFF)


def device_uid(*parts: object) -> int:
    """A stable, non-zero 64-bit id from the gimbal's identity (servo IDs, models, ids)."""
    digest = hashlib.sha256("|".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:8], "little") or 1
