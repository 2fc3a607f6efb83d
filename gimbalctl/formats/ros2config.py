"""The ``[ros2]`` section of a gimbal config: how the gimbal shows itself as a ROS 2 node.

Keys (all optional; these are the defaults)::

    [ros2]
    node_name = "gimbal"            # the node, /gimbal
    namespace = "/"                 # its namespace
    backend = "auto"                # auto (rclpy if it imports, else dds) | rclpy | dds
    domain_id = -1                  # -1: ROS_DOMAIN_ID from the environment, else 0 (0..232)
    joint_prefix = "gimbal_"        # /joint_states names: gimbal_yaw, gimbal_pitch, gimbal_roll
    base_frame = "gimbal_base"
    camera_frame = "gimbal_camera"
    optical_frame = "gimbal_camera_optical"
    camera_offset_m = [0, 0, 0]     # /tf translation: the camera frame's origin from the
                                    # axes' crossing (gimbal_base's origin), camera axes, m
    state_rate_hz = 50              # /joint_states and /tf, Hz (0.1..500)
    diagnostics_rate_hz = 1         # /diagnostics, Hz (0.01..50)
    rate_timeout_s = 0.2            # dead-man time of /gimbal/cmd_rate, s
    joint_states_topic = "/joint_states"
    tf_topic = "/tf"
    tf_static_topic = "/tf_static"
    diagnostics_topic = "/diagnostics"
    target_topic = "/gimbal/target"
    rate_topic = "/gimbal/cmd_rate"
    trajectory_topic = "/gimbal/joint_trajectory"

Topic names are ROS names: absolute (``/x``) or relative to the node's namespace (``x``);
letters, digits, ``_`` and ``/`` only. :class:`Ros2Config` holds seconds and Hz. Every error is a
:class:`~gimbalctl.errors.ConfigError` naming the file and the key.

Owns :class:`Ros2Config`, :data:`BACKENDS` and :func:`ros2_config`. Imports the TOML reader,
the config type and the error tree; must not import the ROS 2 wing (it imports this module).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from gimbalctl.formats.config import GimbalConfig
from gimbalctl.formats.tomlreader import TableReader

__all__ = ["BACKENDS", "Ros2Config", "ros2_config"]

BACKENDS = ("auto", "rclpy", "dds")
_TOPIC = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_FRAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_/]*$")
MAX_OFFSET_M = 5.0  # largest |component| of camera_offset_m, m (a gimbal, not a crane)
TOPIC_KEYS = (
    "joint_states_topic",
    "tf_topic",
    "tf_static_topic",
    "diagnostics_topic",
    "target_topic",
    "rate_topic",
    "trajectory_topic",
)


@dataclass(frozen=True)
class Ros2Config:
    """The ROS 2 node's settings (see the module docstring for the keys and defaults).

    ``domain_id`` is None when the environment (``ROS_DOMAIN_ID``) decides; ``source`` is
    the config file, for messages."""

    node_name: str = "gimbal"
    namespace: str = "/"
    backend: str = "auto"
    domain_id: int | None = None
    joint_prefix: str = "gimbal_"
    base_frame: str = "gimbal_base"
    camera_frame: str = "gimbal_camera"
    optical_frame: str = "gimbal_camera_optical"
    camera_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    state_rate_hz: float = 50.0
    diagnostics_rate_hz: float = 1.0
    rate_timeout_s: float = 0.2
    joint_states_topic: str = "/joint_states"
    tf_topic: str = "/tf"
    tf_static_topic: str = "/tf_static"
    diagnostics_topic: str = "/diagnostics"
    target_topic: str = "/gimbal/target"
    rate_topic: str = "/gimbal/cmd_rate"
    trajectory_topic: str = "/gimbal/joint_trajectory"
    source: str = "<config>"

    def topic(self, key: str) -> str:
        """The absolute name of the topic of ``key`` (e.g. ``"tf_topic"``), the namespace
        applied to a relative name."""
        name: str = getattr(self, key)
        if name.startswith("/"):
            return name
        return self.namespace.rstrip("/") + "/" + name

    def with_overrides(self, **values: Any) -> Ros2Config:
        """A copy with the keys in ``values`` that are not None replaced (CLI flags)."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})


def ros2_config(
    config: GimbalConfig, overrides: Mapping[str, Any] | None = None
) -> Ros2Config:
    """Validate the ``[ros2]`` section of ``config`` (defaults when the section is absent);
    ``overrides`` (key -> value, None: not given; e.g. from command-line flags) are checked
    as the keys are and replace them (an error names them as ``the command line: key``)."""
    settings = _parse(config.raw.get("ros2", {}), config.source, "ros2")
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    if not given:
        return settings
    flags = _parse(given, "the command line", "")
    return replace(settings, **{k: getattr(flags, k) for k in given})


def _parse(raw: Any, source: str, prefix: str) -> Ros2Config:
    t = TableReader(raw, source, prefix)
    d = Ros2Config()
    node_name = _matching(t, "node_name", d.node_name, _NAME, "a ROS name (letters, digits, _)")
    namespace = t.string("namespace", d.namespace)
    if namespace != "/" and not (namespace.startswith("/") and _TOPIC.match(namespace)):
        raise t.error("namespace", f"expected an absolute ROS namespace like /robot, got "
                      f"{namespace!r}")
    domain = t.integer("domain_id", -1, low=-1, high=232)
    if isinstance(raw, Mapping) and raw.get("joint_prefix") == "":
        t.skip("joint_prefix")
        prefix = ""  # the joints' own names
    else:
        prefix = t.string("joint_prefix", d.joint_prefix)
    if not re.match(r"^[A-Za-z0-9_]*$", prefix):
        raise t.error("joint_prefix", f"expected letters, digits and _, got {prefix!r}")
    frames = {
        key: _matching(t, key, getattr(d, key), _FRAME, "a frame id (letters, digits, _, /)")
        for key in ("base_frame", "camera_frame", "optical_frame")
    }
    if len(set(frames.values())) != 3:
        raise t.error("camera_frame", f"the three frames must differ, got {frames}")
    x, y, z = t.numbers("camera_offset_m", 3, list(d.camera_offset_m))
    if max(abs(x), abs(y), abs(z)) > MAX_OFFSET_M:
        raise t.error("camera_offset_m", f"expected each of x, y, z within ±{MAX_OFFSET_M:g} m, "
                      f"got {[x, y, z]}")
    topics = {
        key: _matching(t, key, getattr(d, key), _TOPIC, "a ROS topic name like /joint_states")
        for key in TOPIC_KEYS
    }
    settings = Ros2Config(
        node_name=node_name,
        namespace=namespace,
        backend=t.string("backend", d.backend, choices=BACKENDS),
        domain_id=None if domain == -1 else domain,
        joint_prefix=prefix,
        camera_offset_m=(x, y, z),
        state_rate_hz=t.number("state_rate_hz", d.state_rate_hz, low=0.1, high=500),
        diagnostics_rate_hz=t.number(
            "diagnostics_rate_hz", d.diagnostics_rate_hz, low=0.01, high=50
        ),
        rate_timeout_s=t.number("rate_timeout_s", d.rate_timeout_s, positive=True, high=10),
        source=source,
        **frames,
        **topics,
    )
    t.finish()
    return settings


def _matching(t: TableReader, key: str, default: str, pattern: re.Pattern[str], what: str) -> str:
    value = t.string(key, default)
    if not pattern.match(value):
        raise t.error(key, f"expected {what}, got {value!r}")
    return value
