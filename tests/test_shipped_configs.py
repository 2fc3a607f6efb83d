"""The shipped configs live once, in ``config/``: ``gimbalctl/data/`` holds a symbolic link to
each (setuptools copies the file it points to into the wheel), so no copy can drift."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_each_packaged_config_is_a_link_to_the_one_in_config():
    config = sorted(p.name for p in (ROOT / "config").glob("*.toml"))
    data = sorted(p.name for p in (ROOT / "gimbalctl" / "data").glob("*.toml"))
    assert config == data == ["gimbal.toml", "sim.toml", "tour.toml", "zenith.toml"]
    for name in data:
        link = ROOT / "gimbalctl" / "data" / name
        assert link.is_symlink(), f"{link} is a copy, not a link to config/{name}"
        assert os.readlink(link) == f"../../config/{name}"
        assert link.resolve() == (ROOT / "config" / name).resolve()
