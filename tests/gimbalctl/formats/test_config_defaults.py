"""The config's documented defaults and bounds (README "Configuration"; issue 26: these
survived mutation): a file with only the keys that have no default reads as the defaults
say, a [mavlink] section is left to its own reader, and the bounds refuse one past them
with the file and key named.
"""

from __future__ import annotations

import math
import re

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import bus_timing, load_config, parse_config


def minimal():
    """Only what has no default: the port, and per joint name, id, model, speed and
    acceleration limits (the angle range keeps the servo's ticks from zero tick 2048)."""
    joint = {
        "model": "XM430-W350",
        "min_deg": -90.0,
        "max_deg": 90.0,
        "max_speed_deg_s": 180.0,
        "max_accel_deg_s2": 720.0,
    }
    return {
        "bus": {"port": "sim"},
        "joint": [
            {"name": n, "id": i, **joint} for i, n in ((1, "yaw"), (2, "pitch"), (3, "roll"))
        ],
    }


def test_a_minimal_file_reads_as_the_documented_defaults():
    """Catches a default changed or dropped (bus.baudrate 1000000, protocol 2.0, retries 2,
    latency timer 1; control.rate_hz 100, watchdog 100 ms, return delay 0, tolerance 0.5°,
    settle 2 s, health reads 5 Hz, no camera cap; gimbal sequence ZYX, home 0; joint
    zero_tick 2048, direction +1, not continuous)."""
    c = parse_config(minimal(), source="min.toml")
    assert (c.bus.baudrate, c.bus.protocol, c.bus.retries, c.bus.latency_timer_ms) == (
        1_000_000,
        2.0,
        2,
        1,
    )
    k = c.control
    assert (k.rate_hz, k.watchdog_s, k.return_delay_s, k.settle_timeout_s) == (100, 0.1, 0, 2.0)
    assert k.position_tolerance == pytest.approx(math.radians(0.5), rel=1e-15)
    assert (k.status_rate_hz, k.max_camera_speed) == (5, None)
    assert (c.sequence, c.home) == ("ZYX", (0.0, 0.0, 0.0))
    for j in c.joints:
        assert (j.zero_tick, j.direction, j.continuous, j.max_jerk) == (2048, 1, False, None)


def test_a_mavlink_section_is_left_to_its_own_reader():
    """Catches [mavlink] refused as an unknown section by the gimbal config's reader."""
    data = minimal() | {"mavlink": {"system_id": 1, "anything": "its reader checks it"}}
    assert parse_config(data, source="m.toml").joints


def test_return_delay_us_is_kept_in_seconds_exactly():
    data = minimal() | {"control": {"return_delay_us": 500}}
    assert parse_config(data, source="r.toml").control.return_delay_s == 500 / 1e6


@pytest.mark.parametrize(
    "section, key, value, where",
    [
        ("bus", "retries", 11, "bus.retries"),
        ("control", "status_rate_hz", 0, "control.status_rate_hz"),
        ("control", "return_delay_us", 510, "control.return_delay_us"),
        ("control", "watchdog_ms", 2560, "control.watchdog_ms"),
        ("bus", "latency_timer_ms", 17, "bus.latency_timer_ms"),
    ],
)
def test_a_value_past_its_bound_is_refused_naming_the_file_and_key(section, key, value, where):
    data = minimal()
    data.setdefault(section, {})[key] = value
    with pytest.raises(ConfigError, match=rf"b\.toml.*{where}"):
        parse_config(data, source="b.toml")


@pytest.mark.parametrize(
    "section, key, value",
    [("bus", "retries", 10), ("control", "return_delay_us", 508), ("control", "watchdog_ms", 2540)],
)
def test_a_value_at_its_bound_is_taken(section, key, value):
    data = minimal()
    data.setdefault(section, {})[key] = value
    parse_config(data, source="b.toml")


@pytest.mark.parametrize(
    "key, value, said",
    [
        ("rate_hz", 0, r"control\.rate_hz: 0 Hz is outside the allowed range \[1, 10000\] Hz"),
        ("watchdog_ms", 3000, r"control\.watchdog_ms: 3000 ms .*\[0, 2540\] ms"),
        ("watchdog_ms", -20, r"control\.watchdog_ms: -20 ms .*\[0, 2540\] ms"),
        ("return_delay_us", 600, r"control\.return_delay_us: 600 µs .*\[0, 508\] µs"),
    ],
)
def test_a_control_value_out_of_range_is_refused_in_its_unit(key, value, said):
    """docs/cli.md's units (Hz, ms, µs; a watchdog of 0 is off, below is no time at all).
    Catches the unit left out of the one-line message, or the lower bound dropped."""
    data = minimal() | {"control": {key: value}}
    with pytest.raises(ConfigError, match=rf"^u\.toml: {said}$"):
        parse_config(data, source="u.toml")


def test_a_negative_servo_id_is_refused():
    """Dynamixel IDs are 0-252 (docs/dynamixel.md). Catches the lower bound dropped."""
    data = minimal()
    data["joint"][0]["id"] = -1
    with pytest.raises(ConfigError, match=r"joint\[0\]\.id: -1 is outside the allowed range"):
        parse_config(data, source="i.toml")


def test_a_continuous_joints_zero_tick_beyond_one_turn_is_refused_naming_it():
    """A continuous joint's zero is only defined modulo a turn: a zero tick beyond one turn
    of the servo's ticks is refused, the key named, even past the Extended Position range
    (±1,048,575, docs/dynamixel.md). (The reader's own bound of 2**20 is never the one that
    refuses: the model's one-turn check is tighter.)"""
    for tick in (4096, (1 << 20) + 1):
        data = minimal()
        data["joint"][0] |= {"continuous": True, "zero_tick": tick}
        with pytest.raises(ConfigError, match=rf"joint\[0\]\.zero_tick: {tick} is outside"):
            parse_config(data, source="z.toml")


def test_load_config_names_the_file_it_refuses(tmp_path):
    """Catches the file's path left out of the message (the user must know which file)."""
    path = tmp_path / "bad gimbal.toml"
    path.write_text('[bus]\nport = "sim"\n\n[control]\nrate_hz = 0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: control\.rate_hz"):
        load_config(path, env={})


def test_fast_sync_read_is_assumed_on_protocol_2_only():
    """Fast Sync Read is a Protocol 2.0 instruction (docs/dynamixel.md §2.4): X servos on
    Protocol 1.0 have none, whatever their firmware. Catches the protocol test dropped."""
    for protocol, fast in ((2.0, True), (1.0, False)):
        data = minimal()
        data["bus"]["protocol"] = protocol
        c = parse_config(data, source="p.toml")
        assert bus_timing(c.bus, c.control, c.joints).fast_sync_read is fast
