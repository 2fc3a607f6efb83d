"""Writing values back into a config file: comments, layout and trailing-comment columns kept,
the result validated before the file is replaced, symbolic links followed."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pytest

from gimbalctl.errors import ConfigError
from gimbalctl.formats.configedit import edit_config, edited_text

ROOT = Path(__file__).resolve().parents[3]
GIMBAL = (ROOT / "config" / "gimbal.toml").read_text()


def test_only_the_edited_values_change_and_comments_keep_their_column():
    # 115,200 bps: shorter than the file's 1000000 and still carrying its 100 Hz (57,600 bps
    # carries 61 Hz: control.rate_hz would be refused)
    out = edited_text(GIMBAL, bus={"baudrate": 115200}, joints={"pitch": {"direction": -1}})
    changed = [(a, b) for a, b in zip(GIMBAL.splitlines(), out.splitlines(), strict=True) if a != b]
    old_bus, new_bus = changed[0]
    assert new_bus.startswith("baudrate = 115200 ")
    assert new_bus.index("#") == old_bus.index("#")  # the comment did not move
    assert changed[1:] == [("direction = 1", "direction = -1")]
    data = tomllib.loads(out)
    assert data["bus"]["baudrate"] == 115200
    assert [j["direction"] for j in data["joint"]] == [1, -1, 1]


def test_a_joint_not_in_the_file_is_named():
    with pytest.raises(ConfigError, match=r"x.toml: joint: no \[\[joint\]\] named 'tilt'"):
        edited_text(GIMBAL, source="x.toml", joints={"tilt": {"id": 4}})


def test_an_invalid_result_is_refused_naming_the_key(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(GIMBAL)
    with pytest.raises(ConfigError, match=r"g.toml: joint\[1\].id: .*252"):
        edit_config(path, joints={"pitch": {"id": 300}})
    assert path.read_text() == GIMBAL
    assert os.listdir(tmp_path) == ["g.toml"]  # no temporary file left behind


def test_a_symbolic_link_is_followed_and_stays_a_link(tmp_path):
    real = tmp_path / "real.toml"
    real.write_text(GIMBAL)
    link = tmp_path / "link.toml"
    link.symlink_to(real)
    edit_config(link, joints={"roll": {"zero_tick": 2000}})
    assert link.is_symlink()
    assert tomllib.loads(real.read_text())["joint"][2]["zero_tick"] == 2000
