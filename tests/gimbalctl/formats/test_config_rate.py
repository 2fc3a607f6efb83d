"""control.rate_hz is refused above what the bus can carry (gimbalctl.dynamixel.budget), naming
the file, the key and the figure; every bus parameter of the file moves that figure."""

import math
import tomllib
from pathlib import Path

import pytest

from gimbalctl.dynamixel import budget
from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import bus_timing, load_config, parse_config

ROOT = Path(__file__).resolve().parents[3]
GIMBAL = ROOT / "config" / "gimbal.toml"


def data(**changes) -> dict:
    """config/gimbal.toml with ``section__key=value`` changes."""
    parsed = tomllib.loads(GIMBAL.read_text())
    for name, value in changes.items():
        section, key = name.split("__")
        parsed[section][key] = value
    return parsed


def limit(**changes) -> int:
    cfg = parse_config(data(**{"control__rate_hz": 1} | changes), env={})
    return budget.floor_hz(
        budget.max_rate_hz(bus_timing(cfg.bus, cfg.control, cfg.joints), cfg.control.status_rate_hz)
    )


def refused(rate, **changes) -> ConfigError:
    with pytest.raises(ConfigError, match=r"control\.rate_hz") as info:
        parse_config(data(control__rate_hz=rate, **changes), source="my.toml", env={})
    return info.value


def test_every_shipped_config_loads():
    for directory in (ROOT / "config", ROOT / "gimbalctl" / "data"):
        for path in directory.glob("*.toml"):
            if "[bus]" in path.read_text():
                load_config(path, env={})


def test_refusal_names_file_key_and_the_figure():
    top = limit()
    err = refused(top + 1)
    text = str(err)
    assert err.path == "my.toml" and err.key == "control.rate_hz"
    assert "my.toml" in text
    assert f"{top + 1} Hz is above the {top:,} Hz this bus can carry" in text
    assert ("(1 Mbps, 3 servos, Protocol 2.0, Fast Sync Read, Return Delay Time 0 µs, "
            "latency timer 1 ms, health reads at 5 Hz);") in text
    plain = budget.floor_hz(budget.max_rate_hz(budget.BusTiming(
        1_000_000, 3, fast_sync_read=False, latency_s=1e-3)))
    assert ("Fast Sync Read is assumed (the servos' firmware decides at connect; with Sync Read "
            f"the limit is {plain:,} Hz)") in text


def test_a_rate_just_under_the_limit_is_accepted():
    top = limit()
    assert parse_config(data(control__rate_hz=top), env={}).control.rate_hz == top
    exact = budget.max_rate_hz(budget.BusTiming(1_000_000, 3, latency_s=1e-3))
    just_under = math.nextafter(exact, 0)
    assert parse_config(data(control__rate_hz=just_under), env={}).control.rate_hz == just_under
    refused(math.nextafter(exact, math.inf))
    refused(top + 1)


def test_the_figure_follows_the_baud_rate():
    assert limit(bus__baudrate=57_600) < limit() < limit(bus__baudrate=4_000_000)
    refused(limit(bus__baudrate=57_600) + 1, bus__baudrate=57_600)


def test_the_figure_follows_the_return_delay_time():
    assert limit(control__return_delay_us=500) < limit()
    refused(limit(control__return_delay_us=500) + 1, control__return_delay_us=500)


def test_the_figure_follows_the_latency_timer_and_the_port():
    assert limit(bus__latency_timer_ms=16) < limit() < limit(bus__latency_timer_ms=0)
    # no latency timer on the simulator, a pty or TCP, whatever latency_timer_ms says
    for port in ("sim", "/dev/pts/4", "socket://127.0.0.1:5000"):
        assert limit(bus__port=port, bus__latency_timer_ms=16) == limit(bus__latency_timer_ms=0)
    # the overriding port counts, not the file's
    cfg = load_config(GIMBAL, port="sim", env={})
    assert bus_timing(cfg.bus, cfg.control, cfg.joints).latency_s == 0.0
    fine_on_sim = limit(bus__port="sim")
    with pytest.raises(ConfigError, match=r"control\.rate_hz"):
        parse_config(data(control__rate_hz=fine_on_sim), port="/dev/ttyUSB0", env={})


def test_the_figure_follows_the_health_rate():
    assert limit(control__status_rate_hz=100) < limit()
    assert limit(bus__port="sim", control__status_rate_hz=50) < limit(bus__port="sim")


def ax12(parsed: dict) -> dict:
    parsed["bus"]["protocol"] = 1.0
    for joint in parsed["joint"]:
        joint.update(model="AX-12A", zero_tick=512, min_deg=-90.0, max_deg=90.0)
        joint.pop("max_jerk_deg_s3", None)
    return parsed


def test_the_figure_follows_the_protocol_and_servo_count():
    cfg = parse_config(ax12(data()), env={})
    timing = bus_timing(cfg.bus, cfg.control, cfg.joints)
    assert timing.protocol == 1.0 and not timing.fast and timing.servos == 3
    top = budget.floor_hz(budget.max_rate_hz(timing))
    assert top < limit()
    with pytest.raises(ConfigError, match=r"above the .* \(1 Mbps, 3 servos, Protocol 1\.0, "
                                          r"a Read per servo") as info:
        parse_config(ax12(data(control__rate_hz=top + 1)), env={})
    assert "Fast Sync Read is assumed" not in str(info.value)


def test_no_constant_cap_remains():
    top = limit(bus__baudrate=4_000_000, bus__port="sim")
    assert top > 1000
    assert math.isclose(
        parse_config(data(control__rate_hz=1500, bus__baudrate=4_000_000, bus__port="sim"),
                     env={}).control.rate_hz, 1500)
