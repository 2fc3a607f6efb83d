"""The ROS 2 node's logic, apart from any ROS client library: messages in, live-control calls
out, state messages back.

:class:`GimbalNode` turns a received message into one call of live control (``set_target``,
``set_rate``, a planned move) and builds the messages to publish (/joint_states, /tf,
/tf_static, /diagnostics) from live control's snapshot. A backend (:mod:`.rclpy_backend`,
:mod:`.dds_backend`) only moves messages: it calls ``on_target`` / ``on_rate`` /
``on_trajectory`` from its subscriptions and :meth:`GimbalNode.tick` from a timer, and
publishes through the ``publish(key, message)`` function it handed in. Time comes from an
injected clock (loop time, for the rates) and an injected wall clock (ROS header stamps), so
the whole node runs in tests on the simulator's virtual clock.

Bad input (a target in another frame, a NaN or non-unit quaternion, an unreachable target,
unknown joint names, a trajectory out of range or out of time order, a message of the wrong
shape): nothing moves for that message, one warning line names the topic, the field and why,
and /diagnostics shows the last refusal. No message can raise out of a handler.

Owns :class:`GimbalNode`, :class:`NodeHooks` and :data:`UNIT_TOLERANCE`. Imports the ROS 2
wing's messages and joint trajectories, the planning geometry, the rotation maths, the clock
protocol, the config type of ``[ros2]`` and the error tree; never the gimbal façade, the
driver or the CLI.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gimbalctl.clock import Clock
from gimbalctl.errors import GimbalError, InputError
from gimbalctl.formats.ros2config import Ros2Config
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.ros2 import msgs
from gimbalctl.ros2.jointtraj import to_trajectory
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["OPTICAL_XYZW", "UNIT_TOLERANCE", "GimbalNode", "NodeHooks"]

log = logging.getLogger(__name__)

UNIT_TOLERANCE = 1e-3
"""A target quaternion whose norm differs from 1 by more than this is refused (a nearer one is
normalised)."""

OPTICAL_XYZW = (-0.5, 0.5, -0.5, 0.5)
"""The camera -> optical frame rotation of REP 103 (optical z = camera x forward, optical x =
camera -y right, optical y = camera -z down), (x, y, z, w)."""


@dataclass
class NodeHooks:
    """What the node does besides live control, as functions (``Gimbal.serve_ros2`` fills them).

    ``run_trajectory(traj)`` starts a planned move (returns at once; raises on a refusal);
    ``home()`` starts the move to the home pose; ``torque(on)`` switches every servo's torque;
    ``counters()`` returns the bus counters (name -> count) for /diagnostics."""

    run_trajectory: Callable[[Trajectory], None]
    home: Callable[[], None]
    torque: Callable[[bool], None]
    counters: Callable[[], Mapping[str, int]] = field(default=lambda: {})


Publish = Callable[[str, Any], None]


class GimbalNode:
    """The gimbal's ROS 2 node logic.

    Parameters
    ----------
    live : LiveControl-like
        ``set_target``, ``set_rate``, ``stop``, ``state`` (``Gimbal.live()``).
    geometry : GimbalGeometry
        The axis chain and joint ranges.
    settings : Ros2Config
        Topic names, frames, rates, dead-man time.
    joint_names : sequence of str
        The joints' config names, in joint order (published with ``settings.joint_prefix``).
    servo_ids : sequence of int
        The servos in joint order (for /diagnostics).
    rate_hz : float
        The control cycle's rate, Hz (a trajectory is sampled at it).
    clock : Clock
        Loop time, s (the simulator's virtual clock in tests).
    publish : callable
        ``publish(topic_key, message)``, topic keys as in :class:`Ros2Config`
        (``"joint_states_topic"``, ...).
    hooks : NodeHooks
        Planned moves, homing, torque, bus counters.
    wall : callable
        Wall-clock time for header stamps, s since the epoch (default ``time.time``).
    """

    def __init__(
        self,
        live: Any,
        geometry: GimbalGeometry,
        settings: Ros2Config,
        *,
        joint_names: Sequence[str],
        servo_ids: Sequence[int],
        rate_hz: float,
        clock: Clock,
        publish: Publish,
        hooks: NodeHooks,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.live, self.geometry, self.settings = live, geometry, settings
        self.names = tuple(settings.joint_prefix + n for n in joint_names)
        self.servo_ids, self.rate_hz, self.clock = tuple(servo_ids), rate_hz, clock
        self.publish, self.hooks, self.wall = publish, hooks, wall
        self.counters: Counter[str] = Counter()
        """Messages by outcome: ``target``, ``rate``, ``trajectory`` (accepted), ``refused``."""
        self.last_refusal: str | None = None
        """The text of the latest refused message, or None."""
        self.fault: str | None = None
        """The fault live control reported, or None."""
        self.torque_on = True
        self._next_state = self._next_diag = clock.now()

    # -- receiving (any thread of the backend) ----------------------------------------------

    def on_target(self, msg: Any) -> bool:
        """A geometry_msgs/QuaternionStamped in the base frame: a live target. True if taken."""
        return self._guard("target_topic", "target", lambda: self._target(msg))

    def on_rate(self, msg: Any) -> bool:
        """A geometry_msgs/TwistStamped, angular part (rad/s) in the base or camera frame: a
        rate with the dead-man time (the linear part is not used). True if taken."""
        return self._guard("rate_topic", "rate", lambda: self._rate(msg))

    def on_trajectory(self, msg: Any) -> bool:
        """A trajectory_msgs/JointTrajectory in the published joint names: a planned move
        through its points. True if taken."""
        return self._guard("trajectory_topic", "trajectory", lambda: self._trajectory(msg))

    def call_home(self) -> tuple[bool, str]:
        """The /gimbal/home service (std_srvs/Trigger): (success, message)."""
        return self._service("home", self.hooks.home, "homing")

    def call_set_torque(self, on: bool) -> tuple[bool, str]:
        """The /gimbal/set_torque service (std_srvs/SetBool): (success, message)."""

        def switch() -> None:
            self.hooks.torque(bool(on))
            self.torque_on = bool(on)

        return self._service("set_torque", switch, f"torque {'on' if on else 'off'}")

    def _target(self, msg: Any) -> None:
        frame = str(msg.header.frame_id)
        if frame != self.settings.base_frame:
            raise InputError(
                f"header.frame_id: {frame!r}, expected {self.settings.base_frame!r} (targets "
                "are orientations of the camera relative to the gimbal's base)"
            )
        q = msg.quaternion
        xyzw = [float(q.x), float(q.y), float(q.z), float(q.w)]
        if not all(math.isfinite(c) for c in xyzw):
            raise InputError(f"quaternion: {xyzw} is not finite")
        norm = math.sqrt(sum(c * c for c in xyzw))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise InputError(
                f"quaternion: norm {norm:.6g}, not a unit quaternion (tolerance "
                f"{UNIT_TOLERANCE:g})"
            )
        self.live.set_target(Quaternion.from_xyzw([c / norm for c in xyzw]))

    def _rate(self, msg: Any) -> None:
        frame = str(msg.header.frame_id)
        frames = {self.settings.base_frame: "base", self.settings.camera_frame: "camera"}
        if frame not in frames:
            raise InputError(
                f"header.frame_id: {frame!r}, expected {self.settings.base_frame!r} or "
                f"{self.settings.camera_frame!r}"
            )
        w = msg.twist.angular
        omega = [float(w.x), float(w.y), float(w.z)]
        if not all(math.isfinite(c) for c in omega):
            raise InputError(f"twist.angular: {omega} is not finite")
        self.live.set_rate(omega, frame=frames[frame], timeout_s=self.settings.rate_timeout_s)

    def _trajectory(self, msg: Any) -> None:
        state = self.live.state()
        stamp = msg.header.stamp
        stamp_s = int(stamp.sec) + int(stamp.nanosec) * 1e-9
        future = stamp_s - self.wall() if stamp_s else 0.0
        traj = to_trajectory(
            msg,
            published=self.names,
            geometry=self.geometry,
            start=[float(a) for a in state.goal],
            start_velocity=[float(v) for v in state.velocities],
            rate_hz=self.rate_hz,
            future_s=future,
        )
        self.hooks.run_trajectory(traj)

    def _guard(self, key: str, kind: str, handle: Callable[[], None]) -> bool:
        topic = self.settings.topic(key)
        try:
            handle()
        except GimbalError as exc:
            if self.fault is None and self._loop_fault() is not None:
                self.fault = self._loop_fault()
                log.error("%s: live control stopped on a fault: %s", topic, self.fault)
                return False
            self._refuse(topic, str(exc))
            return False
        except (AttributeError, TypeError, ValueError, OverflowError) as exc:
            self._refuse(topic, f"malformed message ({type(exc).__name__}: {exc})")
            return False
        self.counters[kind] += 1
        return True

    def _service(self, name: str, call: Callable[[], None], done: str) -> tuple[bool, str]:
        try:
            call()
        except GimbalError as exc:
            text = f"/{self.settings.node_name}/{name}: refused: {exc}"
            log.warning("%s", text)
            return False, str(exc)
        return True, done

    def refuse_async(self, key: str, why: str) -> None:
        """A refusal found after the handler returned (a planned move that could not start):
        logged and shown like the others."""
        self._refuse(self.settings.topic(key), why)

    def _refuse(self, topic: str, why: str) -> None:
        self.counters["refused"] += 1
        self.last_refusal = f"{topic}: {why}"
        log.warning("%s: refused, nothing moves: %s", topic, why)

    def _loop_fault(self) -> str | None:
        try:
            fault: str | None = self.live.state().fault
        except GimbalError as exc:
            return str(exc)
        return fault

    # -- publishing ----------------------------------------------------------------------------

    def next_due(self) -> float:
        """Clock time (s) of the next publication :meth:`tick` will make."""
        return min(self._next_state, self._next_diag)

    def tick(self) -> None:
        """Publish what is due now: /joint_states and /tf at ``state_rate_hz``, /diagnostics at
        ``diagnostics_rate_hz``. Never raises on a fault of live control (it is shown)."""
        now = self.clock.now()
        if now < self._next_state and now < self._next_diag:
            return
        state = self.live.state()
        if state.fault is not None:
            self.fault = state.fault
        stamp = msgs.stamp(self.wall())
        if now >= self._next_state:
            self._next_state = _next(self._next_state, now, 1.0 / self.settings.state_rate_hz)
            self.publish("joint_states_topic", self.joint_state(state, stamp))
            self.publish("tf_topic", self.transforms(state, stamp))
        if now >= self._next_diag:
            self._next_diag = _next(self._next_diag, now, 1.0 / self.settings.diagnostics_rate_hz)
            self.publish("diagnostics_topic", self.diagnostics(state, stamp))

    def joint_state(self, state: Any, stamp: msgs.Time) -> msgs.JointState:
        """/joint_states of the snapshot ``state``: present positions (rad), commanded
        velocities (rad/s), in the published joint names."""
        return msgs.JointState(
            header=msgs.Header(stamp=stamp, frame_id=""),
            name=list(self.names),
            position=[float(a) for a in state.joints],
            velocity=[float(v) for v in state.velocities],
            effort=[],
        )

    def transforms(self, state: Any, stamp: msgs.Time) -> msgs.TFMessage:
        """/tf: base -> camera, the orientation of the present joints; the translation is
        ``camera_offset_m`` (camera axes) turned into the base frame by that orientation."""
        orientation = state.orientation
        x, y, z, w = (float(c) for c in orientation.as_xyzw())
        tx, ty, tz = self.settings.camera_offset_m
        if tx or ty or tz:
            tx, ty, tz = (float(c) for c in orientation.rotate([tx, ty, tz]))
        return msgs.TFMessage(
            transforms=[
                msgs.TransformStamped(
                    header=msgs.Header(stamp=stamp, frame_id=self.settings.base_frame),
                    child_frame_id=self.settings.camera_frame,
                    transform=msgs.Transform(
                        translation=msgs.Vector3(tx, ty, tz),
                        rotation=msgs.Quaternion(x, y, z, w),
                    ),
                )
            ]
        )

    def static_transforms(self) -> msgs.TFMessage:
        """/tf_static: camera -> optical frame (REP 103: z forward, x right, y down)."""
        return msgs.TFMessage(
            transforms=[
                msgs.TransformStamped(
                    header=msgs.Header(
                        stamp=msgs.stamp(self.wall()), frame_id=self.settings.camera_frame
                    ),
                    child_frame_id=self.settings.optical_frame,
                    transform=msgs.Transform(rotation=msgs.Quaternion(*OPTICAL_XYZW)),
                )
            ]
        )

    def diagnostics(self, state: Any, stamp: msgs.Time) -> msgs.DiagnosticArray:
        """/diagnostics: one status per servo (temperature, voltage, hardware error, torque)
        and one for the node (mode, bus counters, cycles, messages, the last refusal)."""
        node = self.settings.node_name
        out = []
        for name, sid in zip(self.names, self.servo_ids, strict=True):
            health = state.health.get(sid)
            values = [msgs.KeyValue("servo_id", str(sid)), msgs.KeyValue("torque",
                                                                          _on(self.torque_on))]
            if health is None:
                level, text = msgs.DiagnosticStatus.STALE, "no health read yet"
            else:
                values += [
                    msgs.KeyValue("temperature_c", f"{health.temperature_c:g}"),
                    msgs.KeyValue("voltage_v", f"{health.voltage_v:.2f}"),
                    msgs.KeyValue("hardware_error", str(health.hardware_error)),
                    msgs.KeyValue("hardware_errors", ", ".join(health.errors)),
                ]
                bad = health.hardware_error != 0
                level = msgs.DiagnosticStatus.ERROR if bad else msgs.DiagnosticStatus.OK
                text = ", ".join(health.errors) if bad else "OK"
            out.append(
                msgs.DiagnosticStatus(
                    level=level,
                    name=f"{node}: servo {sid} ({name})",
                    message=text,
                    hardware_id=f"dynamixel:{sid}",
                    values=values,
                )
            )
        counts = {**self.hooks.counters(), "cycles": state.cycles,
                  "late_cycles": state.late_cycles, **{f"msg_{k}": v for k, v in
                                                       sorted(self.counters.items())}}
        values = [msgs.KeyValue("mode", str(state.mode))]
        values += [msgs.KeyValue(k, str(v)) for k, v in counts.items()]
        values.append(msgs.KeyValue("last_refusal", self.last_refusal or ""))
        fault = self.fault or state.fault
        if fault is not None:
            values.append(msgs.KeyValue("fault", fault))
            level, text = msgs.DiagnosticStatus.ERROR, f"stopped on a fault: {fault}"
        elif self.last_refusal is not None:
            level, text = msgs.DiagnosticStatus.WARN, f"last refusal: {self.last_refusal}"
        else:
            level, text = msgs.DiagnosticStatus.OK, f"mode {state.mode}"
        out.append(
            msgs.DiagnosticStatus(
                level=level, name=f"{node}: control", message=text, hardware_id=node,
                values=values,
            )
        )
        return msgs.DiagnosticArray(header=msgs.Header(stamp=stamp), status=out)


def _next(due: float, now: float, period: float) -> float:
    """The next due time after ``now`` on the grid ``due + k * period`` (no burst after a
    stall)."""
    due += period
    if due <= now:
        due = now + period
    return due


def _on(flag: bool) -> str:
    return "on" if flag else "off"
