"""The CLI in-process: exit codes, messages that name the bad argument or key, --json output.

The in-process simulator runs on an injected virtual clock (``main(argv, clock=...)``).
"""

import json
import math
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


def test_move_json_reports_the_final_pose(capsys):
    code, out, _ = run(capsys, "--config", SIM, "--json", "move", "--ypr", "30,20,10")
    assert code == 0
    doc = json.loads(out)
    tick = 360 / 4096
    joints = doc["status"]["joints_deg"]
    assert joints == pytest.approx({"yaw": 30.0, "pitch": 20.0, "roll": 10.0}, abs=tick)
    x, y, z, w = doc["status"]["quaternion_xyzw"]
    assert math.isclose(x * x + y * y + z * z + w * w, 1.0, rel_tol=1e-12)
    assert doc["move"]["steps"] > 0


def test_negative_angles_need_no_equals_sign(capsys):
    code, out, _ = run(capsys, "--config", SIM, "--json", "move", "--ypr", "-20,-10,0")
    assert code == 0
    assert json.loads(out)["status"]["joints_deg"]["yaw"] == pytest.approx(-20.0, abs=0.1)


@pytest.mark.parametrize(
    ("flag", "value", "yaw"),
    [
        ("--quat", "0,0,0.3826834324,0.9238795325", 45.0),
        ("--quat-wxyz", "0.9238795325,0,0,0.3826834324", 45.0),
        ("--axis-angle", "0,0,1,-30", -30.0),
        ("--look-at", "1,1,0", 45.0),
    ],
)
def test_every_orientation_form_moves_to_the_same_yaw(capsys, flag, value, yaw):
    code, out, err = run(capsys, "--config", SIM, "--json", "move", flag, value)
    assert code == 0, err
    assert json.loads(out)["status"]["joints_deg"]["yaw"] == pytest.approx(yaw, abs=0.1)


def test_status_and_scan(capsys):
    code, out, _ = run(capsys, "--config", SIM, "--json", "status")
    assert code == 0 and set(json.loads(out)["status"]["servos"]) == {"1", "2", "3"}
    code, out, _ = run(capsys, "--config", SIM, "--json", "scan")
    servos = json.loads(out)["servos"]
    assert code == 0 and list(servos) == ["1", "2", "3"]
    assert all(s["model"] == "XM430-W350" for s in servos.values())


def test_default_config_is_the_built_in_simulator(capsys):
    code, out, _ = run(capsys, "--json", "home")
    assert code == 0 and json.loads(out)["ok"] is True


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["move"], "exactly one of --ypr"),
        (["move", "--ypr", "1,2"], "--ypr '1,2': expected 3 numbers"),
        (["move", "--ypr", "a,b,c"], "--ypr 'a,b,c'"),
        (["move", "--ypr", "1,2,nan"], "finite"),
        (["move", "--quat", "0,0,0,0"], "--quat"),
        (["move", "--axis-angle", "0,0,0,30"], "zero length"),
        (["move", "--ypr", "1,2,3", "--duration", "-1"], "--duration -1.0"),
        (["move", "--ypr", "1,2,3", "--duration", "2", "--speed", "3"], "not allowed with"),
        (["torque", "sideways"], "invalid choice: 'sideways'"),
        (["fly"], "invalid choice: 'fly'"),
        (["--config", "/nonexistent.toml", "status"], "/nonexistent.toml: cannot read"),
        (["run", "/nonexistent.toml"], "/nonexistent.toml: cannot read"),
    ],
)
def test_bad_arguments_exit_2_and_name_what_is_wrong(capsys, argv, words):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert words in err


def test_bad_config_key_exits_2_naming_file_and_key(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(SIM).read_text().replace("rate_hz = 100", "rate_hz = -5"))
    code, _, err = run(capsys, "--config", str(bad), "status")
    assert code == 2
    assert f"{bad}: control.rate_hz: -5" in err


def test_bad_waypoint_key_exits_2_naming_file_and_key(capsys, tmp_path):
    tour = tmp_path / "tour.toml"
    tour.write_text("[[waypoint]]\nypr_deg = [0, 0, 0]\n[[waypoint]]\nquat = [0, 0, 1]\n")
    code, _, err = run(capsys, "--config", SIM, "run", str(tour))
    assert code == 2
    assert f"{tour}: waypoint[1].quat" in err


def test_unreachable_orientation_exits_3_and_nothing_moves(capsys):
    code, _, err = run(capsys, "--config", SIM, "move", "--ypr", "0,0,170")
    assert code == 3
    assert "roll" in err


def test_bus_fault_exits_4_naming_the_servo(capsys, tmp_path):
    faulty = tmp_path / "faulty.toml"
    faulty.write_text(
        Path(SIM).read_text() + '\n[[simulator.faults]]\nkind = "absent"\nservo_id = 2\n'
    )
    code, _, err = run(capsys, "--config", str(faulty), "status")
    assert code == 4
    assert "servo ID 2" in err


def test_plan_writes_csv_and_reports_peak_speeds(capsys, tmp_path):
    csv = tmp_path / "plan.csv"
    code, out, _ = run(
        capsys,
        "--config",
        SIM,
        "--json",
        "plan",
        str(ROOT / "config" / "zenith.toml"),
        "--csv",
        str(csv),
    )
    assert code == 0
    doc = json.loads(out)
    rows = csv.read_text().splitlines()
    assert rows[0].startswith("t_s,qx,qy,qz,qw,yaw_deg")
    assert len(rows) - 1 == doc["samples"]
    peaks = doc["peak_speed_fraction"].values()
    assert all(0 <= p <= 1.0 + 1e-9 for p in peaks) and max(peaks) > 0.5


def test_plan_plot_writes_a_png(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "plan.png"
    code, _, err = run(
        capsys, "--config", SIM, "plan", str(ROOT / "config" / "tour.toml"), "--plot", str(png)
    )
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_runs_the_tour_on_the_simulator(capsys):
    code, out, _ = run(capsys, "demo")
    assert code == 0
    assert "0 outside the joint limits" in out


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "exit codes" in out
