# mypy: disable-error-code="call-arg"
"""The node's ROS 2 messages as Cyclone DDS types, laid out as ROS 2's DDS types are.

A ROS type ``pkg/msg/Name`` is the DDS type ``pkg::msg::dds_::Name_`` with the same fields in
the same order (CDR, XCDR1, little-endian, with the 4-byte encapsulation header), so rclpy
peers decode what these structs serialise. :func:`to_dds` turns a message of :mod:`.msgs` into
its struct by field name; :data:`BY_ROS_TYPE` maps ROS type names to structs.

Also ``rmw_dds_common/msg/ParticipantEntitiesInfo`` (topic ``ros_discovery_info``), which lists
the participant's nodes and their endpoints for the ROS 2 graph (Jazzy and later: 16-byte gids).

Owns the structs, :data:`BY_ROS_TYPE`, :func:`dds_type_name` and :func:`to_dds`. Imports
``cyclonedds`` (the ``ros2`` extra) and the ROS 2 wing's messages.
"""

# no "from __future__ import annotations": cyclonedds reads the field types at run time

from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32

__all__ = ["BY_ROS_TYPE", "dds_type_name", "to_dds"]


def dds_type_name(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=dds_type_name("builtin_interfaces/msg/Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Duration(IdlStruct, typename=dds_type_name("builtin_interfaces/msg/Duration")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=dds_type_name("std_msgs/msg/Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename=dds_type_name("sensor_msgs/msg/JointState")):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class QuaternionStamped(IdlStruct, typename=dds_type_name("geometry_msgs/msg/QuaternionStamped")):
    header: Header = field(default_factory=Header)
    quaternion: Quaternion = field(default_factory=Quaternion)


@dataclass
class Twist(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped(IdlStruct, typename=dds_type_name("geometry_msgs/msg/TwistStamped")):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class Transform(IdlStruct, typename=dds_type_name("geometry_msgs/msg/Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename=dds_type_name("geometry_msgs/msg/TransformStamped")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename=dds_type_name("tf2_msgs/msg/TFMessage")):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class JointTrajectoryPoint(
    IdlStruct, typename=dds_type_name("trajectory_msgs/msg/JointTrajectoryPoint")
):
    positions: sequence[float64] = field(default_factory=list)
    velocities: sequence[float64] = field(default_factory=list)
    accelerations: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class JointTrajectory(IdlStruct, typename=dds_type_name("trajectory_msgs/msg/JointTrajectory")):
    header: Header = field(default_factory=Header)
    joint_names: sequence[str] = field(default_factory=list)
    points: sequence[JointTrajectoryPoint] = field(default_factory=list)


@dataclass
class KeyValue(IdlStruct, typename=dds_type_name("diagnostic_msgs/msg/KeyValue")):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename=dds_type_name("diagnostic_msgs/msg/DiagnosticStatus")):
    level: uint8 = 0  # ROS ``byte``: a DDS octet
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename=dds_type_name("diagnostic_msgs/msg/DiagnosticArray")):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


@dataclass
class Gid(IdlStruct, typename=dds_type_name("rmw_dds_common/msg/Gid")):
    data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename=dds_type_name("rmw_dds_common/msg/NodeEntitiesInfo")):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: sequence[Gid] = field(default_factory=list)
    writer_gid_seq: sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(
    IdlStruct, typename=dds_type_name("rmw_dds_common/msg/ParticipantEntitiesInfo")
):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)


BY_ROS_TYPE: dict[str, type[Any]] = {
        "builtin_interfaces/msg/Time": Time,
        "builtin_interfaces/msg/Duration": Duration,
        "std_msgs/msg/Header": Header,
        "sensor_msgs/msg/JointState": JointState,
        "geometry_msgs/msg/Vector3": Vector3,
        "geometry_msgs/msg/Quaternion": Quaternion,
        "geometry_msgs/msg/QuaternionStamped": QuaternionStamped,
        "geometry_msgs/msg/Twist": Twist,
        "geometry_msgs/msg/TwistStamped": TwistStamped,
        "geometry_msgs/msg/Transform": Transform,
        "geometry_msgs/msg/TransformStamped": TransformStamped,
        "tf2_msgs/msg/TFMessage": TFMessage,
        "trajectory_msgs/msg/JointTrajectoryPoint": JointTrajectoryPoint,
        "trajectory_msgs/msg/JointTrajectory": JointTrajectory,
        "diagnostic_msgs/msg/KeyValue": KeyValue,
        "diagnostic_msgs/msg/DiagnosticStatus": DiagnosticStatus,
        "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
        "rmw_dds_common/msg/Gid": Gid,
        "rmw_dds_common/msg/NodeEntitiesInfo": NodeEntitiesInfo,
        "rmw_dds_common/msg/ParticipantEntitiesInfo": ParticipantEntitiesInfo,
}
"""ROS type name -> Cyclone DDS struct."""


def to_dds(message: Any) -> Any:
    """The Cyclone struct of a :mod:`.msgs` message (recursively, by field name)."""
    cls = BY_ROS_TYPE[message.ROS_TYPE]
    values = {}
    for f in fields(message):
        value = getattr(message, f.name)
        if is_dataclass(value):
            value = to_dds(value)
        elif isinstance(value, list) and value and is_dataclass(value[0]):
            value = [to_dds(v) for v in value]
        elif isinstance(value, list):
            value = list(value)
        values[f.name] = value
    return cls(**values)
