"""The CLI and the planner's path choice: refusals in the user's terms (exit 3, one line naming
the request as typed, the joint, the angle asked, its range), the path kind in ``plan``,
``move --json`` and their text, and the long-arc swing over a pty in another process.

The in-process simulator runs on an injected virtual clock; the pty test waits on conditions
with bounded timeouts (fixtures in tests/conftest.py), never fixed sleeps.
"""

from __future__ import annotations

import json
import math
import sys
import tomllib
from pathlib import Path

import pytest

import simulator
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[3]
SIM = str(ROOT / "config" / "sim.toml")


def run(capsys, *argv):
    code = main(list(argv), clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    ("flag", "value", "joint", "asked", "span"),
    [
        ("--ypr", "0,120,0", "pitch", "120.000", "[-100.000, 100.000]"),
        ("--ypr", "180,0,0", "yaw", "180.000", "[-170.000, 170.000]"),
        ("--quat", "0,0,1,0", "yaw", "180.000", "[-170.000, 170.000]"),
        ("--quat-wxyz", "0.5,0,0.8660254038,0", "pitch", "120.000", "[-100.000, 100.000]"),
        ("--axis-angle", "0,0,1,180", "yaw", "180.000", "[-170.000, 170.000]"),
        ("--look-at", "-1,0,0", "yaw", "180.000", "[-170.000, 170.000]"),
    ],
)
def test_an_unreachable_move_exits_3_with_one_line_in_the_users_terms(
    capsys, flag, value, joint, asked, span
):
    code, out, err = run(capsys, "--config", SIM, "move", flag, value)
    assert code == 3 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert f"{flag} {value} is out of reach" in line
    assert f"joint '{joint}'" in line and f"{joint} would need {asked} deg" in line
    assert f"outside its range {span} deg" in line and "nearest reachable orientation" in line
    assert "moving" not in err  # refused before anything moved


@pytest.mark.parametrize("command", ["run", "plan"])
def test_an_unreachable_waypoint_in_a_file_names_the_file_and_its_index(capsys, tmp_path, command):
    tour = tmp_path / "tour.toml"
    tour.write_text(
        "[[waypoint]]\nypr_deg = [10, 0, 0]\n"
        "[[waypoint]]\naxis_angle = { axis = [0, 1, 0], angle_deg = 120 }\n"
    )
    code, _, err = run(capsys, "--config", SIM, command, str(tour))
    assert code == 3
    (line,) = err.strip().splitlines()
    assert f"{tour}: waypoint[1].axis_angle = {{axis = [0, 1, 0], angle_deg = 120}}" in line
    assert "waypoint 1, joint 'pitch'" in line and "pitch would need 120.000 deg" in line


def test_plan_reports_the_path_kind_of_every_waypoint(capsys, tmp_path):
    tour = tmp_path / "swing.toml"
    tour.write_text("[[waypoint]]\nypr_deg = [-160, 0, 0]\n[[waypoint]]\nypr_deg = [160, 0, 0]\n")
    code, out, _ = run(capsys, "--config", SIM, "--json", "plan", str(tour))
    assert code == 0
    assert json.loads(out)["paths"] == ["shortest", "long"]
    code, out, _ = run(capsys, "--config", SIM, "plan", str(tour))
    assert code == 0 and "paths: waypoint 0: shortest arc, waypoint 1: long arc" in out


def test_move_json_reports_the_path_kind(capsys):
    code, out, err = run(capsys, "--config", SIM, "--json", "move", "--ypr", "30,20,10")
    assert code == 0
    assert json.loads(out)["paths"] == ["shortest"]
    assert "(waypoint 0: shortest arc)" in err


def test_a_json_refusal_carries_the_details_the_message_gives_in_words(capsys, validate):
    code, out, _ = run(capsys, "--config", SIM, "--json", "move", "--ypr", "0,120,0")
    assert code == 3
    doc = json.loads(out)
    validate(doc)
    details = doc["details"]
    assert details["request"] == "--ypr 0,120,0" and details["joint"] == "pitch"
    assert details["needed_deg"] == pytest.approx(120.0)
    limits = tomllib.loads(Path(SIM).read_text())["joint"][1]
    assert details["range_deg"] == [limits["min_deg"], limits["max_deg"]]
    assert details["nearest_joints_deg"] == pytest.approx({"yaw": 0.0, "pitch": 100.0, "roll": 0.0})
    assert details["nearest_away_deg"] == pytest.approx(20.0)
    half = math.radians(120) / 2  # the request as a quaternion: 120 deg about y
    assert details["orientation_xyzw"] == pytest.approx([0, math.sin(half), 0, math.cos(half)])


@pytest.mark.e2e
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux ptys")
def test_yaw_minus_160_to_160_swings_through_zero_over_a_pty(pty_sim, host_config, gimbalctl_at):
    host = host_config  # the SDK's default 16 ms latency budget on the host side (conftest)
    first = gimbalctl_at(str(host), pty_sim, "move", "--ypr", "-160,0,0")
    assert first.returncode == 0, first.stderr
    swing = gimbalctl_at(str(host), pty_sim, "--json", "move", "--ypr", "160,0,0")
    assert swing.returncode == 0, swing.stderr
    doc = json.loads(swing.stdout)
    assert doc["paths"] == ["long"]
    assert doc["status"]["joints_deg"]["yaw"] == pytest.approx(160.0, abs=0.2)
    # 320 deg of pure yaw under the camera cap and the yaw's acceleration (and jerk, when
    # configured) limits of config/sim.toml: the rest-to-rest optimum (Ruckig's, or the
    # trapezoid's without a jerk limit)
    tables = tomllib.loads(Path(SIM).read_text())
    yaw = tables["joint"][0]
    v = min(yaw["max_speed_deg_s"], tables["control"]["max_camera_speed_deg_s"])
    a = yaw["max_accel_deg_s2"]
    if "max_jerk_deg_s3" in yaw:
        ruckig = pytest.importorskip("ruckig")
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [320.0]
        inp.max_velocity, inp.max_acceleration = [v], [a]
        inp.max_jerk = [yaw["max_jerk_deg_s3"]]
        out = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, out)
        swing_s = out.duration
    else:
        swing_s = 320.0 / v + v / a
    assert swing_s <= doc["move"]["planned_duration_s"] <= swing_s * 1.01 + 0.01
    assert doc["move"]["elapsed_s"] <= doc["move"]["planned_duration_s"] + 2.5
    assert math.isfinite(doc["move"]["max_tracking_error_deg"])
