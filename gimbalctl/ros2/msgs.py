"""The ROS 2 messages the node sends and receives, as plain dataclasses (no ROS import).

Each class mirrors one ROS 2 message: the same field names, in the same order, with the ROS
type name in ``ROS_TYPE`` and its RIHS01 type hash in :data:`TYPE_HASHES`. The node logic
(:mod:`.node`) builds these; a backend turns them into its own message objects by field name
(rclpy's generated classes, or the Cyclone DDS structs of :mod:`.ddstypes`). Incoming messages
are read by attribute, so a backend's own objects are read as they come.

Units are ROS's (REP 103): rad, rad/s, s and ns, quaternions (x, y, z, w).

The type hashes are ROS 2's RIHS01 (the SHA-256 of the type description, as ROS Iron and later
put in every endpoint's USER_DATA); ``tests/gimbalctl/ros2/test_wire.py`` checks every one
against the independent ``rosbags`` implementation.

Owns the message dataclasses, :data:`TYPE_HASHES` and :func:`stamp`. Imports only the standard
library.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

__all__ = [
    "TYPE_HASHES",
    "DiagnosticArray",
    "DiagnosticStatus",
    "Duration",
    "Header",
    "JointState",
    "KeyValue",
    "Quaternion",
    "TFMessage",
    "Time",
    "Transform",
    "TransformStamped",
    "Vector3",
    "stamp",
]

TYPE_HASHES: dict[str, str] = {
    "builtin_interfaces/msg/Time": (
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"
    ),
    "builtin_interfaces/msg/Duration": (
        "RIHS01_e8d009f659816f758b75334ee1a9ca5b5c0b859843261f14c7f937349599d93b"
    ),
    "std_msgs/msg/Header": (
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
    ),
    "sensor_msgs/msg/JointState": (
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    ),
    "geometry_msgs/msg/QuaternionStamped": (
        "RIHS01_381add86c6c3160644d228ca342182c7fd6c7fab11c7a85ad817a9cc22dbac6e"
    ),
    "geometry_msgs/msg/TwistStamped": (
        "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"
    ),
    "tf2_msgs/msg/TFMessage": (
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    ),
    "trajectory_msgs/msg/JointTrajectory": (
        "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"
    ),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
    ),
    "rmw_dds_common/msg/ParticipantEntitiesInfo": (
        "RIHS01_e725f4a506958c79f95dd693b965722c57b19cd18e7eff984f49561b93dc985d"
    ),
}
"""ROS type name -> RIHS01 type hash (``RIHS01_`` and 64 hex digits)."""


@dataclass
class Time:
    """builtin_interfaces/msg/Time: ``sec`` (int32) and ``nanosec`` (uint32, < 1e9)."""

    ROS_TYPE: ClassVar[str] = "builtin_interfaces/msg/Time"
    sec: int = 0
    nanosec: int = 0


@dataclass
class Duration:
    """builtin_interfaces/msg/Duration: ``sec`` (int32) and ``nanosec`` (uint32, < 1e9)."""

    ROS_TYPE: ClassVar[str] = "builtin_interfaces/msg/Duration"
    sec: int = 0
    nanosec: int = 0


@dataclass
class Header:
    """std_msgs/msg/Header: ``stamp`` and ``frame_id``."""

    ROS_TYPE: ClassVar[str] = "std_msgs/msg/Header"
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState:
    """sensor_msgs/msg/JointState: names, positions (rad), velocities (rad/s), efforts."""

    ROS_TYPE: ClassVar[str] = "sensor_msgs/msg/JointState"
    header: Header = field(default_factory=Header)
    name: list[str] = field(default_factory=list)
    position: list[float] = field(default_factory=list)
    velocity: list[float] = field(default_factory=list)
    effort: list[float] = field(default_factory=list)


@dataclass
class Vector3:
    """geometry_msgs/msg/Vector3 (m, or rad/s in a twist)."""

    ROS_TYPE: ClassVar[str] = "geometry_msgs/msg/Vector3"
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass
class Quaternion:
    """geometry_msgs/msg/Quaternion, (x, y, z, w)."""

    ROS_TYPE: ClassVar[str] = "geometry_msgs/msg/Quaternion"
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


@dataclass
class Transform:
    """geometry_msgs/msg/Transform: translation (m) and rotation."""

    ROS_TYPE: ClassVar[str] = "geometry_msgs/msg/Transform"
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped:
    """geometry_msgs/msg/TransformStamped: the pose of ``child_frame_id`` in
    ``header.frame_id``."""

    ROS_TYPE: ClassVar[str] = "geometry_msgs/msg/TransformStamped"
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage:
    """tf2_msgs/msg/TFMessage: a list of transforms."""

    ROS_TYPE: ClassVar[str] = "tf2_msgs/msg/TFMessage"
    transforms: list[TransformStamped] = field(default_factory=list)


@dataclass
class KeyValue:
    """diagnostic_msgs/msg/KeyValue."""

    ROS_TYPE: ClassVar[str] = "diagnostic_msgs/msg/KeyValue"
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus:
    """diagnostic_msgs/msg/DiagnosticStatus: ``level`` OK 0, WARN 1, ERROR 2, STALE 3."""

    ROS_TYPE: ClassVar[str] = "diagnostic_msgs/msg/DiagnosticStatus"
    OK: ClassVar[int] = 0
    WARN: ClassVar[int] = 1
    ERROR: ClassVar[int] = 2
    STALE: ClassVar[int] = 3
    level: int = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: list[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray:
    """diagnostic_msgs/msg/DiagnosticArray."""

    ROS_TYPE: ClassVar[str] = "diagnostic_msgs/msg/DiagnosticArray"
    header: Header = field(default_factory=Header)
    status: list[DiagnosticStatus] = field(default_factory=list)


def stamp(t: float) -> Time:
    """The ROS time of ``t`` s since the epoch (floor to the nanosecond; negative times, as
    ROS does, with a positive ``nanosec``)."""
    if not math.isfinite(t):
        raise ValueError(f"stamp: {t!r} is not a finite time")
    ns = math.floor(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
