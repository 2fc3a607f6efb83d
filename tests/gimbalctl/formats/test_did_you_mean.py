"""Unknown keys in config and waypoint files: the typo is named, with the nearest known key
("did you mean") and every key its table knows; a misspelt required key is reported as the
typo, not only as the correct key missing."""

import tomllib
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import parse_config
from gimbalctl.formats.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[3]
JOINT_KEYS = (
    "continuous, direction, id, max_accel_deg_s2, max_deg, max_jerk_deg_s3, max_speed_deg_s, "
    "min_deg, model, name, zero_tick"
)


def config_with(joint: int, old: str, new: str) -> dict:
    data = tomllib.loads((ROOT / "config" / "gimbal.toml").read_text())
    table = data["joint"][joint]
    table[new] = table.pop(old)
    return data


def test_misspelt_required_key_names_the_typo_and_the_key_it_should_be():
    data = config_with(1, "max_speed_deg_s", "max_spead_deg_s")
    with pytest.raises(ConfigError, match=r"did you mean 'max_speed_deg_s'") as info:
        parse_config(data, source="g.toml", env={})
    assert info.value.key == "joint[1].max_spead_deg_s"
    assert "required" in str(info.value)


def test_misspelt_optional_key_suggests_the_known_key_and_lists_them_all():
    data = config_with(0, "min_deg", "min_degs")
    with pytest.raises(ConfigError, match=r"unknown key; did you mean 'min_deg'") as info:
        parse_config(data, source="g.toml", env={})
    assert info.value.key == "joint[0].min_degs"
    # every key a joint table knows, also the optional one read only when present (jerk)
    assert f"(known keys here: {JOINT_KEYS})" in str(info.value)


def test_a_key_like_nothing_known_gets_no_guess():
    data = tomllib.loads((ROOT / "config" / "gimbal.toml").read_text())
    data["bus"]["colour"] = "blue"
    with pytest.raises(ConfigError, match=r"bus\.colour: unknown key; \(known keys") as info:
        parse_config(data, source="g.toml", env={})
    assert "did you mean" not in str(info.value)


def test_a_genuinely_missing_required_key_is_still_reported_as_missing():
    data = tomllib.loads((ROOT / "config" / "gimbal.toml").read_text())
    del data["joint"][2]["max_speed_deg_s"]  # max_jerk/max_accel are near, but not typos of it
    with pytest.raises(ConfigError, match=r"joint\[2\]\.max_speed_deg_s: missing \(required\)"):
        parse_config(data, source="g.toml", env={})


@pytest.mark.parametrize(
    ("text", "key", "guess"),
    [
        ("[[waypoint]]\nypr_deg = [1, 2, 3]\nhold = 1.0\n", "waypoint[0].hold", "hold_s"),
        ("[[waypoint]]\nypr_deg = [1, 2, 3]\nduration = 2\n", "waypoint[0].duration", "duration_s"),
        ("[[waypoints]]\nypr_deg = [1, 2, 3]\n", "waypoints", "waypoint"),
        ("smoth = true\n[[waypoint]]\nypr_deg = [1, 2, 3]\n", "smoth", "smooth"),
    ],
)
def test_waypoint_file_typos(tmp_path, text, key, guess):
    path = tmp_path / "w.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"did you mean '{guess}'") as info:
        load_waypoints(path)
    assert info.value.key == key and info.value.path == str(path)
