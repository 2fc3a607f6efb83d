"""The gimbal manager built into the device, for ground stations without an autopilot.

With ``[mavlink] manager = true`` the device also answers as the gimbal manager of its own
gimbal, in the same component, so its ``gimbal_device_id`` is 1 in every manager and device
message (common.xml: 1-6 when manager and device are one component). Setpoints addressed to
gimbal_device_id 0 (all), 1 or the device's component id are ours.

- GIMBAL_MANAGER_SET_ATTITUDE (282) and GIMBAL_MANAGER_SET_PITCHYAW (287): streamed setpoints;
  a rate lasts ``stream_rate_timeout_s`` after each message (dead-man).
- MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000): angles (deg, -180..180 as common.xml bounds them,
  pitch up and yaw right positive; a NaN angle keeps where the gimbal is on that axis); rates
  only (deg/s): continuous turning until another setpoint, ``command_rate_timeout_s``, or its
  sender silent for 3 s (:mod:`.rates`). A rate given with an angle is not used (live
  control's limits pace the move).
- MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE (1001): who is in primary and secondary control. Each
  of param1-4 is a sysid/compid 0..255 (0: no one), -1 leave unchanged, -2 the sender itself,
  -3 no one if the sender holds it now. Any accepted system may configure.
- Legacy MAV_CMD_DO_MOUNT_CONTROL (205, MAVProxy's ``gimbal angle``: pitch, roll, yaw deg in
  param1-3, MAV_MOUNT_MODE in param7) and MAV_CMD_DO_MOUNT_CONFIGURE (204, ``gimbal mode``)
  for the RETRACT, NEUTRAL and MAVLINK_TARGETING modes; other modes are DENIED.
- GIMBAL_MANAGER_INFORMATION (280) on request; GIMBAL_MANAGER_STATUS (281) at 5 Hz (the rate
  common.xml suggests) and at once on every change of flags or control.

Arbitration: while a primary holds control only its setpoints are obeyed; while only a
secondary holds it, only the secondary's; with no one in control every accepted system's.
A setpoint command from another system is answered MAV_RESULT_TEMPORARILY_REJECTED with
``result_param2`` = the system id in control (common.xml's MAV_RESULT_NOT_IN_CONTROL is still
work in progress, so clients do not know it); a streamed one is dropped (``not_in_control``).

Owns :class:`GimbalManager` and :func:`pitchyaw_wxyz`. Imports the rotation maths, the
command type and pymavlink's common dialect; the device (which imports this module) is passed
in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from gimbalctl.mavlink.commands import Command, whole
from gimbalctl.mavlink.messages import time_boot_ms
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["GimbalManager", "pitchyaw_wxyz"]

NAN = math.nan
_HORIZON_VEHICLE_YAW = (
    mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK
    | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    | mav.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME
)
_SETPOINT_COMMANDS = (mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mav.MAV_CMD_DO_MOUNT_CONTROL)


def pitchyaw_wxyz(pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """MAVLink's (w, x, y, z) of a camera at ``pitch`` (rad, up positive) and ``yaw`` (rad,
    right positive), roll 0: both given and read in FRD, so no frame changes here."""
    w_, x, y, z = (float(c) for c in Quaternion.from_euler("ZYX", [yaw, pitch, 0.0]).as_wxyz())
    return (w_, x, y, z)


def _control_value(value: float, current: int, own: int, holds: bool) -> int | None:
    """One CONFIGURE parameter applied to ``current``; None when it is not a valid value."""
    v = whole(value, -3, 255)
    if v is None:
        return None
    if v == -1:
        return current
    if v == -2:
        return own
    if v == -3:
        return 0 if holds else current
    return v


class GimbalManager:
    """The manager messages of one device (``device``: a GimbalDevice)."""

    def __init__(self, device: Any) -> None:
        self.device = device
        self.primary = (0, 0)  # (system, component) in primary control, (0, 0): no one
        self.secondary = (0, 0)
        # what the last GIMBAL_MANAGER_STATUS said (at first: the device's initial state)
        self._reported = (mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, (0, 0), (0, 0))
        self.handlers: dict[str, Callable[[Any], None]] = {
            "GIMBAL_MANAGER_SET_ATTITUDE": self._on_set_attitude,
            "GIMBAL_MANAGER_SET_PITCHYAW": self._on_set_pitchyaw,
        }

    # -- control --------------------------------------------------------------------------

    def in_control(self) -> tuple[int, int] | None:
        """The (system, component) whose setpoints are obeyed now, or None for anyone's."""
        if self.primary != (0, 0):
            return self.primary
        if self.secondary != (0, 0):
            return self.secondary
        return None

    def obeys(self, source: tuple[int, int]) -> bool:
        """Whether a setpoint from ``source`` (system, component) is obeyed now."""
        holder = self.in_control()
        return holder is None or _same(holder, source)

    def _configure(self, cmd: Command) -> int:
        src = cmd.source
        holds_p, holds_s = _same(self.primary, src), _same(self.secondary, src)
        values = (
            _control_value(cmd.param(1), self.primary[0], src[0], holds_p),
            _control_value(cmd.param(2), self.primary[1], src[1], holds_p),
            _control_value(cmd.param(3), self.secondary[0], src[0], holds_s),
            _control_value(cmd.param(4), self.secondary[1], src[1], holds_s),
        )
        if any(v is None for v in values):
            return mav.MAV_RESULT_DENIED
        a, b, c, d = (int(v) for v in values if v is not None)
        self.primary, self.secondary = (a, b), (c, d)
        hold = self.device.rates.hold
        if hold is not None and hold.commander is not None and not self.obeys(hold.commander):
            self.device.rates.start([0.0, 0.0, 0.0], 0.0)  # its commander lost control: stop
        return mav.MAV_RESULT_ACCEPTED

    # -- setpoints ------------------------------------------------------------------------

    def _ours(self, gimbal_device_id: float) -> bool:
        return gimbal_device_id in (0, 1, self.device.settings.component_id)

    def _streamed(self, msg: Any) -> bool:
        if not self._ours(msg.gimbal_device_id):
            return False
        if not self.obeys((msg.get_srcSystem(), msg.get_srcComponent())):
            self.device.counters["not_in_control"] += 1
            return False
        return True

    def _on_set_attitude(self, msg: Any) -> None:
        if self._streamed(msg):
            rates = (msg.angular_velocity_x, msg.angular_velocity_y, msg.angular_velocity_z)
            self.device.command_attitude(
                msg.q, int(msg.flags) & 0xFFFF, rates, self.device.settings.stream_rate_timeout_s
            )

    def _on_set_pitchyaw(self, msg: Any) -> None:
        if self._streamed(msg):
            self._pitchyaw(
                msg.pitch,
                msg.yaw,
                (NAN, msg.pitch_rate, msg.yaw_rate),
                int(msg.flags),
                self.device.settings.stream_rate_timeout_s,
            )

    def _pitchyaw(
        self,
        pitch: float,
        yaw: float,
        rates: tuple[float, float, float],
        flags: int,
        rate_for_s: float,
        commander: tuple[int, int] | None = None,
    ) -> bool:
        if math.isinf(pitch) or math.isinf(yaw):
            return False
        if math.isnan(pitch) and math.isnan(yaw):
            q: tuple[float, ...] = (NAN,) * 4
        else:
            w, x, y, z = self.device.status().q  # where the gimbal is now, MAVLink frames
            now_yaw, now_pitch, _ = Quaternion.from_wxyz([w, x, y, z]).as_euler("ZYX")
            q = pitchyaw_wxyz(
                float(now_pitch) if math.isnan(pitch) else pitch,
                float(now_yaw) if math.isnan(yaw) else yaw,
            )
            if not all(math.isfinite(c) for c in q):
                return False
        return bool(self.device.command_attitude(q, flags & 0xFFFF, rates, rate_for_s, commander))

    def command(self, cmd: Command) -> int | None:
        """The MAV_RESULT of a manager command, or None when ``cmd`` is not one."""
        if cmd.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            if not self._ours(cmd.param(7) if math.isfinite(cmd.param(7)) else -1):
                return mav.MAV_RESULT_DENIED
            return self._configure(cmd)
        if cmd.command == mav.MAV_CMD_DO_MOUNT_CONFIGURE:
            return self._mount_mode(cmd.param(1))
        if cmd.command not in _SETPOINT_COMMANDS:
            return None
        if not self.obeys(cmd.source):
            return mav.MAV_RESULT_TEMPORARILY_REJECTED
        if cmd.command == mav.MAV_CMD_DO_MOUNT_CONTROL:
            return self._mount_control(cmd)
        if not self._ours(cmd.param(7) if math.isfinite(cmd.param(7)) else -1):
            return mav.MAV_RESULT_DENIED
        flags = whole(cmd.param(5), 0, (1 << 32) - 1) or 0
        if not all(math.isnan(a) or -180 <= a <= 180 for a in (cmd.param(1), cmd.param(2))):
            return mav.MAV_RESULT_DENIED  # common.xml: -180..180 deg (or NaN)
        pitch, yaw, pitch_rate, yaw_rate = (math.radians(cmd.param(i)) for i in (1, 2, 3, 4))
        ok = self._pitchyaw(
            pitch,
            yaw,
            (NAN, pitch_rate, yaw_rate),
            flags,
            self.device.settings.command_rate_timeout_s,
            cmd.source,
        )
        return mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED

    def _mount_mode(self, mode: float) -> int:
        flag = {
            mav.MAV_MOUNT_MODE_RETRACT: mav.GIMBAL_DEVICE_FLAGS_RETRACT,
            mav.MAV_MOUNT_MODE_NEUTRAL: mav.GIMBAL_DEVICE_FLAGS_NEUTRAL,
            mav.MAV_MOUNT_MODE_MAVLINK_TARGETING: 0,
        }.get(whole(mode, 0, 255) if math.isfinite(mode) else None)
        if flag is None:
            return mav.MAV_RESULT_DENIED
        if flag:
            self.device.command_attitude((NAN,) * 4, flag, (NAN,) * 3, 0.0)
        return mav.MAV_RESULT_ACCEPTED

    def _mount_control(self, cmd: Command) -> int:
        mode = cmd.param(7)
        if mode != mav.MAV_MOUNT_MODE_MAVLINK_TARGETING:
            return self._mount_mode(mode)
        pitch, roll, yaw = (math.radians(cmd.param(i)) for i in (1, 2, 3))
        if not all(math.isfinite(a) for a in (pitch, roll, yaw)):
            return mav.MAV_RESULT_DENIED
        w, x, y, z = (float(c) for c in Quaternion.from_euler("ZYX", [yaw, pitch, roll]).as_wxyz())
        ok = self.device.command_attitude((w, x, y, z), _HORIZON_VEHICLE_YAW, (NAN,) * 3, 0.0)
        return mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED

    # -- reporting ------------------------------------------------------------------------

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
            self.device.gimbal_device_id,
            info.roll_min,
            info.roll_max,
            info.pitch_min,
            info.pitch_max,
            info.yaw_min,
            info.yaw_max,
        )

    def status(self) -> Any:
        """GIMBAL_MANAGER_STATUS: the active flags and who is in control."""
        device = self.device
        flags = int(device.status().flags)
        self._reported = (flags, self.primary, self.secondary)
        return mav.MAVLink_gimbal_manager_status_message(
            time_boot_ms(device.clock.now() - device.started),
            flags,
            device.gimbal_device_id,
            *self.primary,
            *self.secondary,
        )

    def report_if_changed(self) -> None:
        """Send GIMBAL_MANAGER_STATUS now when the flags or the control changed since it
        was last sent."""
        now = (self.device.current_flags(), self.primary, self.secondary)
        if self._reported != now:
            self.device.send(self.status())


def _same(holder: tuple[int, int], source: tuple[int, int]) -> bool:
    """Whether ``source`` is ``holder`` (component 0 in the holder: any of that system)."""
    return holder[0] == source[0] and holder[1] in (0, source[1])
