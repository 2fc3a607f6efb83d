"""The configuration reader at its edges (issue 26: these survived mutation of
``formats/config.py``): the keys a refusal names, the ends of each documented range, the
defaults, the sections it leaves to others, where a bad port name came from.

Truth: docs/cli.md's configuration keys and ranges (IDs 0..252 on Protocol 2.0, ``retries``
0..10, ``direction`` 1 or -1, ``home_ypr_deg`` within ±360°, a range's ``min_deg`` below its
``max_deg``, ``max_camera_speed_deg_s`` 0 for none), docs/conventions.md (a joint's range
defaults to ±180°; a tick range of 0..4095 for the XM430-W350), and config/sim.toml.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import PORT_ENV, parse_config

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
BASE = tomllib.loads(SIM.read_text(encoding="utf-8"))


def config(edit=None, **kwargs):
    """config/sim.toml edited by ``edit(data)``, parsed (source "sim.toml", no environment)."""
    data = copy.deepcopy(BASE)
    if edit is not None:
        edit(data)
    kwargs.setdefault("env", {})
    return parse_config(data, source="sim.toml", **kwargs)


def refusal(edit=None, **kwargs):
    with pytest.raises(ConfigError, match=rf"^(sim\.toml|--port|{PORT_ENV}): ") as info:
        config(edit, **kwargs)
    return str(info.value)


def test_a_refusal_names_the_key_that_is_wrong():
    """Two joints with one name: ``joint[1].name``; two joints: ``joint``; no [bus]: ``bus``."""
    assert refusal(lambda d: d["joint"][1].update(name="yaw")) == (
        "sim.toml: joint[1].name: 'yaw' is used by two joints"
    )
    assert refusal(lambda d: d["joint"].pop()) == (
        "sim.toml: joint: a gimbal has 3 joints, the file lists 2"
    )
    assert refusal(lambda d: d.pop("bus")) == "sim.toml: bus: missing (required)"


def test_the_ros2_section_is_left_to_the_ros2_reader():
    """A ``[ros2]`` section is not this reader's: it is accepted as it is."""
    assert config(lambda d: d.update(ros2={"node_name": "gimbal"})).joints


def test_the_ends_of_the_documented_ranges_are_accepted_and_one_past_them_refused():
    """IDs 0 and 252 are accepted, 253 refused; ``retries`` 0 accepted; ``direction`` -1
    accepted; ``home_ypr_deg`` 360° accepted, 360.5° refused; ``min_deg`` equal to
    ``max_deg`` refused."""
    assert config(lambda d: d["joint"][0].update(id=0)).joints[0].servo_id == 0
    assert config(lambda d: d["joint"][0].update(id=252)).joints[0].servo_id == 252
    assert "joint[0].id" in refusal(lambda d: d["joint"][0].update(id=253))
    assert config(lambda d: d["bus"].update(retries=0)).bus.retries == 0
    assert config(lambda d: d["joint"][1].update(direction=-1)).joints[1].direction == -1
    home = config(lambda d: d["gimbal"].update(home_ypr_deg=[360.0, 0.0, 0.0])).home
    assert home[0] == pytest.approx(2 * math.pi)
    assert "home_ypr_deg" in refusal(lambda d: d["gimbal"].update(home_ypr_deg=[360.5, 0, 0]))
    assert refusal(lambda d: d["joint"][0].update(min_deg=10.0, max_deg=10.0)) == (
        "sim.toml: joint[0].max_deg: 10 must be greater than min_deg 10"
    )


def test_a_zero_tick_at_either_end_of_the_models_ticks_is_accepted():
    """zero_tick 0 with the range [0°, 90°] and 4095 with [-90°, 0°] map into the
    XM430-W350's 0..4095: accepted."""

    def low(d):
        d["joint"][0].update(zero_tick=0, min_deg=0.0, max_deg=90.0)

    def high(d):
        d["joint"][0].update(zero_tick=4095, min_deg=-90.0, max_deg=0.0)

    assert config(low).joints[0].zero_tick == 0
    assert config(high).joints[0].zero_tick == 4095


def test_a_joint_range_defaults_to_a_half_turn_either_way():
    """A continuous joint (its angle keys bound no tick range) without ``min_deg`` and
    ``max_deg``: -180° to 180°."""

    def no_range(d):
        del d["joint"][2]["min_deg"], d["joint"][2]["max_deg"]
        d["joint"][2]["continuous"] = True

    joint = config(no_range).joints[2]
    assert (joint.min_angle, joint.max_angle) == (-math.pi, math.pi)


def test_a_camera_speed_cap_below_one_degree_per_second_is_kept():
    """``max_camera_speed_deg_s`` 0.5 is a cap of 0.5 °/s (only 0 means none)."""
    cap = config(lambda d: d["control"].update(max_camera_speed_deg_s=0.5)).control
    assert cap.max_camera_speed == pytest.approx(math.radians(0.5))
    none = config(lambda d: d["control"].update(max_camera_speed_deg_s=0)).control
    assert none.max_camera_speed is None


def test_a_port_name_with_a_space_is_a_name_and_a_bad_one_says_where_it_came_from():
    """A space is not a control character: "/tmp/my gimbal" is a port name. A control
    character is refused naming where the name came from: the file's key, ``--port``, or
    the environment variable."""
    assert config(lambda d: d["bus"].update(port="/tmp/my gimbal")).bus.port == "/tmp/my gimbal"
    bad = "/tmp/a\x01b"
    tail = f"{bad!r} contains a NUL byte or a control character; no device has that name"
    assert refusal(lambda d: d["bus"].update(port=bad)) == f"sim.toml: bus.port: {tail}"
    assert refusal(port=bad) == f"--port: {tail}"
    assert refusal(env={PORT_ENV: bad}) == f"{PORT_ENV}: {tail}"


def test_a_parsed_config_keeps_its_source_and_the_file_as_read():
    data = copy.deepcopy(BASE)
    parsed = parse_config(data, env={})
    assert parsed.source == "<config>" and parsed.raw == data


def test_a_negative_retry_count_is_refused():
    assert "bus.retries" in refusal(lambda d: d["bus"].update(retries=-1))


def test_a_range_end_outside_the_servos_ticks_names_its_key_and_tick():
    """A single-turn XM430-W350 at zero_tick 2048: 180° is tick 4096, past its 4095."""

    def half_turn(d):
        d["joint"][2].update(max_deg=180.0)

    assert refusal(half_turn) == (
        "sim.toml: joint[2].max_deg: 180 deg is tick 4096 with zero_tick 2048 and direction "
        "+1, outside XM430-W350's ticks [0, 4095]"
    )
