"""The Cyclone DDS backend: node ``/gimbal`` without a ROS install (``gimbalctl[ros2]``).

The same topics as the rclpy backend, with the same QoS (:mod:`.rclpy_backend`), on one Cyclone
participant listed in the ROS 2 graph as the node (:class:`~.ddsnode.DdsNode`). No services
and no parameters: a bare DDS service server cannot answer rclpy's clients (the request
arrives, the reply does not correlate), so /gimbal/home and /gimbal/set_torque need rclpy.

Discovery follows ROS 2's environment (:mod:`.discovery`): ``ROS_DOMAIN_ID`` (or the config's
``domain_id``), ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_STATIC_PEERS``, ``CYCLONEDDS_URI``.

Owns :class:`DdsBackend`. Imports ``cyclonedds`` and the ROS 2 wing's DDS node, types,
discovery settings and node logic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.sub import InvalidSample
from cyclonedds.util import duration

from gimbalctl.formats.ros2config import Ros2Config
from gimbalctl.ros2.ddsnode import DdsNode
from gimbalctl.ros2.ddstypes import to_dds
from gimbalctl.ros2.discovery import domain_id
from gimbalctl.ros2.node import GimbalNode

__all__ = ["DdsBackend"]

_WRITERS = {
    "joint_states_topic": ("sensor_msgs/msg/JointState", "reliable", 10),
    "tf_topic": ("tf2_msgs/msg/TFMessage", "reliable", 100),
    "tf_static_topic": ("tf2_msgs/msg/TFMessage", "latched", 1),
    "diagnostics_topic": ("diagnostic_msgs/msg/DiagnosticArray", "reliable", 10),
}
_READERS = {
    "target_topic": ("geometry_msgs/msg/QuaternionStamped", "best_effort", 10),
    "rate_topic": ("geometry_msgs/msg/TwistStamped", "best_effort", 10),
    "trajectory_topic": ("trajectory_msgs/msg/JointTrajectory", "reliable", 10),
}


class DdsBackend:
    """Node ``settings.node_name`` on a Cyclone DDS participant of its own."""

    name = "dds"

    def __init__(self, settings: Ros2Config) -> None:
        self.settings = settings
        self.domain_id = domain_id(settings.domain_id)
        self.dds = DdsNode(settings.node_name, settings.namespace, self.domain_id)
        self._writers: dict[str, Any] = {}
        self._readers: list[tuple[Any, Callable[[Any], bool]]] = []
        self._waitset: Any = None

    def start(self, node: GimbalNode) -> None:
        """Create the topics of ``node``, announce it, publish /tf_static."""
        s = self.settings
        for key, (ros_type, qos, depth) in _WRITERS.items():
            self._writers[key] = self.dds.writer(s.topic(key), ros_type, qos, depth)
        handlers = {
            "target_topic": node.on_target,
            "rate_topic": node.on_rate,
            "trajectory_topic": node.on_trajectory,
        }
        self._waitset = WaitSet(self.dds.participant)
        for key, (ros_type, qos, depth) in _READERS.items():
            reader = self.dds.reader(s.topic(key), ros_type, qos, depth)
            self._waitset.attach(
                ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
            )
            self._readers.append((reader, handlers[key]))
        self.dds.announce()
        self.publish("tf_static_topic", node.static_transforms())

    def publish(self, key: str, message: Any) -> None:
        """Send ``message`` (a :mod:`.msgs` dataclass) on the topic of ``key``."""
        self._writers[key].write(to_dds(message))

    def spin(self, timeout_s: float) -> None:
        """Hand every sample that arrived to its handler, waiting at most ``timeout_s`` for
        the first."""
        if self._waitset is None:
            return
        self._waitset.wait(duration(seconds=max(0.0, timeout_s)))
        for reader, handle in self._readers:
            for sample in reader.take(N=64):
                if not isinstance(sample, InvalidSample):  # a writer left: no data
                    handle(sample)

    def close(self) -> None:
        """Leave the graph."""
        waitset, self._waitset = self._waitset, None
        self._readers, self._writers = [], {}
        if waitset is not None:
            waitset.__del__()
        self.dds.close()
