"""The MAVLink gimbal device: the protocol, apart from any transport (Gimbal Protocol v2).

:class:`GimbalDevice` takes decoded messages (:meth:`GimbalDevice.handle`) and, on every
:meth:`GimbalDevice.tick`, sends what is due (HEARTBEAT at 1 Hz, GIMBAL_DEVICE_ATTITUDE_STATUS
at its interval) through an injected ``send`` function; time comes from an injected clock, the
gimbal is driven through a live-control object (``Gimbal.live()``: :class:`LiveLike`), so the
whole protocol runs in tests on a fake and a virtual clock.

Obeys GIMBAL_DEVICE_SET_ATTITUDE (quaternion, or rates when the quaternion is NaN; RETRACT,
NEUTRAL, the locks, see :mod:`.setpoint`), keeps the latest AUTOPILOT_STATE_FOR_GIMBAL_DEVICE
for the locks, answers COMMAND_LONG / COMMAND_INT MAV_CMD_REQUEST_MESSAGE (GIMBAL_DEVICE_
INFORMATION, the status, HEARTBEAT), MAV_CMD_SET_MESSAGE_INTERVAL and MAV_CMD_GET_MESSAGE_
INTERVAL, and NACKs (MAV_RESULT_UNSUPPORTED) every other command addressed to it. Messages
from systems not in ``accept_system_ids``, or addressed to another system or component, move
nothing; they are counted in :attr:`GimbalDevice.counters`.

Owns :class:`GimbalDevice`, :class:`LiveLike`, :class:`LiveStateLike`. Imports the MAVLink
wing's frames, setpoint, status and message modules, the planning Jacobian, the clock
protocol, the config type of ``[mavlink]`` and the error tree; never the gimbal façade, the
driver or the CLI.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike
from pymavlink.dialects.v20 import common as mav

from gimbalctl.clock import Clock
from gimbalctl.control.state import ServoHealth
from gimbalctl.errors import BusError, GimbalError, InputError, ServoError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink import messages
from gimbalctl.mavlink.frames import (
    from_mavlink_q,
    is_nan_quaternion,
    rate_from_mavlink,
    rate_to_mavlink,
    to_mavlink_q,
)
from gimbalctl.mavlink.manager import GimbalManager
from gimbalctl.mavlink.setpoint import (
    LOCK_FLAGS,
    euler_rates_to_base,
    joint_axes,
    reachable_joints,
    resolve,
)
from gimbalctl.mavlink.status import (
    axis_ranges,
    cap_flags,
    device_uid,
    failure_flags,
    firmware_version,
    status_frame,
)
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes as joint_axes_world
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["MANAGER_TIMEOUT_S", "GimbalDevice", "LiveLike", "LiveStateLike"]

MANAGER_TIMEOUT_S = 3.0  # no message from an accepted system for this long: NO_MANAGER, s
HEARTBEAT_INTERVAL_S = 1.0
_MIN_INTERVAL_US = 5_000  # SET_MESSAGE_INTERVAL faster than 200 Hz is denied
_VEHICLE_FRAME = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
_FATAL = (
    mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_POWER_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR
)


class LiveStateLike(Protocol):
    """What the device reads of ``LiveControl.state()`` (see BRIEF's LiveState)."""

    @property
    def joints(self) -> FloatArray: ...  # rad, (3,)
    @property
    def velocities(self) -> FloatArray: ...  # rad/s, (3,)
    @property
    def goal(self) -> FloatArray: ...  # rad, (3,)
    @property
    def orientation(self) -> Quaternion: ...  # measured, relative to the base
    @property
    def at_limit(self) -> tuple[bool, ...]: ...
    @property
    def health(self) -> Mapping[int, ServoHealth]: ...
    @property
    def fault(self) -> str | None: ...


class LiveLike(Protocol):
    """What the device calls of live control (``Gimbal.live()``)."""

    def set_target(self, orientation: Any, *, degrees: bool = False) -> None: ...
    def set_joint_target(self, joints_rad: ArrayLike) -> None: ...
    def set_rate(
        self,
        angular_velocity: ArrayLike,
        *,
        frame: str = "camera",
        degrees: bool = False,
        timeout_s: float | None = None,
    ) -> None: ...
    def stop(self) -> None: ...
    def state(self) -> Any: ...  # a LiveStateLike
    def close(self) -> None: ...


Sender = Callable[[Any], None]


class GimbalDevice:
    """One MAVLink gimbal device.

    Parameters
    ----------
    live : LiveLike
        The gimbal's live control (targets in joint angles, rates in the base frame).
    geometry : GimbalGeometry
        The axis chain and joint ranges (for the IK of setpoints and the reported ranges).
    settings : MavlinkConfig
        The ``[mavlink]`` section (ids, rates, accepted systems, retract pose, timeouts).
    servo_ids : tuple of int
        The servos in joint order (a servo missing from the health read is COMMS_ERROR).
    home : Quaternion
        The NEUTRAL pose, relative to the base.
    clock : Clock
        Time source, s (the simulator's virtual clock in tests).
    send : callable
        Sends one pymavlink message (the transport packs and signs it).
    model : str
        GIMBAL_DEVICE_INFORMATION.model_name; ``version`` its firmware version string.
    """

    def __init__(
        self,
        live: LiveLike,
        geometry: GimbalGeometry,
        settings: MavlinkConfig,
        *,
        servo_ids: tuple[int, ...],
        home: Quaternion,
        clock: Clock,
        send: Sender,
        model: str = "Dynamixel gimbal",
        version: str = "0.1.0",
    ) -> None:
        self.live, self.geometry, self.settings = live, geometry, settings
        self.servo_ids, self.home, self.clock, self.send = servo_ids, home, clock, send
        self.axes = joint_axes(geometry)
        retract = settings.retract
        self.retract = None if retract is None else Quaternion.from_euler("ZYX", retract)
        self.model, self.version = model, version
        self.counters: Counter[str] = Counter()
        """Messages by outcome: ``handled``, ``bad_data`` (unparsable, bad CRC, unsigned when
        signing is on), ``foreign_system``, ``not_for_us``, ``invalid``, ``ignored``."""
        self.fault: GimbalError | None = None
        """The last error live control raised (reported in the failure flags), or None."""
        self.fallback = False
        """True while a lock was asked for and no recent vehicle attitude is known."""
        self.last_goal_t: float | None = None
        """Clock time (s) of the last setpoint handed to live control."""
        self.started = clock.now()
        """Clock time (s) the device started (time_boot_ms counts from it)."""
        self._status_interval: float | None = 1.0 / settings.status_rate_hz
        self._heartbeat_interval: float | None = HEARTBEAT_INTERVAL_S
        self._next_status = self._next_heartbeat = self.started
        self._manager_t: float | None = None
        self._vehicle: tuple[Quaternion, float] | None = None
        self._setpoint: tuple[Quaternion, int] | None = None
        self._flags = _VEHICLE_FRAME
        self._stopped = (False, False, False)
        self._last_state: Any = None
        self.manager = GimbalManager(self) if settings.manager else None
        """The device's own gimbal manager (``[mavlink] manager = true``), or None."""

    # -- receiving ------------------------------------------------------------------------

    def handle(self, msg: Any) -> None:
        """Act on one decoded message (pymavlink object; BAD_DATA counts as bad data)."""
        kind = msg.get_type()
        if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN_"):
            self.counters["bad_data" if kind == "BAD_DATA" else "ignored"] += 1
            return
        if msg.get_srcSystem() not in self.settings.accept_system_ids:
            self.counters["foreign_system"] += 1
            return
        if not self._for_us(msg):
            self.counters["not_for_us"] += 1
            return
        handler = self._HANDLERS.get(kind)
        extra = self.manager.handlers.get(kind) if self.manager is not None else None
        if handler is None and extra is None:
            self.counters["ignored"] += 1
            return
        self._manager_t = self.clock.now()
        self.counters["handled"] += 1
        if handler is not None:
            handler(self, msg)
        elif extra is not None:
            extra(msg)

    def _for_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        own = self.settings
        return system in (0, own.system_id) and component in (0, own.component_id)

    def _on_heartbeat(self, msg: Any) -> None:
        pass  # only refreshes the manager's presence

    def _on_autopilot_state(self, msg: Any) -> None:
        if is_nan_quaternion(msg.q):
            return
        try:
            self._vehicle = (from_mavlink_q(msg.q), self.clock.now())
        except InputError:
            self.counters["invalid"] += 1
            return
        if self._setpoint is not None and self._setpoint[1] & LOCK_FLAGS:
            self._apply_setpoint()

    def _on_set_attitude(self, msg: Any) -> None:
        rates = (msg.angular_velocity_x, msg.angular_velocity_y, msg.angular_velocity_z)
        self.command_attitude(msg.q, int(msg.flags), rates)

    def command_attitude(
        self, q_wxyz: Sequence[float], flags: int, rates_frd: Sequence[float]
    ) -> bool:
        """Obey one attitude setpoint in MAVLink's terms (GIMBAL_DEVICE_SET_ATTITUDE's
        fields): the quaternion (w, x, y, z, FRD; NaN: ignore), the GIMBAL_DEVICE_FLAGS and
        the angular rates (rad/s, FRD; used when the quaternion is NaN). Returns False for a
        setpoint the protocol does not allow (counted ``invalid``); nothing moves then."""
        both = _VEHICLE_FRAME | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
        if flags & both == both:  # not allowed by the protocol
            self.counters["invalid"] += 1
            return False
        if flags & mav.GIMBAL_DEVICE_FLAGS_RETRACT:
            pose = self.retract if self.retract is not None else self.home
            flag = mav.GIMBAL_DEVICE_FLAGS_RETRACT if self.retract is not None else 0
            self._go_to_pose(pose, flag or mav.GIMBAL_DEVICE_FLAGS_NEUTRAL)
            return True
        if flags & mav.GIMBAL_DEVICE_FLAGS_NEUTRAL:
            self._go_to_pose(self.home, mav.GIMBAL_DEVICE_FLAGS_NEUTRAL)
            return True
        if not is_nan_quaternion(q_wxyz):
            try:
                setpoint = from_mavlink_q(q_wxyz)
            except InputError:
                self.counters["invalid"] += 1
                return False
            self._setpoint = (setpoint, flags)
            self._apply_setpoint()
            return True
        rates = [float(r) for r in rates_frd]
        if all(math.isnan(r) for r in rates):
            return True  # nothing to do: hold the last setpoint
        if not all(math.isfinite(r) or math.isnan(r) for r in rates):
            self.counters["invalid"] += 1
            return False
        self._apply_rates(rates)
        return True

    def _go_to_pose(self, pose: Quaternion, flag: int) -> None:
        self._setpoint = None
        self._flags, self.fallback = flag | _VEHICLE_FRAME, False
        self._target(pose)

    def _apply_setpoint(self) -> None:
        assert self._setpoint is not None
        setpoint, flags = self._setpoint
        resolved = resolve(setpoint, flags, self.vehicle_attitude())
        self._flags, self.fallback = resolved.flags, resolved.fallback
        self._target(resolved.body)

    def _target(self, body: Quaternion) -> None:
        state = self.state()
        seed = state.goal if state is not None else np.zeros(3)
        joints, self._stopped = reachable_joints(self.geometry, body, seed)
        if self._call(self.live.set_joint_target, joints):
            self.last_goal_t = self.clock.now()

    def _apply_rates(self, rates_frd: list[float]) -> None:
        roll, pitch, yaw = (
            0.0 if math.isnan(r) else float(r) for r in rate_from_mavlink(rates_frd)
        )
        self._setpoint, self._stopped = None, (False, False, False)
        self._flags, self.fallback = _VEHICLE_FRAME, False
        state = self.state()
        orientation = state.orientation if state is not None else Quaternion.identity()
        omega = euler_rates_to_base([yaw, pitch, roll], orientation)
        timeout = self.settings.rate_timeout_s
        if self._call(self.live.set_rate, omega, frame="base", timeout_s=timeout):
            self.last_goal_t = self.clock.now()

    # -- commands -------------------------------------------------------------------------

    def _on_command(self, msg: Any) -> None:
        command = int(msg.command)
        message_id = _message_id(msg.param1)
        reply: list[Any] = []
        if command == mav.MAV_CMD_REQUEST_MESSAGE:
            message = self._requested(message_id)
            result = mav.MAV_RESULT_DENIED if message is None else mav.MAV_RESULT_ACCEPTED
            reply = [] if message is None else [message]
        elif command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(message_id, float(msg.param2))
        elif command == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            interval = self._interval_of(message_id)
            result = mav.MAV_RESULT_ACCEPTED if interval is not None else mav.MAV_RESULT_DENIED
            if interval is not None:
                reply = [messages.message_interval(message_id, interval)]
        else:
            managed = self.manager.command(msg) if self.manager is not None else None
            result = mav.MAV_RESULT_UNSUPPORTED if managed is None else managed
        self.send(
            messages.command_ack(command, result, msg.get_srcSystem(), msg.get_srcComponent())
        )
        for message in reply:
            self.send(message)

    def _requested(self, message_id: int) -> Any:
        if message_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION:
            return self.information()
        if message_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS:
            return self.status()
        if message_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        return self.manager.requested(message_id) if self.manager is not None else None

    def _set_interval(self, message_id: int, interval_us: float) -> int:
        if message_id not in (
            mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS,
            mav.MAVLINK_MSG_ID_HEARTBEAT,
        ) or not math.isfinite(interval_us):
            return mav.MAV_RESULT_DENIED
        if interval_us == -1:
            interval: float | None = None
        elif interval_us == 0:
            interval = (
                1.0 / self.settings.status_rate_hz
                if message_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS
                else HEARTBEAT_INTERVAL_S
            )
        elif interval_us >= _MIN_INTERVAL_US:
            interval = interval_us / 1e6
        else:
            return mav.MAV_RESULT_DENIED
        now = self.clock.now()
        if message_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat_interval, self._next_heartbeat = interval, now
        else:
            self._status_interval, self._next_status = interval, now
        return mav.MAV_RESULT_ACCEPTED

    def _interval_of(self, message_id: int) -> int | None:
        if message_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            value = self._heartbeat_interval
        elif message_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS:
            value = self._status_interval
        else:
            return None
        return -1 if value is None else round(value * 1e6)

    _HANDLERS: ClassVar[dict[str, Callable[[GimbalDevice, Any], None]]] = {
        "HEARTBEAT": _on_heartbeat,
        "AUTOPILOT_STATE_FOR_GIMBAL_DEVICE": _on_autopilot_state,
        "GIMBAL_DEVICE_SET_ATTITUDE": _on_set_attitude,
        "COMMAND_LONG": _on_command,
        "COMMAND_INT": _on_command,
    }

    # -- sending --------------------------------------------------------------------------

    def tick(self) -> None:
        """Send what is due now; fall back to follow when the vehicle attitude went stale."""
        now = self.clock.now()
        if (
            self._setpoint is not None
            and self._setpoint[1] & LOCK_FLAGS
            and not self.fallback
            and self.vehicle_attitude() is None
        ):
            self._apply_setpoint()
        if self._heartbeat_interval is not None and now >= self._next_heartbeat:
            self.send(self.heartbeat())
            if self.manager is not None:
                self.send(self.manager.status())
            self._next_heartbeat = _next(self._next_heartbeat, self._heartbeat_interval, now)
        if self._status_interval is not None and now >= self._next_status:
            self.send(self.status())
            self._next_status = _next(self._next_status, self._status_interval, now)

    def next_due(self) -> float:
        """Clock time (s) when :meth:`tick` has something to send next."""
        due = [
            t
            for t, interval in (
                (self._next_heartbeat, self._heartbeat_interval),
                (self._next_status, self._status_interval),
            )
            if interval is not None
        ]
        return min(due, default=self.clock.now() + HEARTBEAT_INTERVAL_S)

    def vehicle_attitude(self) -> Quaternion | None:
        """The latest vehicle attitude (body -> NWU), or None when none is recent."""
        if self._vehicle is None:
            return None
        attitude, t = self._vehicle
        return attitude if self.clock.now() - t <= self.settings.attitude_timeout_s else None

    def state(self) -> Any:
        """The latest live state (the last good one when live control raises)."""
        try:
            self._last_state = self.live.state()
        except GimbalError as exc:
            self.fault = exc
        if self.fault is None and getattr(self._last_state, "fault", None):
            self._call(self.live.stop)  # the loop stopped on a fault: stop() raises it, typed
        return self._last_state

    def _call(self, fn: Callable[..., None], *args: Any, **kwargs: Any) -> bool:
        try:
            fn(*args, **kwargs)
        except GimbalError as exc:
            self.fault = exc
            return False
        return True

    def heartbeat(self) -> Any:
        """The HEARTBEAT to send now (CRITICAL while a servo or the bus has failed)."""
        return messages.heartbeat(critical=bool(self.failure_flags() & _FATAL))

    def failure_flags(self) -> int:
        """GIMBAL_DEVICE_ERROR_FLAGS now: servo health, limits, faults, no manager."""
        state = self._last_state or self.state()
        flags = 0
        if state is not None:
            at_limit = [bool(a) or s for a, s in zip(state.at_limit, self._stopped, strict=True)]
            flags = failure_flags(self.servo_ids, state.health, self.axes, at_limit)
        if isinstance(self.fault, BusError):
            flags |= mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
        elif isinstance(self.fault, ServoError):
            flags |= mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
        elif self.fault is not None or (state is not None and state.fault):
            flags |= mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR  # any other loop fault
        now = self.clock.now()
        if self._manager_t is None or now - self._manager_t > MANAGER_TIMEOUT_S:
            flags |= mav.GIMBAL_DEVICE_ERROR_FLAGS_NO_MANAGER
        return flags

    def status(self) -> Any:
        """The GIMBAL_DEVICE_ATTITUDE_STATUS of the measured attitude, now."""
        state = self.state()
        now = self.clock.now()
        if state is None:
            q, omega = Quaternion.identity(), np.zeros(3)
        else:
            vehicle = self.vehicle_attitude()
            earth = bool(self._flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME)
            body = state.orientation
            q = status_frame(body, vehicle, earth and vehicle is not None)
            world = joint_axes_world(self.geometry, np.asarray(state.joints, dtype=float))
            omega = (q * body.inverse()).rotate(world @ np.asarray(state.velocities, dtype=float))
        vehicle = self.vehicle_attitude()
        delta_yaw = -float(vehicle.as_euler("ZYX")[0]) if vehicle is not None else math.nan
        flags = self._flags
        if self.fallback or vehicle is None:
            flags = (flags & ~LOCK_FLAGS) | _VEHICLE_FRAME
        return messages.attitude_status(
            now - self.started,
            flags,
            to_mavlink_q(q),
            rate_to_mavlink(omega),
            self.failure_flags(),
            delta_yaw,
        )

    def information(self) -> Any:
        """The GIMBAL_DEVICE_INFORMATION of this gimbal."""
        uid = device_uid(
            self.geometry.sequence,
            self.servo_ids,
            self.model,
            self.settings.system_id,
            self.settings.component_id,
        )
        return messages.device_information(
            self.clock.now() - self.started,
            vendor="gimbalctl",
            model=self.model,
            custom_name=", ".join(self.geometry.names),
            firmware_version=firmware_version(self.version),
            uid=uid,
            cap_flags=cap_flags(self.geometry, self.axes, self.retract is not None),
            ranges=axis_ranges(self.geometry, self.axes),
        )


def _message_id(param: float) -> int:
    """A command's message-id parameter as an int; -1 (no such message) when it is not a
    whole number in 0..2^24 (NaN, inf and fractions from a fuzzer included)."""
    value = float(param)
    if not math.isfinite(value) or value != int(value) or not 0 <= value < 1 << 24:
        return -1
    return int(value)


def _next(previous: float, interval: float, now: float) -> float:
    """The next due time after ``previous`` on a fixed grid; restarts from ``now`` when more
    than one interval behind (no burst after a stall)."""
    due = previous + interval
    return due if due > now else now + interval if due + interval <= now else due + interval
