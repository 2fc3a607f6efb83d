"""Configuration: the shipped files load, and every bad key is refused by file, key and value."""

import math
import re
import tomllib
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import PORT_ENV, default_config_path, load_config, parse_config

ROOT = Path(__file__).resolve().parents[3]
GIMBAL = ROOT / "config" / "gimbal.toml"


def base() -> dict:
    return tomllib.loads(GIMBAL.read_text())


def test_shipped_gimbal_matches_the_documented_default():
    cfg = load_config(GIMBAL, env={})
    assert cfg.bus.port == "/dev/ttyUSB0" and cfg.bus.baudrate == 1_000_000
    assert cfg.bus.protocol == 2.0
    assert [j.name for j in cfg.joints] == ["yaw", "pitch", "roll"]
    assert cfg.servo_ids == (1, 2, 3)
    assert all(j.model == "XM430-W350" and j.zero_tick == 2048 for j in cfg.joints)
    assert cfg.sequence == "ZYX"
    assert cfg.control.rate_hz == 100


def test_degrees_in_the_file_become_radians():
    cfg = load_config(GIMBAL, env={})
    pitch = cfg.joints[1]
    assert pitch.max_angle == pytest.approx(math.radians(100.0))
    assert pitch.max_speed == pytest.approx(math.radians(180.0))
    assert cfg.control.position_tolerance == pytest.approx(math.radians(0.5))


def test_sim_config_is_the_same_gimbal_on_the_simulator():
    real, sim = load_config(GIMBAL, env={}), load_config(ROOT / "config" / "sim.toml", env={})
    assert sim.bus.port == "sim"
    assert sim.joints == real.joints and sim.control == real.control


def test_packaged_default_is_the_sim_config():
    assert default_config_path().read_bytes() == (ROOT / "config" / "sim.toml").read_bytes()


def test_port_precedence_file_then_environment_then_argument():
    assert load_config(GIMBAL, env={}).bus.port == "/dev/ttyUSB0"
    assert load_config(GIMBAL, env={PORT_ENV: "/dev/ttyUSB1"}).bus.port == "/dev/ttyUSB1"
    chosen = load_config(GIMBAL, env={PORT_ENV: "/dev/ttyUSB1"}, port="sim").bus.port
    assert chosen == "sim"


def _mutated(path: list, value=None, delete=False) -> dict:
    data = base()
    node = data
    for part in path[:-1]:
        node = node[part]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "key", "words"),
    [
        (["bus", "baudrate"], 12345, "bus.baudrate", "12345"),
        (["bus", "protocol"], 3.0, "bus.protocol", "3.0"),
        (["bus", "prot"], 2.0, "bus.prot", "unknown key"),
        (["control", "rate_hz"], "fast", "control.rate_hz", "'fast'"),
        (["control", "rate_hz"], 0, "control.rate_hz", "0"),
        (["control", "watchdog_ms"], 30, "control.watchdog_ms", "multiple of 20"),
        (["control", "return_delay_us"], 3, "control.return_delay_us", "multiple of 2"),
        (["gimbal", "sequence"], "ZZX", "gimbal.sequence", "'ZZX'"),
        (["gimbal", "home_ypr_deg"], [1, 2], "gimbal.home_ypr_deg", "3 numbers"),
        (["joint", 1, "max_speed_deg_s"], -5, "joint[1].max_speed_deg_s", "[0.01, 10000] deg/s"),
        # absurd values: each refused with its range and unit (they used to run, or overflow)
        (["joint", 0, "max_speed_deg_s"], 1e308, "joint[0].max_speed_deg_s",
         "1e+308 deg/s is outside the allowed range [0.01, 10000] deg/s"),
        (["joint", 2, "max_jerk_deg_s3"], 1e-300, "joint[2].max_jerk_deg_s3",
         "1e-300 deg/s³ is outside the allowed range [0.1, 1e+08] deg/s³"),
        (["joint", 1, "max_accel_deg_s2"], 5e-324, "joint[1].max_accel_deg_s2", "deg/s²"),
        (["control", "settle_timeout_s"], 1e308, "control.settle_timeout_s",
         "1e+308 s is outside the allowed range (0, 60] s"),
        (["control", "status_rate_hz"], 1e-300, "control.status_rate_hz", "[0.01, 100] Hz"),
        (["control", "position_tolerance_deg"], 90, "control.position_tolerance_deg",
         "[0.001, 10] deg"),
        (["control", "max_camera_speed_deg_s"], 1e20, "control.max_camera_speed_deg_s",
         "[0, 10000] deg/s"),
        (["bus", "latency_timer_ms"], 17, "bus.latency_timer_ms", "17 ms is outside the "
         "allowed range [0, 16] ms"),
        (["bus", "retries"], 10**400, "bus.retries", "an integer of about 401 digits"),
        (["bus", "port"], "/dev/tty\x00USB0", "bus.port", "contains a NUL byte"),
        (["gimbal", "home_ypr_deg"], [0, 1e300, 0], "gimbal.home_ypr_deg", "within ±360 deg"),
        (["joint", 0, "min_deg"], -1e300, "joint[0].min_deg", "[-36000, 36000] deg"),
        (["joint", 1, "max_speed_deg_s"], True, "joint[1].max_speed_deg_s", "bool"),
        (["joint", 2, "direction"], 2, "joint[2].direction", "1 or -1"),
        (["joint", 0, "id"], 300, "joint[0].id", "300"),
        (["joint", 0, "max_deg"], -175.0, "joint[0].max_deg", "greater than min_deg"),
        (["joint", 2, "id"], 1, "joint[2].id", "used by two joints"),
        (["joint", 0, "max_accel_deg_s2"], float("nan"), "joint[0].max_accel_deg_s2", "finite"),
        (["joint", 1, "model"], "XM999", "joint[1].model", "unknown servo model 'XM999'"),
        (["joint", 1, "zero_tick"], 5000, "joint[1].zero_tick", "outside XM430-W350's ticks"),
        (["joint", 0, "zero_tick"], 1000, "joint[0].min_deg", "-170 deg is tick -934"),
    ],
)
def test_every_bad_value_names_file_key_and_value(path, value, key, words):
    with pytest.raises(ConfigError, match=f"^g\\.toml: {re.escape(key)}: ") as info:
        parse_config(_mutated(path, value), source="g.toml", env={})
    assert info.value.path == "g.toml"
    assert info.value.key == key
    assert words in str(info.value)


def test_missing_required_key_is_named():
    with pytest.raises(ConfigError, match=r"joint\[0\]\.name: missing"):
        parse_config(_mutated(["joint", 0, "name"], delete=True), source="g.toml", env={})


def test_wrong_joint_count_is_refused():
    data = base()
    data["joint"] = data["joint"][:2]
    with pytest.raises(ConfigError, match="3 joints"):
        parse_config(data, source="g.toml", env={})


def test_unreadable_and_malformed_files_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[bus\nport = 1")
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_config(bad)
    assert info.value.path == str(bad)
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"name = '\xe9'")
    with pytest.raises(ConfigError, match="UTF-8"):
        load_config(latin)


def test_jerk_limit_is_optional_and_defaults_from_the_acceleration_limit():
    from gimbalctl.gimbal import geometry_from_config

    raw = base()
    for joint in raw["joint"]:  # the shipped config sets it: take it out
        joint.pop("max_jerk_deg_s3", None)
    cfg = parse_config(raw, source="g.toml", env={})
    assert all(j.max_jerk is None for j in cfg.joints)
    geom = geometry_from_config(cfg)
    assert not geom.jerk_configured
    # 720 deg/s² reached in DEFAULT_JERK_RAMP_S = 0.1 s: 7200 deg/s³
    assert geom.jerk_limits == pytest.approx([math.radians(7200.0)] * 3)
    for joint in raw["joint"]:
        joint["max_jerk_deg_s3"] = 3600.0
    geom = geometry_from_config(parse_config(raw, source="g.toml", env={}))
    assert geom.jerk_configured
    assert geom.jerk_limits == pytest.approx([math.radians(3600.0)] * 3)


@pytest.mark.parametrize("value", [0, -5.0, "fast", math.inf])
def test_a_bad_jerk_limit_names_file_joint_and_key(value):
    raw = base()
    raw["joint"][1]["max_jerk_deg_s3"] = value
    with pytest.raises(ConfigError, match=r"g\.toml.*max_jerk_deg_s3"):
        parse_config(raw, source="g.toml", env={})
