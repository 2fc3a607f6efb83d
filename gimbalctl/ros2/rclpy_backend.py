"""The rclpy backend: node ``/gimbal`` on a ROS 2 install (or the ``ros-jazzy-*`` wheels).

Publishers /joint_states and /diagnostics (reliable, volatile, depth 10), subscriptions
/gimbal/target and /gimbal/cmd_rate (best effort, which matches reliable and best-effort
writers alike), /gimbal/joint_trajectory (reliable, depth 10); services /gimbal/home
(std_srvs/Trigger) and /gimbal/set_torque (std_srvs/SetBool); parameters ``state_rate_hz``,
``diagnostics_rate_hz``, ``rate_timeout_s`` (settable at run time; a bad value is refused) and
the frames and joint prefix (read-only).

/tf and /tf_static (tf2_msgs/TFMessage): rclpy publishes them when ``tf2_msgs`` imports (a ROS
install). Without it (the PyPI wheels have no tf2_msgs) they go out through a Cyclone DDS
participant listed as node ``/<name>_tf`` when ``cyclonedds`` imports; else they are not
published, and a warning says so once.

rclpy's own signal handlers are not installed: Ctrl-C and SIGTERM are the caller's (the node
brakes, holds and releases the port before the process exits).

Owns :class:`RclpyBackend`. Imports rclpy and the ROS message packages (lazily, by type name),
the ROS 2 wing's node, messages and discovery settings; ``cyclonedds`` only for /tf without
tf2_msgs.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import math
import warnings
from dataclasses import fields, is_dataclass, replace
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from gimbalctl.formats.ros2config import Ros2Config
from gimbalctl.ros2.discovery import domain_id
from gimbalctl.ros2.node import GimbalNode

__all__ = ["RclpyBackend", "ros_class"]

with warnings.catch_warnings():  # the wheels' type support imports lark, which imports sre_*
    warnings.filterwarnings("ignore", "module 'sre_", DeprecationWarning)
    with contextlib.suppress(ImportError):  # a ROS install without it: nothing to quieten
        import rosidl_generator_py  # noqa: F401

log = logging.getLogger(__name__)

_CLASSES: dict[str, Any] = {}
_LIVE_PARAMETERS = {
    "state_rate_hz": (0.1, 500.0),
    "diagnostics_rate_hz": (0.01, 50.0),
    "rate_timeout_s": (1e-3, 10.0),
}
_READ_ONLY = ("base_frame", "camera_frame", "optical_frame", "joint_prefix")


def ros_class(ros_type: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (ImportError when not installed)."""
    cls = _CLASSES.get(ros_type)
    if cls is None:
        pkg, kind, name = ros_type.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
        _CLASSES[ros_type] = cls
    return cls


def to_ros(message: Any) -> Any:
    """The rclpy message of a :mod:`.msgs` dataclass (recursively, by field name)."""
    cls = ros_class(message.ROS_TYPE)
    out = cls()
    kinds = cls.get_fields_and_field_types()
    for f in fields(message):
        value = getattr(message, f.name)
        if kinds.get(f.name) == "octet" and isinstance(value, int):
            value = bytes([value])  # ROS ``byte``: rclpy holds it as one byte of bytes
        elif is_dataclass(value):
            value = to_ros(value)
        elif isinstance(value, list) and value and is_dataclass(value[0]):
            value = [to_ros(v) for v in value]
        setattr(out, f.name, value)
    return out


def _executor(context: Context) -> Any:
    """rclpy's events executor (C++: a fraction of the single-threaded one's cost per
    callback) where this rclpy has it (Jazzy and later), else the single-threaded one."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def _qos(kind: str, depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=(
            ReliabilityPolicy.BEST_EFFORT if kind == "best_effort" else ReliabilityPolicy.RELIABLE
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if kind == "latched" else DurabilityPolicy.VOLATILE
        ),
    )


class RclpyBackend:
    """Node ``settings.node_name`` in ``settings.namespace`` through rclpy (own context)."""

    name = "rclpy"

    def __init__(self, settings: Ros2Config) -> None:
        self.settings = settings
        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id(settings.domain_id),
            signal_handler_options=SignalHandlerOptions.NO,
        )
        try:
            self.ros = rclpy.create_node(
                settings.node_name, namespace=settings.namespace, context=self.context
            )
            self.executor = _executor(self.context)
            self.executor.add_node(self.ros)
        except BaseException:
            self.context.try_shutdown()
            raise
        self.node: GimbalNode | None = None
        self._pubs: dict[str, Any] = {}
        self._tf: Any = None  # the Cyclone node of /tf without tf2_msgs
        self._tf_writers: dict[str, Any] = {}

    def start(self, node: GimbalNode) -> None:
        """Create the topics, services and parameters of ``node``; publish /tf_static."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import QuaternionStamped, TwistStamped
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool, Trigger
        from trajectory_msgs.msg import JointTrajectory

        self.node, s, ros = node, self.settings, self.ros
        self._pubs = {
            "joint_states_topic": ros.create_publisher(
                JointState, s.topic("joint_states_topic"), _qos("reliable", 10)
            ),
            "diagnostics_topic": ros.create_publisher(
                DiagnosticArray, s.topic("diagnostics_topic"), _qos("reliable", 10)
            ),
        }
        self._start_tf()
        ros.create_subscription(
            QuaternionStamped, s.topic("target_topic"), node.on_target, _qos("best_effort", 10)
        )
        ros.create_subscription(
            TwistStamped, s.topic("rate_topic"), node.on_rate, _qos("best_effort", 10)
        )
        ros.create_subscription(
            JointTrajectory, s.topic("trajectory_topic"), node.on_trajectory, _qos("reliable", 10)
        )
        ros.create_service(Trigger, "~/home", self._home)
        ros.create_service(SetBool, "~/set_torque", self._set_torque)
        self._declare_parameters()
        self.publish("tf_static_topic", node.static_transforms())

    def _start_tf(self) -> None:
        s = self.settings
        try:
            tf_msg = ros_class("tf2_msgs/msg/TFMessage")
        except ImportError:
            tf_msg = None
        if tf_msg is not None:
            self._pubs["tf_topic"] = self.ros.create_publisher(
                tf_msg, s.topic("tf_topic"), _qos("reliable", 100)
            )
            self._pubs["tf_static_topic"] = self.ros.create_publisher(
                tf_msg, s.topic("tf_static_topic"), _qos("latched", 1)
            )
            return
        try:
            from gimbalctl.ros2.ddsnode import DdsNode
        except ImportError:
            log.warning(
                "ros2: tf2_msgs and cyclonedds do not import: /tf and /tf_static are not "
                'published (pip install "gimbalctl[ros2]", or source a ROS 2 install)'
            )
            return
        self._tf = DdsNode(f"{s.node_name}_tf", s.namespace, domain_id(s.domain_id))
        self._tf_writers = {
            "tf_topic": self._tf.writer(s.topic("tf_topic"), "tf2_msgs/msg/TFMessage",
                                        "reliable", 100),
            "tf_static_topic": self._tf.writer(
                s.topic("tf_static_topic"), "tf2_msgs/msg/TFMessage", "latched", 1
            ),
        }
        self._tf.announce()
        log.info("ros2: /tf and /tf_static through Cyclone DDS as node /%s_tf (no tf2_msgs)",
                 s.node_name)

    def publish(self, key: str, message: Any) -> None:
        """Send ``message`` (a :mod:`.msgs` dataclass) on the topic of ``key``."""
        pub = self._pubs.get(key)
        if pub is not None:
            pub.publish(to_ros(message))
            return
        writer = self._tf_writers.get(key)
        if writer is not None:
            from gimbalctl.ros2.ddstypes import to_dds

            writer.write(to_dds(message))

    def spin(self, timeout_s: float) -> None:
        """Run the callbacks that are ready, waiting at most ``timeout_s`` for the first."""
        self.executor.spin_once(timeout_sec=timeout_s)

    def _home(self, request: Any, response: Any) -> Any:
        assert self.node is not None
        response.success, response.message = self.node.call_home()
        return response

    def _set_torque(self, request: Any, response: Any) -> Any:
        assert self.node is not None
        response.success, response.message = self.node.call_set_torque(bool(request.data))
        return response

    def _declare_parameters(self) -> None:
        s = self.settings
        for name in _LIVE_PARAMETERS:
            self.ros.declare_parameter(name, float(getattr(s, name)))
        for name in _READ_ONLY:
            self.ros.declare_parameter(
                name, getattr(s, name), ParameterDescriptor(read_only=True)
            )
        self.ros.add_on_set_parameters_callback(self._set_parameters)

    def _set_parameters(self, params: list[Any]) -> SetParametersResult:
        node = self.node
        assert node is not None
        changes: dict[str, Any] = {}
        for p in params:
            if p.name not in _LIVE_PARAMETERS:
                continue
            low, high = _LIVE_PARAMETERS[p.name]
            value = p.value
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and low <= value <= high
            ):
                text = f"parameter {p.name}: {value!r} is outside [{low:g}, {high:g}]"
                log.warning("ros2: refused: %s", text)
                return SetParametersResult(successful=False, reason=text)
            changes[p.name] = float(value)
        if changes:
            node.settings = replace(node.settings, **changes)
            self.settings = node.settings
        return SetParametersResult(successful=True)

    def close(self) -> None:
        """Leave the graph and shut the context down."""
        try:
            self._tf_writers = {}
            if self._tf is not None:
                self._tf.close()
            self.executor.shutdown(timeout_sec=1.0)
            self.ros.destroy_node()
        finally:
            self.context.try_shutdown()

