"""The ``[mavlink]`` config section: defaults, values, and errors naming the file and key."""

import math
import tomllib
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import parse_config
from gimbalctl.formats.mavlinkconfig import mavlink_config

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"


def config_with(section, tmp_path=None):
    data = tomllib.loads(SIM.read_text())
    if section is not None:
        data["mavlink"] = section
    source = str(tmp_path / "g.toml") if tmp_path is not None else "g.toml"
    return parse_config(data, source=source, env={})


def test_defaults_of_the_issue():
    s = mavlink_config(config_with(None))
    assert (s.system_id, s.component_id, s.status_rate_hz) == (1, 154, 20)
    assert s.accept_system_ids == (1,) and s.retract is None and s.signing_key is None


def test_accept_system_ids_default_to_the_own_system_id():
    assert mavlink_config(config_with({"system_id": 3})).accept_system_ids == (3,)
    s = mavlink_config(config_with({"accept_system_ids": [1, 255, 1]}))
    assert s.accept_system_ids == (1, 255)


def test_retract_pose_in_degrees_becomes_radians():
    s = mavlink_config(config_with({"retract_ypr_deg": [0, 90, 0]}))
    assert s.retract == pytest.approx((0.0, math.pi / 2, 0.0))


@pytest.mark.parametrize(
    ("section", "key", "text"),
    [
        ({"system_id": 0}, "mavlink.system_id", "outside"),
        ({"component_id": 256}, "mavlink.component_id", "outside"),
        ({"status_rate_hz": 0}, "mavlink.status_rate_hz", "outside"),
        ({"accept_system_ids": []}, "mavlink.accept_system_ids", "non-empty"),
        ({"accept_system_ids": [1, 300]}, "mavlink.accept_system_ids", "300"),
        ({"retract_ypr_deg": [0, 90]}, "mavlink.retract_ypr_deg", "3 numbers"),
        ({"sytem_id": 1}, "mavlink.sytem_id", "unknown key"),
        ({"signing_key_file": "absent.key"}, "mavlink.signing_key_file", "cannot read"),
    ],
)
def test_bad_values_name_file_and_key(section, key, text):
    with pytest.raises(ConfigError, match=text) as info:
        mavlink_config(config_with(section))
    assert info.value.key == key and info.value.path == "g.toml"


def test_signing_key_file_raw_or_hex_relative_to_the_config(tmp_path):
    (tmp_path / "raw.key").write_bytes(bytes(range(32)))
    (tmp_path / "hex.key").write_text(bytes(range(1, 33)).hex() + "\n")
    raw = mavlink_config(config_with({"signing_key_file": "raw.key"}, tmp_path))
    assert raw.signing_key == bytes(range(32))
    hexed = mavlink_config(config_with({"signing_key_file": "hex.key"}, tmp_path))
    assert hexed.signing_key == bytes(range(1, 33))


@pytest.mark.parametrize(
    ("content", "text"), [(b"short", "expected a 32-byte key"), (bytes(32), "all zero")]
)
def test_a_bad_signing_key_is_refused(tmp_path, content, text):
    (tmp_path / "bad.key").write_bytes(content)
    with pytest.raises(ConfigError, match=text) as info:
        mavlink_config(config_with({"signing_key_file": "bad.key"}, tmp_path))
    assert info.value.key == "mavlink.signing_key_file"


def test_the_main_config_accepts_the_section():
    config = config_with({"system_id": 2})  # parse_config does not refuse [mavlink]
    assert mavlink_config(config).system_id == 2


def test_with_the_manager_ground_stations_on_the_host_are_accepted_by_default():
    s = mavlink_config(config_with({"manager": True}))
    assert s.accept_system_ids == (1, 245, 255)  # own, MAVSDK's, QGroundControl's/MAVProxy's
    s = mavlink_config(config_with({"manager": True, "accept_system_ids": [7]}))
    assert s.accept_system_ids == (7,)  # a list given is the list


def test_rate_durations_and_their_limits():
    s = mavlink_config(config_with(None))
    assert (s.stream_rate_timeout_s, s.command_rate_timeout_s) == (2.0, 60)
    s = mavlink_config(config_with({"stream_rate_timeout_s": 0.5, "command_rate_timeout_s": 5}))
    assert (s.stream_rate_timeout_s, s.command_rate_timeout_s) == (0.5, 5)
    for key in ("stream_rate_timeout_s", "command_rate_timeout_s"):
        with pytest.raises(ConfigError, match=r"0 is outside the allowed range \(0, ") as info:
            mavlink_config(config_with({key: 0}))
        assert info.value.key == f"mavlink.{key}"


def test_the_signing_state_file_sits_beside_the_key_by_default(tmp_path):
    (tmp_path / "gimbal.key").write_bytes(bytes(range(1, 33)))
    s = mavlink_config(config_with({"signing_key_file": "gimbal.key"}, tmp_path))
    assert s.signing_state_file == tmp_path / "gimbal.key.timestamps"
    s = mavlink_config(
        config_with({"signing_key_file": "gimbal.key", "signing_state_file": "ts.json"}, tmp_path)
    )
    assert s.signing_state_file == tmp_path / "ts.json"
    assert mavlink_config(config_with(None)).signing_state_file is None
    with pytest.raises(ConfigError, match="needs signing_key_file") as info:
        mavlink_config(config_with({"signing_state_file": "ts.json"}, tmp_path))
    assert info.value.key == "mavlink.signing_state_file"
