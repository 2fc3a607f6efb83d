"""The MAVLink messages the gimbal device sends, built from plain values (common dialect).

Each builder returns a pymavlink message object; the transport packs it with the device's
system and component id (and signs it when signing is on). Angles in rad, rates in rad/s, all
already in MAVLink's frames (FRD/NED, quaternions w, x, y, z).

Owns :func:`heartbeat`, :func:`attitude_status`, :func:`device_information`,
:func:`command_ack` and :func:`message_interval`. Imports only pymavlink's common dialect.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from pymavlink.dialects.v20 import common as mav

__all__ = [
    "attitude_status",
    "command_ack",
    "device_information",
    "heartbeat",
    "message_interval",
    "time_boot_ms",
]


def time_boot_ms(seconds: float) -> int:
    """Milliseconds since the device started, wrapped to MAVLink's uint32."""
    return int(seconds * 1000.0) & 0xFFFFFFFF


def heartbeat(critical: bool) -> mav.MAVLink_heartbeat_message:
    """HEARTBEAT of a gimbal (MAV_TYPE_GIMBAL, MAV_AUTOPILOT_INVALID), ACTIVE or CRITICAL."""
    state = mav.MAV_STATE_CRITICAL if critical else mav.MAV_STATE_ACTIVE
    return mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_GIMBAL, mav.MAV_AUTOPILOT_INVALID, 0, 0, state, 3
    )


def attitude_status(
    uptime_s: float,
    flags: int,
    q_wxyz: Sequence[float],
    omega_frd: Sequence[float],
    failure_flags: int,
    delta_yaw: float,
    gimbal_device_id: int = 0,
) -> mav.MAVLink_gimbal_device_attitude_status_message:
    """GIMBAL_DEVICE_ATTITUDE_STATUS (broadcast): ``uptime_s`` (s), the active
    GIMBAL_DEVICE_FLAGS, the attitude (w, x, y, z), the roll, pitch and yaw rates (rad/s,
    FRD; see :mod:`.rates`), the GIMBAL_DEVICE_ERROR_FLAGS, the vehicle's yaw ``delta_yaw``
    (rad, NaN if unknown) and the ``gimbal_device_id`` (1-6 when the manager is the same
    component, else 0)."""
    return mav.MAVLink_gimbal_device_attitude_status_message(
        0,
        0,
        time_boot_ms(uptime_s),
        flags,
        [float(c) for c in q_wxyz],
        float(omega_frd[0]),
        float(omega_frd[1]),
        float(omega_frd[2]),
        failure_flags,
        float(delta_yaw),
        math.nan,
        gimbal_device_id,
    )


def _text(value: str) -> bytes:
    return value.encode("utf-8")[:32]


def device_information(
    uptime_s: float,
    *,
    vendor: str,
    model: str,
    custom_name: str,
    firmware_version: int,
    uid: int,
    cap_flags: int,
    ranges: Mapping[str, tuple[float, float]],
    gimbal_device_id: int = 0,
) -> mav.MAVLink_gimbal_device_information_message:
    """GIMBAL_DEVICE_INFORMATION: names (truncated to 32 bytes), the packed firmware version,
    the uid, the cap flags and the (min, max) rad of ``"roll"``, ``"pitch"``, ``"yaw"``."""
    return mav.MAVLink_gimbal_device_information_message(
        time_boot_ms(uptime_s),
        _text(vendor),
        _text(model),
        _text(custom_name),
        firmware_version,
        0,
        uid,
        cap_flags & 0xFFFF,
        0,
        *ranges["roll"],
        *ranges["pitch"],
        *ranges["yaw"],
        gimbal_device_id,
        0,
    )


def command_ack(
    command: int,
    result: int,
    target_system: int,
    target_component: int,
    *,
    result_param2: int = 0,
) -> mav.MAVLink_command_ack_message:
    """COMMAND_ACK of ``command`` with MAV_RESULT ``result`` (and ``result_param2``), to the
    sender."""
    return mav.MAVLink_command_ack_message(
        command, result, 0, result_param2, target_system, target_component
    )


def message_interval(message_id: int, interval_us: int) -> mav.MAVLink_message_interval_message:
    """MESSAGE_INTERVAL: ``interval_us`` µs (-1 disabled)."""
    return mav.MAVLink_message_interval_message(message_id, interval_us)
