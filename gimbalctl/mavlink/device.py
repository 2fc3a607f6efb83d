"""The MAVLink gimbal device: the protocol, apart from any transport (Gimbal Protocol v2).

:class:`GimbalDevice` takes decoded messages (:meth:`GimbalDevice.handle`) and, on every
:meth:`GimbalDevice.tick`, sends what is due (HEARTBEAT at 1 Hz, GIMBAL_DEVICE_ATTITUDE_STATUS
at its interval, GIMBAL_MANAGER_STATUS at 5 Hz and on every change with the built-in manager)
through an injected ``send`` function; time comes from an injected clock, the gimbal is driven
through a live-control object (``Gimbal.live()``: :class:`LiveLike`), so the whole protocol
runs in tests on a fake and a virtual clock.

Obeys GIMBAL_DEVICE_SET_ATTITUDE (quaternion, or rates when the quaternion is NaN; RETRACT,
NEUTRAL, the locks, see :mod:`.setpoint`; rates: :mod:`.rates`), keeps the latest
AUTOPILOT_STATE_FOR_GIMBAL_DEVICE for the locks, answers MAV_CMD_REQUEST_MESSAGE (GIMBAL_DEVICE_
INFORMATION, the status, HEARTBEAT), MAV_CMD_SET_MESSAGE_INTERVAL and MAV_CMD_GET_MESSAGE_
INTERVAL, as COMMAND_LONG or COMMAND_INT (:mod:`.commands`), and NACKs
(MAV_RESULT_UNSUPPORTED) every other command addressed to it. Messages from systems not in
``accept_system_ids`` (logged once per system), or addressed to another system or component,
move nothing; they are counted in :attr:`GimbalDevice.counters`. An error while handling one
message is logged, counted (``handler_error``) and, for a command, NACKed (MAV_RESULT_FAILED);
it never ends the device.

Owns :class:`GimbalDevice` (and re-exports :mod:`.livelike`'s protocols). Imports the MAVLink
wing's frames, setpoint, rates, intervals, commands, status and message modules, the planning
Jacobian, the clock protocol, the config type of ``[mavlink]`` and the error tree; never the
gimbal façade, the driver or the CLI.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np
from pymavlink.dialects.v20 import common as mav

from gimbalctl.clock import Clock
from gimbalctl.control.live import DEAD_MAN_S
from gimbalctl.errors import BusError, GimbalError, InputError, ServoError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink import messages
from gimbalctl.mavlink.commands import command_of, whole
from gimbalctl.mavlink.frames import (
    from_mavlink_q,
    is_nan_quaternion,
    rate_from_mavlink,
    rate_to_mavlink,
    to_mavlink_q,
)
from gimbalctl.mavlink.intervals import Schedule
from gimbalctl.mavlink.livelike import LiveLike, LiveStateLike
from gimbalctl.mavlink.manager import GimbalManager
from gimbalctl.mavlink.rates import RateKeeper, euler_rates_of
from gimbalctl.mavlink.setpoint import (
    LOCK_FLAGS,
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
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["MANAGER_TIMEOUT_S", "GimbalDevice", "LiveLike", "LiveStateLike"]

LOG = logging.getLogger("gimbalctl.mavlink")
MANAGER_TIMEOUT_S = 3.0  # no message from an accepted system for this long: NO_MANAGER, s
HEARTBEAT_INTERVAL_S = 1.0
MANAGER_STATUS_INTERVAL_S = 0.2  # GIMBAL_MANAGER_STATUS: common.xml suggests 5 Hz
_VEHICLE_FRAME = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
_FATAL = (
    mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_POWER_ERROR
    | mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR
)
_HEARTBEAT = mav.MAVLINK_MSG_ID_HEARTBEAT
_STATUS = mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS
_MANAGER_STATUS = mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS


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
        signing is on), ``foreign_system``, ``not_for_us``, ``invalid``, ``ignored``,
        ``not_in_control`` (a setpoint from a system the manager does not obey now),
        ``handler_error``."""
        self.fault: GimbalError | None = None
        """The last error live control raised (reported in the failure flags), or None."""
        self.fallback = False
        """True while a lock was asked for and no recent vehicle attitude is known."""
        self.last_goal_t: float | None = None
        """Clock time (s) of the last setpoint handed to live control."""
        self.started = clock.now()
        """Clock time (s) the device started (time_boot_ms counts from it)."""
        self.heard: dict[tuple[int, int], float] = {}
        """Clock time (s) each accepted (system, component) was last heard."""
        self._dropped_systems: set[int] = set()
        self._manager_t: float | None = None
        self._vehicle: tuple[Quaternion, float] | None = None
        self._setpoint: tuple[Quaternion, int] | None = None
        self._flags = _VEHICLE_FRAME
        self._stopped = (False, False, False)
        self._last_state: Any = None
        self.manager = GimbalManager(self) if settings.manager else None
        """The device's own gimbal manager (``[mavlink] manager = true``), or None."""
        periodic: dict[int, float | None] = {
            _HEARTBEAT: HEARTBEAT_INTERVAL_S,
            _STATUS: 1.0 / settings.status_rate_hz,
        }
        if self.manager is not None:
            periodic[_MANAGER_STATUS] = MANAGER_STATUS_INTERVAL_S
        self.schedule = Schedule(clock, periodic)
        self.rates = RateKeeper(
            clock,
            lambda omega, timeout: self._call(
                self.live.set_rate, omega, frame="base", timeout_s=timeout
            ),
            lambda: self._call(self.live.stop),
            self._orientation,
            lambda who: self.silent(who),
        )

    @property
    def gimbal_device_id(self) -> int:
        """The gimbal_device_id of this gimbal in the device and manager messages: 1 when the
        built-in manager and the device are one component (common.xml: 1-6 then), else 0."""
        return 1 if self.manager is not None else 0

    # -- receiving ------------------------------------------------------------------------

    def accepts(self, msg: Any) -> bool:
        """Whether ``msg`` passed the acceptance rules: parsed (and, with signing on, well
        signed: the parser drops the rest as BAD_DATA) and from a system in
        ``accept_system_ids``. Only such a sender may be sent telemetry."""
        kind = msg.get_type()
        if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN_"):
            return False
        return bool(msg.get_srcSystem() in self.settings.accept_system_ids)

    def handle(self, msg: Any) -> bool:
        """Act on one decoded message (pymavlink object; BAD_DATA counts as bad data).
        Returns :meth:`accepts` of it. Never raises for a message's content."""
        kind = msg.get_type()
        if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN_"):
            self.counters["bad_data" if kind == "BAD_DATA" else "ignored"] += 1
            return False
        system = msg.get_srcSystem()
        if system not in self.settings.accept_system_ids:
            self.counters["foreign_system"] += 1
            if system not in self._dropped_systems:
                self._dropped_systems.add(system)
                LOG.warning(
                    "mavlink: dropping %s from system %d (not in accept_system_ids %s); "
                    "logged once per system",
                    kind,
                    system,
                    list(self.settings.accept_system_ids),
                )
            return False
        now = self.clock.now()
        self.heard[(system, msg.get_srcComponent())] = now
        if not self._for_us(msg):
            self.counters["not_for_us"] += 1
            return True
        handler = self._HANDLERS.get(kind)
        extra = self.manager.handlers.get(kind) if self.manager is not None else None
        if handler is None and extra is None:
            self.counters["ignored"] += 1
            return True
        self._manager_t = now
        self.counters["handled"] += 1
        try:
            if handler is not None:
                handler(self, msg)
            elif extra is not None:
                extra(msg)
            if self.manager is not None:
                self.manager.report_if_changed()
        except Exception as exc:  # one bad message must not end the device
            self.counters["handler_error"] += 1
            LOG.error("mavlink: error handling %s from %d: %r", kind, system, exc)
            if kind in ("COMMAND_LONG", "COMMAND_INT"):
                self.send(
                    messages.command_ack(
                        int(msg.command),
                        mav.MAV_RESULT_FAILED,
                        system,
                        msg.get_srcComponent(),
                    )
                )
        return True

    def silent(self, who: tuple[int, int]) -> bool:
        """True when (system, component) ``who`` has not been heard for MANAGER_TIMEOUT_S."""
        t = self.heard.get(who)
        return t is None or self.clock.now() - t > MANAGER_TIMEOUT_S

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
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.manager is not None and not self.manager.obeys(source):
            self.counters["not_in_control"] += 1
            return
        rates = (msg.angular_velocity_x, msg.angular_velocity_y, msg.angular_velocity_z)
        self.command_attitude(msg.q, int(msg.flags), rates)

    def command_attitude(
        self,
        q_wxyz: Sequence[float],
        flags: int,
        rates_frd: Sequence[float],
        rate_for_s: float | None = None,
        commander: tuple[int, int] | None = None,
    ) -> bool:
        """Obey one attitude setpoint in MAVLink's terms (GIMBAL_DEVICE_SET_ATTITUDE's
        fields): the quaternion (w, x, y, z, FRD; NaN: ignore), the GIMBAL_DEVICE_FLAGS and
        the rates (rad/s, roll/pitch/yaw rates as :mod:`.rates` defines them; used when the
        quaternion is NaN) held for ``rate_for_s`` s (None: ``rate_timeout_s``, the
        device-level dead-man; with ``commander``, also only while that system is heard).
        Returns False for a setpoint the protocol does not allow (counted ``invalid``);
        nothing moves then."""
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
        roll, pitch, yaw = (float(r) for r in rate_from_mavlink(rates))
        self._setpoint, self._stopped = None, (False, False, False)
        self._flags, self.fallback = _VEHICLE_FRAME, False
        if rate_for_s is None:
            timeout = self.settings.rate_timeout_s
            rate_for_s = DEAD_MAN_S if timeout is None else timeout
        if self.rates.start([yaw, pitch, roll], rate_for_s, commander):
            self.last_goal_t = self.clock.now()
        return True

    def _orientation(self) -> Quaternion:
        state = self.state()
        return state.orientation if state is not None else Quaternion.identity()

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
        self.rates.cancel()
        state = self.state()
        seed = state.goal if state is not None else np.zeros(3)
        joints, self._stopped = reachable_joints(self.geometry, body, seed)
        if self._call(self.live.set_joint_target, joints):
            self.last_goal_t = self.clock.now()

    # -- commands -------------------------------------------------------------------------

    def _on_command(self, msg: Any) -> None:
        cmd = command_of(msg)
        message_id = whole(cmd.param(1), 0, (1 << 24) - 1)
        message_id = -1 if message_id is None else message_id
        reply: list[Any] = []
        if cmd.command == mav.MAV_CMD_REQUEST_MESSAGE:
            message = self._requested(message_id)
            result = mav.MAV_RESULT_DENIED if message is None else mav.MAV_RESULT_ACCEPTED
            reply = [] if message is None else [message]
        elif cmd.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self.schedule.set(message_id, cmd.param(2))
        elif cmd.command == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            interval = self.schedule.get(message_id)
            result = mav.MAV_RESULT_ACCEPTED if interval is not None else mav.MAV_RESULT_DENIED
            if interval is not None:
                reply = [messages.message_interval(message_id, interval)]
        else:
            managed = self.manager.command(cmd) if self.manager is not None else None
            result = mav.MAV_RESULT_UNSUPPORTED if managed is None else managed
        holder = self.manager.in_control() if self.manager is not None else None
        detail = holder[0] if result == mav.MAV_RESULT_TEMPORARILY_REJECTED and holder else 0
        self.send(messages.command_ack(cmd.command, result, *cmd.source, result_param2=detail))
        for message in reply:
            self.send(message)

    def _requested(self, message_id: int) -> Any:
        if message_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION:
            return self.information()
        if message_id == _STATUS:
            return self.status()
        if message_id == _HEARTBEAT:
            return self.heartbeat()
        return self.manager.requested(message_id) if self.manager is not None else None

    _HANDLERS: ClassVar[dict[str, Callable[[GimbalDevice, Any], None]]] = {
        "HEARTBEAT": _on_heartbeat,
        "AUTOPILOT_STATE_FOR_GIMBAL_DEVICE": _on_autopilot_state,
        "GIMBAL_DEVICE_SET_ATTITUDE": _on_set_attitude,
        "COMMAND_LONG": _on_command,
        "COMMAND_INT": _on_command,
    }

    # -- sending --------------------------------------------------------------------------

    def tick(self) -> None:
        """Send what is due now, keep a held rate going; fall back to follow when the
        vehicle attitude went stale."""
        if (
            self._setpoint is not None
            and self._setpoint[1] & LOCK_FLAGS
            and not self.fallback
            and self.vehicle_attitude() is None
        ):
            self._apply_setpoint()
        self.rates.tick()
        if self.manager is not None:
            self.manager.report_if_changed()
        for message_id in self.schedule.due():
            if message_id == _HEARTBEAT:
                self.send(self.heartbeat())
            elif message_id == _STATUS:
                self.send(self.status())
            elif message_id == _MANAGER_STATUS and self.manager is not None:
                self.send(self.manager.status())

    def next_due(self) -> float:
        """Clock time when :meth:`tick` has something to do next."""
        due = min(self.schedule.next_due(), self.rates.due())
        return due if math.isfinite(due) else self.clock.now() + HEARTBEAT_INTERVAL_S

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
        if self.fault is None and self._last_state.fault:  # (a state was read: no fault kept)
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
            at_limit = np.logical_or(state.at_limit, self._stopped).tolist()  # per joint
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
            world = joint_axes_world(self.geometry, state.joints)  # (float arrays: LiveStateLike)
            omega = (q * body.inverse()).rotate(world @ state.velocities)
            yaw_rate, pitch_rate, roll_rate = euler_rates_of(omega, q)
            omega = np.array([roll_rate, pitch_rate, yaw_rate])  # REP 103 signs, see .rates
        vehicle = self.vehicle_attitude()
        delta_yaw = -float(vehicle.as_euler("ZYX")[0]) if vehicle is not None else math.nan
        return messages.attitude_status(
            now - self.started,
            self.current_flags(),
            to_mavlink_q(q),
            rate_to_mavlink(omega),  # (roll, pitch, yaw) rates: the same sign changes
            self.failure_flags(),
            delta_yaw,
            self.gimbal_device_id,
        )

    def current_flags(self) -> int:
        """The GIMBAL_DEVICE_FLAGS in effect now (the locks only while they can be kept)."""
        if self.fallback or self.vehicle_attitude() is None:
            return (self._flags & ~LOCK_FLAGS) | _VEHICLE_FRAME
        return self._flags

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
            gimbal_device_id=self.gimbal_device_id,
        )
