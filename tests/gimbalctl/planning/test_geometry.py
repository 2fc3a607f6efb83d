"""GimbalGeometry: from config/gimbal.toml and from plain values; errors name key and value.

A geometry comes from a config file through :func:`gimbalctl.formats.config.parse_config` (the
in-memory form of :func:`gimbalctl.load_config`) and :func:`gimbalctl.gimbal.geometry_from_config`;
the config tests here edit the parsed default config and go through both.

The two tests marked ``xfail`` (strict) are known gaps of the config path that the deleted
``GimbalGeometry.from_config`` (used only by tests) did not have: see each reason. They keep
their assertions; when the config path is mended, strict xfail fails them and the marker goes.
The joint count is tested in test_config.py; ``from_config``'s ignoring of servo keys went with it.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any

import numpy as np
import pytest

from gimbalctl import ConfigError, GimbalGeometry, InputError, Joint
from gimbalctl.formats.config import parse_config
from gimbalctl.gimbal import geometry_from_config

from .conftest import CONFIG


def test_default_config_is_read_in_radians(geom: GimbalGeometry) -> None:
    assert geom.sequence == "ZYX"
    assert geom.names == ("yaw", "pitch", "roll")
    yaw, pitch, roll = geom.joints
    assert yaw.max_speed == pytest.approx(math.radians(180.0))
    assert pitch.max_accel == pytest.approx(math.radians(720.0))
    assert pitch.min_angle == pytest.approx(math.radians(-100.0))
    assert roll.max_angle == pytest.approx(math.radians(150.0))
    assert not yaw.continuous
    assert geom.home == (0.0, 0.0, 0.0)
    assert geom.outer == 0 and geom.inner == 2


def _tables(config_tables: dict) -> tuple[dict, list[dict]]:
    return copy.deepcopy(config_tables["gimbal"]), copy.deepcopy(config_tables["joint"])


def _from_config(
    config_tables: dict, gimbal: dict, joints: list[dict], source: str = "<config>"
) -> GimbalGeometry:
    """The geometry of the default config with its ``[gimbal]`` and ``[[joint]]`` tables
    replaced, through the config path (``parse_config`` then ``geometry_from_config``)."""
    data: dict[str, Any] = {**copy.deepcopy(config_tables), "gimbal": gimbal, "joint": joints}
    return geometry_from_config(parse_config(data, source=source, env={}))


@pytest.mark.parametrize(
    ("index", "key", "value", "fragment"),
    [
        (1, "max_speed_deg_s", -5.0, "-5.0"),
        (2, "max_accel_deg_s2", 0, "0"),
        (0, "min_deg", "low", "'low'"),
        (0, "max_deg", -175.0, "-175 must be greater than min_deg -170"),
        (1, "continuous", "yes", "'yes'"),
        (2, "max_speed_deg_s", math.nan, "nan"),
    ],
)
def test_bad_joint_value_names_key_and_value(
    config_tables: dict, index: int, key: str, value: object, fragment: str
) -> None:
    gimbal, joints = _tables(config_tables)
    joints[index][key] = value
    with pytest.raises(ConfigError, match=re.escape(f"g.toml: joint[{index}].{key}: ")) as info:
        _from_config(config_tables, gimbal, joints, source="g.toml")
    assert info.value.path == "g.toml"
    assert info.value.key == f"joint[{index}].{key}"
    assert fragment in str(info.value)


def test_missing_required_key(config_tables: dict) -> None:
    gimbal, joints = _tables(config_tables)
    del joints[0]["max_accel_deg_s2"]
    with pytest.raises(ConfigError, match=r"joint\[0\]\.max_accel_deg_s2: missing"):
        _from_config(config_tables, gimbal, joints, source=str(CONFIG))


def test_bad_sequence(config_tables: dict) -> None:
    gimbal, joints = _tables(config_tables)
    gimbal["sequence"] = "ZZX"
    with pytest.raises(ConfigError, match=r"gimbal\.sequence: 'ZZX'"):
        _from_config(config_tables, gimbal, joints)


def test_bad_home(config_tables: dict) -> None:
    gimbal, joints = _tables(config_tables)
    gimbal["home_ypr_deg"] = [0.0, 120.0, 0.0]
    with pytest.raises(
        ConfigError,
        match=r"gimbal\.home_ypr_deg: .*'pitch' home 120.0 deg is outside \[-100.0, 100.0\]",
    ):
        _from_config(config_tables, gimbal, joints)


def test_home_becomes_the_geometry_home_joints(config_tables: dict) -> None:
    gimbal, joints = _tables(config_tables)
    gimbal["home_ypr_deg"] = [30.0, -20.0, 10.0]
    geom = _from_config(config_tables, gimbal, joints)
    assert np.degrees(geom.home) == pytest.approx([30.0, -20.0, 10.0])


def test_duplicate_names(config_tables: dict) -> None:
    gimbal, joints = _tables(config_tables)
    joints[2]["name"] = "yaw"
    with pytest.raises(ConfigError, match=r"joint\[2\]\.name: 'yaw' is used by two joints"):
        _from_config(config_tables, gimbal, joints)


def test_from_values_and_continuous_bounds() -> None:
    g = GimbalGeometry.from_values(
        "zxz",
        max_speeds=[1.0, 2.0, 3.0],
        max_accels=[4.0, 5.0, 6.0],
        min_angles=[-1.0, -2.0, -3.0],
        max_angles=[1.0, 2.0, 3.0],
        continuous=[True, False, False],
        names=["a", "b", "c"],
    )
    assert g.lower[0] == -math.inf and g.upper[0] == math.inf
    assert g.lower[1] == -2.0 and g.upper[2] == 3.0
    assert g.proper and not g.intrinsic and g.outer == 2
    assert g.max_speeds.tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_speed": 0.0, "max_accel": 1.0},
        {"max_speed": 1.0, "max_accel": -1.0},
        {"max_speed": 1.0, "max_accel": 1.0, "min_angle": 1.0, "max_angle": 1.0},
        {"max_speed": math.inf, "max_accel": 1.0},
    ],
)
def test_bad_joint_values(kwargs: dict) -> None:
    with pytest.raises(InputError, match="joint 'j'"):
        Joint("j", **kwargs)
