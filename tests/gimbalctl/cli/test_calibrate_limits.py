"""``gimbalctl calibrate`` leaves the servos' Min/Max Position Limit registers as the config's
ranges say (issue 22): the new config's after a finished calibration, the old config's after an
interrupted one; never open at the whole turn. In-process on the simulator (virtual clock); the
servos outlive the command (one prepared gimbal is handed to the CLI)."""

from __future__ import annotations

import math
import shutil
import tomllib
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.cli import calibrate as calibrate_cli
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[3]
MIN_LIMIT, MAX_LIMIT = 52, 48  # XM430-W350 control table (e-Manual)
LEVEL = {1: 2100, 2: 1990, 3: 2070}  # where the servos sit when the camera is level


@pytest.fixture
def config(tmp_path) -> Path:
    path = tmp_path / "gimbal.toml"
    shutil.copy(ROOT / "config" / "sim.toml", path)
    with path.open("a") as fh:
        fh.write("initial_position = { " + ", ".join(f'"{i}" = {t}' for i, t in LEVEL.items())
                 + " }\n")
    return path


@pytest.fixture
def shared(config, monkeypatch):
    g = gimbalctl.open(config, clock=simulator.VirtualClock(), connect=False)

    def open_shared(path=None, port=None, *, clock=None, connect=True):
        g.reload_config(path)
        return g

    monkeypatch.setattr(gimbalctl, "open", open_shared)
    return g


def close_to(got, want, ticks=1):
    """Each servo's (min, max) within ``ticks`` of the expected (rounding at the range ends)."""
    return got.keys() == want.keys() and all(
        abs(a - b) <= ticks for i in got for a, b in zip(got[i], want[i], strict=True))


def registers(g) -> dict[int, tuple[int, int]]:
    return {i: (g.simulator.servo(i).read(MIN_LIMIT, 4), g.simulator.servo(i).read(MAX_LIMIT, 4))
            for i in (1, 2, 3)}


def ranges_of(path: Path) -> dict[int, tuple[int, int]]:
    """Each joint's tick range from its zero_tick, direction and degrees (4096 ticks a turn),
    computed here from the file, not by gimbalctl."""
    out = {}
    for j in tomllib.loads(path.read_text())["joint"]:
        ends = [j["zero_tick"] + j["direction"] * d * 4096 / 360 for d in (j["min_deg"],
                                                                           j["max_deg"])]
        out[j["id"]] = (math.ceil(min(ends) - 1e-9), math.floor(max(ends) + 1e-9))
    return out


def test_a_finished_calibration_leaves_the_new_ranges(shared, config, capsys):
    code = main(["--config", str(config), "calibrate", "--yes"], clock=simulator.VirtualClock())
    assert code == 0, capsys.readouterr().err
    zeros = {j["id"]: j["zero_tick"] for j in tomllib.loads(config.read_text())["joint"]}
    assert zeros == LEVEL
    assert close_to(registers(shared), ranges_of(config)), registers(shared)


def test_an_interrupted_calibration_leaves_the_old_ranges(shared, config, monkeypatch, capsys):
    before = config.read_text()
    answers = iter(["", KeyboardInterrupt])

    def ask(question):
        answer = next(answers)
        if answer is KeyboardInterrupt:
            raise KeyboardInterrupt
        return answer

    monkeypatch.setattr(calibrate_cli, "ask", ask)
    code = main(["--config", str(config), "calibrate"], clock=simulator.VirtualClock())
    assert code == 130, capsys.readouterr().err
    assert config.read_text() == before  # nothing written
    assert close_to(registers(shared), ranges_of(config)), registers(shared)
    assert all(r != (0, 4095) for r in registers(shared).values())
