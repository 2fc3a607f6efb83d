"""An optional gimbal manager in the device itself, for a ground station without an autopilot.

With ``[mavlink] manager = true`` the device also answers as the gimbal manager of its own
gimbal: MAV_CMD_REQUEST_MESSAGE for GIMBAL_MANAGER_INFORMATION (280) and GIMBAL_MANAGER_STATUS
(281, also sent at 1 Hz), GIMBAL_MANAGER_SET_ATTITUDE (282), GIMBAL_MANAGER_SET_PITCHYAW (287)
and MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000). Each becomes the device's own setpoint
(:meth:`~gimbalctl.mavlink.device.GimbalDevice.command_attitude`); the manager flags are the
device flags (same bits). A pitch or yaw left NaN while the other is given keeps that angle
where the gimbal is now. Not a full manager: no primary/secondary control arbitration
(MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE is NACKed), no point-at-location.

Owns :class:`GimbalManager` and :func:`pitchyaw_wxyz`. Imports the rotation maths and
pymavlink's common dialect; the device (which imports this module) is passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from gimbalctl.mavlink.messages import time_boot_ms
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["GimbalManager", "pitchyaw_wxyz"]


def pitchyaw_wxyz(pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """MAVLink's (w, x, y, z) of a camera at ``pitch`` (rad, up positive) and ``yaw`` (rad,
    right positive), roll 0: both given and read in FRD, so no frame changes here."""
    w_, x, y, z = (float(c) for c in Quaternion.from_euler("ZYX", [yaw, pitch, 0.0]).as_wxyz())
    return (w_, x, y, z)


class GimbalManager:
    """The manager messages of one device (``device``: a GimbalDevice)."""

    def __init__(self, device: Any) -> None:
        self.device = device
        self.primary = (0, 0)  # (system, component) that commanded last
        self.handlers: dict[str, Callable[[Any], None]] = {
            "GIMBAL_MANAGER_SET_ATTITUDE": self._on_set_attitude,
            "GIMBAL_MANAGER_SET_PITCHYAW": self._on_set_pitchyaw,
        }

    def _ours(self, gimbal_device_id: float) -> bool:
        return gimbal_device_id in (0, self.device.settings.component_id)

    def _on_set_attitude(self, msg: Any) -> None:
        if self._ours(msg.gimbal_device_id):
            rates = (msg.angular_velocity_x, msg.angular_velocity_y, msg.angular_velocity_z)
            self._command(msg, msg.q, int(msg.flags), rates)

    def _on_set_pitchyaw(self, msg: Any) -> None:
        if self._ours(msg.gimbal_device_id):
            self._pitchyaw(msg, msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate, int(msg.flags))

    def _command(self, msg: Any, q: Any, flags: int, rates: Any) -> bool:
        self.primary = (msg.get_srcSystem(), msg.get_srcComponent())
        return bool(self.device.command_attitude(q, flags & 0xFFFF, rates))

    def _pitchyaw(
        self, msg: Any, pitch: float, yaw: float, pitch_rate: float, yaw_rate: float, flags: int
    ) -> bool:
        if math.isnan(pitch) and math.isnan(yaw):
            q: tuple[float, ...] = (math.nan,) * 4
        else:
            w, x, y, z = self.device.status().q  # where the gimbal is now, MAVLink frames
            now_yaw, now_pitch, _ = Quaternion.from_wxyz([w, x, y, z]).as_euler("ZYX")
            q = pitchyaw_wxyz(
                float(now_pitch) if math.isnan(pitch) else pitch,
                float(now_yaw) if math.isnan(yaw) else yaw,
            )
            if not all(math.isfinite(c) for c in q):
                return False
        return self._command(msg, q, flags, (math.nan, pitch_rate, yaw_rate))

    def command(self, msg: Any) -> int | None:
        """The MAV_RESULT of a manager command, or None when ``msg`` is not one."""
        if int(msg.command) != mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            return None
        if not self._ours(msg.param7 if math.isfinite(msg.param7) else -1):
            return mav.MAV_RESULT_DENIED
        flags = int(msg.param5) if math.isfinite(msg.param5) and 0 <= msg.param5 < 1 << 16 else 0
        pitch, yaw, pitch_rate, yaw_rate = (
            math.radians(v) for v in (msg.param1, msg.param2, msg.param3, msg.param4)
        )
        ok = self._pitchyaw(msg, pitch, yaw, pitch_rate, yaw_rate, flags)
        return mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED

    def requested(self, message_id: int) -> Any:
        """The manager message ``message_id`` (280 or 281), or None."""
        if message_id == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
            return self.information()
        if message_id == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS:
            return self.status()
        return None

    def information(self) -> Any:
        """GIMBAL_MANAGER_INFORMATION: the device's caps and ranges, for this one gimbal."""
        info = self.device.information()
        return mav.MAVLink_gimbal_manager_information_message(
            info.time_boot_ms,
            info.cap_flags,
            self.device.settings.component_id,
            info.roll_min,
            info.roll_max,
            info.pitch_min,
            info.pitch_max,
            info.yaw_min,
            info.yaw_max,
        )

    def status(self) -> Any:
        """GIMBAL_MANAGER_STATUS: the active flags and who commanded last."""
        device = self.device
        return mav.MAVLink_gimbal_manager_status_message(
            time_boot_ms(device.clock.now() - device.started),
            device.status().flags,
            device.settings.component_id,
            *self.primary,
            0,
            0,
        )
