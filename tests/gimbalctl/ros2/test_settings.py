"""The ``[ros2]`` section, the discovery settings from ROS 2's environment, the backend choice.
No DDS is started here."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError, InputError
from gimbalctl.formats.config import load_config
from gimbalctl.formats.ros2config import Ros2Config, ros2_config
from gimbalctl.ros2 import backend as backend_mod
from gimbalctl.ros2.discovery import cyclone_config, domain_id

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"


def config_with(tmp_path, section):
    text = SIM.read_text() + "\n[ros2]\n" + section + "\n"
    path = tmp_path / "g.toml"
    path.write_text(text)
    return load_config(path)


def test_defaults_are_the_documented_ones():
    s = ros2_config(load_config(SIM))
    assert replace(s, source="x") == replace(Ros2Config(), source="x")
    assert (s.node_name, s.backend, s.domain_id, s.state_rate_hz) == ("gimbal", "auto", None, 50)
    assert s.topic("joint_states_topic") == "/joint_states"
    assert s.topic("target_topic") == "/gimbal/target"


def test_keys_are_read(tmp_path):
    s = ros2_config(config_with(tmp_path, '''
node_name = "cam"
namespace = "/robot"
backend = "dds"
domain_id = 12
joint_prefix = ""
base_frame = "base_link"
state_rate_hz = 100
diagnostics_rate_hz = 0.5
rate_timeout_s = 0.5
target_topic = "cam/target"
camera_offset_m = [0.04, 0, -0.02]
'''))
    assert s.camera_offset_m == (0.04, 0.0, -0.02)
    assert (s.node_name, s.namespace, s.backend, s.domain_id) == ("cam", "/robot", "dds", 12)
    assert (s.joint_prefix, s.base_frame, s.state_rate_hz) == ("", "base_link", 100)
    assert s.topic("target_topic") == "/robot/cam/target"
    assert s.topic("tf_topic") == "/tf"


@pytest.mark.parametrize(
    ("section", "says"),
    [
        ('backend = "zenoh"', "ros2.backend"),
        ("domain_id = 233", "ros2.domain_id"),
        ('node_name = "my node"', "ros2.node_name"),
        ('namespace = "robot"', "ros2.namespace"),
        ('tf_topic = "/tf//x"', "ros2.tf_topic"),
        ('camera_frame = "gimbal_base"', "the three frames must differ"),
        ("state_rate_hz = 0", "ros2.state_rate_hz"),
        ("rate_timeout_s = -1", "ros2.rate_timeout_s"),
        ("stat_rate_hz = 5", "stat_rate_hz"),
        ('joint_prefix = "a-b"', "ros2.joint_prefix"),
        ("camera_offset_m = [0.1, 0]", "ros2.camera_offset_m: expected an array of 3"),
        ("camera_offset_m = [0, 0, nan]", "ros2.camera_offset_m: expected finite"),
        ("camera_offset_m = [0, 6, 0]", "ros2.camera_offset_m: expected each of x, y, z within"),
    ],
)
def test_bad_keys_name_the_file_and_key(tmp_path, section, says):
    with pytest.raises(ConfigError, match=r"g\.toml") as info:
        ros2_config(config_with(tmp_path, section))
    assert says in str(info.value)


def test_overrides_are_checked_like_keys():
    config = load_config(SIM)
    s = ros2_config(config, {"domain_id": 5, "node_name": None, "state_rate_hz": 20.0})
    assert (s.domain_id, s.node_name, s.state_rate_hz) == (5, "gimbal", 20.0)
    with pytest.raises(ConfigError, match="the command line: domain_id"):
        ros2_config(config, {"domain_id": 400})


def test_domain_id_follows_ros_domain_id():
    assert domain_id(3, {"ROS_DOMAIN_ID": "9"}) == 3
    assert domain_id(None, {"ROS_DOMAIN_ID": "9"}) == 9
    assert domain_id(None, {}) == 0
    with pytest.raises(InputError, match="ROS_DOMAIN_ID"):
        domain_id(None, {"ROS_DOMAIN_ID": "x"})


def parse(env):
    return ET.fromstring(cyclone_config(env))


def test_localhost_range_is_loopback_unicast_only():
    xml = parse({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert [e.get("name") for e in xml.iter("NetworkInterface")] == ["lo"]
    assert xml.find(".//AllowMulticast").text == "false"
    assert [e.get("Address") for e in xml.iter("Peer")] == ["127.0.0.1"]


def test_humbles_localhost_only_is_localhost_unless_the_range_says_otherwise():
    assert cyclone_config({"ROS_LOCALHOST_ONLY": "1"}) == cyclone_config(
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert cyclone_config({"ROS_LOCALHOST_ONLY": "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
                          ) == cyclone_config({})


def test_off_range_has_no_peers_and_no_multicast():
    xml = parse({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"})
    assert xml.find(".//AllowMulticast").text == "false"
    assert list(xml.iter("Peer")) == []


def test_static_peers_are_added():
    xml = parse({"ROS_STATIC_PEERS": "127.0.0.2; 127.0.0.3 ;"})
    assert [e.get("Address") for e in xml.iter("Peer")] == ["127.0.0.2", "127.0.0.3"]
    assert list(xml.iter("NetworkInterface")) == []  # SUBNET: Cyclone's own choice


def test_type_information_is_ignored_for_fast_dds_3():
    assert parse({}).find(".//Compatibility/IgnoreTypeInformation").text == "1.15"


def test_cyclonedds_uri_wins():
    assert cyclone_config({"CYCLONEDDS_URI": "file:///x.xml",
                           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}) is None


def test_a_bad_range_is_refused():
    with pytest.raises(InputError, match="ROS_AUTOMATIC_DISCOVERY_RANGE"):
        cyclone_config({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LAN"})


def test_auto_prefers_rclpy_then_dds(monkeypatch):
    monkeypatch.setattr(backend_mod, "_importable", lambda m: m == "cyclonedds")
    assert backend_mod.choose("auto") == "dds"
    with pytest.raises(InputError, match="rclpy does not import"):
        backend_mod.choose("rclpy")
    monkeypatch.setattr(backend_mod, "_importable", lambda m: True)
    assert backend_mod.choose("auto") == "rclpy"
    monkeypatch.setattr(backend_mod, "_importable", lambda m: False)
    with pytest.raises(InputError, match=r"pip install \"gimbalctl\[ros2\]\""):
        backend_mod.choose("auto")
