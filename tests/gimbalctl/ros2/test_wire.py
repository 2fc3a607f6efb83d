"""The bytes on the wire and the type hashes, against ``rosbags`` (an independent ROS 2 CDR
serialiser and RIHS01 implementation) and, where installed, rclpy's own serialiser.

- every type hash in :data:`gimbalctl.ros2.msgs.TYPE_HASHES` equals rosbags' RIHS01 (Jazzy's
  and Kilted's definitions);
- every message the node sends or receives, serialised by the Cyclone DDS structs
  (:mod:`gimbalctl.ros2.ddstypes`, the bytes the DDS backend puts on the wire), is byte for
  byte rosbags' CDR of the same message, and rosbags' bytes deserialise to the same struct;
- rclpy's serialisation of the rclpy backend's messages decodes (by rosbags) to the same
  values (rclpy's bytes may differ in padding, so decoded messages are compared).

No DDS participant is created here: serialisation only, no network.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl.ros2 import msgs

rosbags_typesys = pytest.importorskip("rosbags.typesys", reason="rosbags is the oracle")
STORE = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)

PRIMITIVE_ARRAYS = {"float64": np.float64, "uint8": np.uint8, "char": np.uint8}


def to_rosbags(obj, ros_type=None):
    """The rosbags message of a :mod:`gimbalctl.ros2.msgs` dataclass or a Cyclone struct
    (by field name, rosbags' field table deciding numpy arrays)."""
    ros_type = ros_type or obj.ROS_TYPE
    cls = STORE.types[ros_type]
    _, defs = STORE.fielddefs[ros_type]
    values = {}
    for name, (kind, detail) in defs:
        value = getattr(obj, name)
        if kind.name == "NAME":
            value = to_rosbags(value, detail)
        elif kind.name in ("SEQUENCE", "ARRAY"):
            (inner_kind, inner), _size = detail
            if inner_kind.name == "NAME":
                value = [to_rosbags(v, inner) for v in value]
            elif inner[0] in PRIMITIVE_ARRAYS:
                value = np.array(list(value), dtype=PRIMITIVE_ARRAYS[inner[0]])
            else:
                value = list(value)
        values[name] = value
    return cls(**values)


def same(a, b, path="msg"):
    """Field-by-field equality of a rosbags message and a dataclass/struct/rclpy message."""
    if hasattr(a, "__dataclass_fields__") and not isinstance(a, np.ndarray):
        for f in fields(a):
            if not f.name.startswith("__"):  # rosbags' __msgtype__
                same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
        return
    if isinstance(a, np.ndarray | list | tuple) or (
        hasattr(b, "__len__") and not isinstance(b, str)
    ):
        a, b = list(a), list(b)
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{path}[{k}]")
        return
    if isinstance(a, float) and math.isnan(a):
        assert math.isnan(b), path
        return
    assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize("distro", ["ROS2_JAZZY", "ROS2_KILTED"])
def test_every_type_hash_is_rosbags_rihs01(distro):
    """The same hashes for Jazzy's and Kilted's message definitions (peers of both)."""
    store = rosbags_typesys.get_typestore(getattr(rosbags_typesys.Stores, distro))
    assert len(msgs.TYPE_HASHES) >= 9
    for ros_type, value in msgs.TYPE_HASHES.items():
        assert value == store.hash_rihs01(ros_type), (distro, ros_type)


def test_every_message_class_has_its_hash_or_is_nested():
    for cls in (msgs.JointState, msgs.TFMessage, msgs.DiagnosticArray):
        assert cls.ROS_TYPE in msgs.TYPE_HASHES


# -- messages --------------------------------------------------------------------------------

names = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
stamps = st.builds(msgs.Time, st.integers(-(2**31), 2**31 - 1), st.integers(0, 999_999_999))
headers = st.builds(msgs.Header, stamps, names)


@st.composite
def joint_states(draw):
    n = draw(st.integers(0, 5))
    return msgs.JointState(
        header=draw(headers),
        name=draw(st.lists(names, min_size=n, max_size=n)),
        position=draw(st.lists(floats, min_size=n, max_size=n)),
        velocity=draw(st.lists(floats, max_size=n)),
        effort=draw(st.lists(floats, max_size=2)),
    )


vectors = st.builds(msgs.Vector3, floats, floats, floats)
quaternions = st.builds(msgs.Quaternion, floats, floats, floats, floats)
transforms = st.builds(
    msgs.TransformStamped, headers, names, st.builds(msgs.Transform, vectors, quaternions)
)
tf_messages = st.builds(msgs.TFMessage, st.lists(transforms, max_size=3))
statuses = st.builds(
    msgs.DiagnosticStatus,
    st.integers(0, 3),
    names,
    names,
    names,
    st.lists(st.builds(msgs.KeyValue, names, names), max_size=4),
)
diagnostics = st.builds(msgs.DiagnosticArray, headers, st.lists(statuses, max_size=4))

ddstypes = pytest.importorskip("gimbalctl.ros2.ddstypes", reason="cyclonedds is not installed")


@settings(max_examples=60, deadline=None)
@given(st.one_of(joint_states(), tf_messages, diagnostics))
def test_sent_messages_are_rosbags_cdr_byte_for_byte(message):
    ours = ddstypes.to_dds(message).serialize()
    theirs = bytes(STORE.serialize_cdr(to_rosbags(message), message.ROS_TYPE))
    assert ours == theirs
    same(message, STORE.deserialize_cdr(ours, message.ROS_TYPE))


def test_the_three_documented_sizes():
    """Three joints' JointState is 152 B, one transform's TFMessage 108 B with ROS's usual
    names (other implementations give the same)."""
    js = msgs.JointState(
        header=msgs.Header(msgs.Time(1, 2), ""),
        name=["gimbal_yaw", "gimbal_pitch", "gimbal_roll"],
        position=[0.0] * 3,
        velocity=[0.0] * 3,
    )
    tf = msgs.TFMessage([msgs.TransformStamped(msgs.Header(msgs.Time(), "gimbal_base"),
                                               "gimbal_camera")])
    sizes = [len(ddstypes.to_dds(m).serialize()) for m in (js, tf)]
    assert sizes == [
        len(STORE.serialize_cdr(to_rosbags(m), m.ROS_TYPE)) for m in (js, tf)
    ]


def rosbags_message(ros_type, **values):
    return STORE.types[ros_type](**values)


def make(ros_type, **kw):
    """A rosbags message with defaults for every field not given."""
    _, defs = STORE.fielddefs[ros_type]
    values = {}
    for name, (kind, detail) in defs:
        if name in kw:
            values[name] = kw[name]
        elif kind.name == "NAME":
            values[name] = make(detail)
        elif kind.name == "SEQUENCE":
            (inner_kind, inner), _ = detail
            values[name] = (
                np.array([], dtype=PRIMITIVE_ARRAYS[inner[0]])
                if inner_kind.name == "BASE" and inner[0] in PRIMITIVE_ARRAYS else []
            )
        elif kind.name == "ARRAY":
            (inner_kind, inner), size = detail
            values[name] = np.zeros(size, dtype=PRIMITIVE_ARRAYS[inner[0]])
        else:
            values[name] = "" if detail[0] == "string" else 0
    return STORE.types[ros_type](**values)


def received_samples():
    """Messages the node receives, as a ROS client would send them (rosbags' bytes)."""
    header = make("std_msgs/msg/Header", frame_id="gimbal_base",
                  stamp=make("builtin_interfaces/msg/Time", sec=17, nanosec=5))
    q = make("geometry_msgs/msg/Quaternion", x=0.1, y=-0.2, z=0.3, w=math.sqrt(0.86))
    target = make("geometry_msgs/msg/QuaternionStamped", header=header, quaternion=q)
    twist = make(
        "geometry_msgs/msg/TwistStamped",
        header=header,
        twist=make("geometry_msgs/msg/Twist",
                   angular=make("geometry_msgs/msg/Vector3", x=0.0, y=0.25, z=-0.5)),
    )
    points = [
        make("trajectory_msgs/msg/JointTrajectoryPoint", positions=np.array([0.1, 0.2]),
             velocities=np.array([0.0, 0.1]),
             time_from_start=make("builtin_interfaces/msg/Duration", sec=1, nanosec=500)),
        make("trajectory_msgs/msg/JointTrajectoryPoint", positions=np.array([0.3, -0.2]),
             time_from_start=make("builtin_interfaces/msg/Duration", sec=2, nanosec=0)),
    ]
    trajectory = make("trajectory_msgs/msg/JointTrajectory", header=header,
                      joint_names=["gimbal_yaw", "gimbal_roll"], points=points)
    return [
        ("geometry_msgs/msg/QuaternionStamped", target),
        ("geometry_msgs/msg/TwistStamped", twist),
        ("trajectory_msgs/msg/JointTrajectory", trajectory),
    ]


@pytest.mark.parametrize(("ros_type", "message"), received_samples(),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_received_messages_decode_as_rosbags_encodes_them(ros_type, message):
    data = bytes(STORE.serialize_cdr(message, ros_type))
    struct = ddstypes.BY_ROS_TYPE[ros_type].deserialize(data)
    assert struct.serialize() == data
    same(message, struct)
    assert message.__msgtype__ == ros_type


def test_participant_entities_info_is_rmw_dds_commons():
    """ros_discovery_info's sample, as rmw_dds_common (Jazzy: 16-byte gids) lays it out."""
    gid = list(range(16))
    info = ddstypes.ParticipantEntitiesInfo(
        gid=ddstypes.Gid(data=gid),
        node_entities_info_seq=[
            ddstypes.NodeEntitiesInfo(
                node_namespace="/",
                node_name="gimbal",
                reader_gid_seq=[ddstypes.Gid(data=[7] * 16)],
                writer_gid_seq=[ddstypes.Gid(data=[9] * 16), ddstypes.Gid(data=gid)],
            )
        ],
    )
    ros_type = "rmw_dds_common/msg/ParticipantEntitiesInfo"
    decoded = STORE.deserialize_cdr(info.serialize(), ros_type)
    assert list(decoded.gid.data) == gid
    (node,) = decoded.node_entities_info_seq
    assert (node.node_namespace, node.node_name) == ("/", "gimbal")
    assert [list(g.data) for g in node.writer_gid_seq] == [[9] * 16, gid]
    assert bytes(STORE.serialize_cdr(to_rosbags(info, ros_type), ros_type)) == info.serialize()
    assert msgs.TYPE_HASHES[ros_type] == STORE.hash_rihs01(ros_type)


def test_rclpy_serialises_the_rclpy_backends_messages_to_the_same_values():
    pytest.importorskip("rclpy", reason="the ros-jazzy-rclpy wheels are not installed")
    from rclpy.serialization import serialize_message

    from gimbalctl.ros2.rclpy_backend import to_ros

    js = msgs.JointState(
        header=msgs.Header(msgs.Time(3, 4), "x"),
        name=["gimbal_yaw", "gimbal_pitch", "gimbal_roll"],
        position=[0.1, -0.2, 0.3],
        velocity=[1.0, 2.0, 3.0],
    )
    diag = msgs.DiagnosticArray(
        msgs.Header(msgs.Time(5, 6)),
        [msgs.DiagnosticStatus(2, "n", "m", "h", [msgs.KeyValue("k", "v")])],
    )
    for message in (js, diag):
        data = serialize_message(to_ros(message))
        assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian
        # rosbags' own decoder, without its size check: rclpy may append padding
        msgdef = STORE.get_msgdef(message.ROS_TYPE)
        decoded, end = msgdef.deserialize_cdr_le(data[4:], 0, msgdef.cls, STORE)
        assert len(data) - 4 - end < 8, (len(data), end)
        same(message, decoded)
        assert is_dataclass(message)
