"""``gimbalctl doctor``, ``setup`` and ``calibrate`` in-process on the simulator (virtual clock).

For setup and calibrate the simulated servos must outlive one command, as real ones do: the
tests hand the CLI one prepared gimbal (``gimbalctl.open`` replaced) whose simulator they plug
servos into, and answer the questions through the modules' ``ask``.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.cli import calibrate as calibrate_cli
from gimbalctl.cli import main
from gimbalctl.cli import setup as setup_cli

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"
XM = "XM430-W350"


def run(capsys, *argv):
    code = main([str(a) for a in argv], clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def config(tmp_path) -> Path:
    path = tmp_path / "gimbal.toml"
    shutil.copy(SIM, path)
    return path


@pytest.fixture
def shared(config, monkeypatch):
    """One gimbal (on ``config``) that every command of the test gets, its servos unplugged."""
    g = gimbalctl.open(config, clock=simulator.VirtualClock(), connect=False)
    for servo in list(g.simulator.servos):
        g.simulator.detach(servo)

    def open_shared(path=None, port=None, *, clock=None, connect=True):
        g.reload_config(path)
        if connect:
            g.connect()
        return g

    monkeypatch.setattr(gimbalctl, "open", open_shared)
    return g


def joints_of(path: Path) -> dict[str, dict]:
    return {j["name"]: j for j in tomllib.loads(path.read_text())["joint"]}


# --- doctor --------------------------------------------------------------------------------------


def test_doctor_passes_on_the_simulator_and_says_what_connect_will_set(capsys):
    code, out, _ = run(capsys, "doctor")
    assert code == 0
    summary = "all 24 checks passed (6 settings will be written at the next connect)"
    assert out.splitlines()[-1] == summary
    code, out, _ = run(capsys, "--json", "doctor")
    doc = json.loads(out)
    assert (code, doc["ok"]) == (0, True)
    assert {c["status"] for c in doc["checks"]} == {"pass", "set at connect"}


def test_doctor_fails_with_exit_4_and_the_fix(capsys, config):
    text = config.read_text() + '\n[[simulator.faults]]\nkind = "overheat"\nservo_id = 2\n'
    config.write_text(text)
    code, out, _ = run(capsys, "--config", config, "doctor")
    assert code == 4
    assert "FAIL  ID 2 temperature: 85 °C (limit 80 °C)" in out
    assert "FAIL  ID 2 Hardware Error Status: 0x04 (overheating error)" in out
    assert "      fix: let it cool with torque off" in out
    assert out.splitlines()[-1].startswith("2 of 24 failed")


def test_doctor_reads_the_host_facts_from_the_given_roots(capsys, tmp_path):
    device = tmp_path / "dev" / "ttyUSB0"
    device.parent.mkdir()
    device.write_text("")
    node = tmp_path / "sys/bus/usb-serial/devices/ttyUSB0"
    node.mkdir(parents=True)
    (node / "latency_timer").write_text("16\n")
    (tmp_path / "proc").mkdir()
    code, out, _ = run(
        capsys,
        "--port",
        device,
        "--json",
        "doctor",
        "--sysfs-root",
        tmp_path / "sys",
        "--proc-root",
        tmp_path / "proc",
    )
    doc = json.loads(out)
    assert code == 4
    checks = {c["name"]: c for c in doc["checks"]}
    assert checks["port exists"]["ok"] and checks["port free"]["ok"]
    assert checks["latency timer"]["status"] == "fail"
    assert checks["latency timer"]["fix"].startswith(f"echo 1 | sudo tee {node}/latency_timer")
    assert "servos found" not in checks  # the port is not opened until the host is right


# --- setup ---------------------------------------------------------------------------------------


def test_setup_scan_lists_every_servo(capsys):
    code, out, _ = run(capsys, "--json", "setup", "--scan", "--protocol", "2")
    assert code == 0
    servos = json.loads(out)["servos"]
    assert [(s["id"], s["baudrate"], s["model"]) for s in servos] == [
        (1, 1_000_000, XM),
        (2, 1_000_000, XM),
        (3, 1_000_000, XM),
    ]


def test_setup_assign_sets_one_servo_up_and_writes_the_config(capsys, config, shared):
    servo = shared.simulator.attach("XL430-W250")  # fresh, and not the configured model
    code, out, err = run(capsys, "--config", config, "setup", "--assign", "pitch=5")
    assert code == 0, err
    assert out.splitlines() == [
        "pitch: ID 1 XL430-W250 (firmware 48) at 57600 bps, Protocol 2.0 -> ID 5 at 1000000 bps",
        f"wrote {config}",
    ]
    assert (servo.id, servo.baudrate) == (5, 1_000_000)
    pitch = joints_of(config)["pitch"]
    assert (pitch["id"], pitch["model"]) == (5, "XL430-W250")


def test_setup_asks_for_one_joint_after_another(capsys, config, shared, monkeypatch):
    questions = []
    plugged = []

    def plug_next(question):
        questions.append(question)
        plugged.append(shared.simulator.attach(XM, position=1000 + 500 * len(plugged)))
        return ""

    monkeypatch.setattr(setup_cli, "ask", plug_next)
    code, out, err = run(capsys, "--config", config, "--json", "setup", "--baud", "2000000")
    assert code == 0, err
    assert questions == [
        f"Connect only the {n} servo (those set up may stay), press Enter "
        for n in ("yaw", "pitch", "roll")
    ]
    assert [(s.id, s.baudrate) for s in plugged] == [(1, 2_000_000), (2, 2_000_000), (3, 2_000_000)]
    doc = json.loads(out)
    assert [s["now"]["id"] for s in doc["servos"]] == [1, 2, 3]
    assert tomllib.loads(config.read_text())["bus"]["baudrate"] == 2_000_000


def test_setup_refuses_without_a_config_file_and_without_a_terminal(
    capsys, config, shared, monkeypatch
):
    code, _, err = run(capsys, "setup", "--assign", "yaw")
    assert code == 2 and "give --config" in err

    def no_terminal(_question):
        raise EOFError

    monkeypatch.setattr(setup_cli, "ask", no_terminal)
    code, _, err = run(capsys, "--config", config, "setup")
    assert code == 2 and "--assign JOINT=ID" in err
    code, _, err = run(capsys, "--config", config, "setup", "--assign", "tilt=4")
    assert code == 2 and "no joint 'tilt'" in err


# --- calibrate -----------------------------------------------------------------------------------


def plug_three(shared, positions):
    servos = []
    for sid, position in zip((1, 2, 3), positions, strict=True):
        servo = shared.simulator.attach(XM, sid, baudrate=1_000_000, position=position)
        servos.append(servo)
    return servos


def test_calibrate_measures_zeros_asks_directions_and_writes_them(
    capsys, config, shared, monkeypatch
):
    plug_three(shared, (2082, 1957, 2105))
    answers = iter(["", "y", "maybe", "y", "n"])  # Enter; yaw yes; pitch (asked again) yes; roll no
    asked = []

    def answer(question):
        asked.append(question)
        return next(answers)

    monkeypatch.setattr(calibrate_cli, "ask", answer)
    code, out, err = run(capsys, "--config", config, "calibrate")
    assert code == 0, err
    assert asked[1:] == [
        "Did the camera turn LEFT (counter-clockwise seen from above)? [y/n] ",
        "Did the camera tilt DOWN (the lens toward the floor)? [y/n] ",
        "Did the camera tilt DOWN (the lens toward the floor)? [y/n] ",
        "Did the camera roll with its LEFT side going UP (clockwise seen from behind the "
        "camera)? [y/n] ",
    ]
    joints = joints_of(config)
    assert {n: (j["zero_tick"], j["direction"]) for n, j in joints.items()} == {
        "yaw": (2082, 1),
        "pitch": (1957, 1),
        "roll": (2105, -1),
    }
    assert "yaw    zero_tick 2048 -> 2082 (+3.0 deg), direction +1" in out
    assert "roll   zero_tick 2048 -> 2105 (+5.0 deg), direction -1 (direction reversed)" in out


def test_calibrate_yes_takes_the_present_pose_and_keeps_the_directions(
    capsys, config, shared, monkeypatch
):
    servos = plug_three(shared, (2000, 2100, 2200))

    def never(_question):
        raise AssertionError("--yes asks nothing")

    monkeypatch.setattr(calibrate_cli, "ask", never)
    code, out, err = run(capsys, "--config", config, "--json", "calibrate", "--yes")
    assert code == 0, err
    assert json.loads(out)["zero_tick"] == {"yaw": 2000, "pitch": 2100, "roll": 2200}
    assert [j["direction"] for j in joints_of(config).values()] == [1, 1, 1]
    assert not any(s.torque_enabled for s in servos)
    assert [s.present_position for s in servos] == [2000, 2100, 2200]  # nothing moved


def test_calibrate_refuses_without_a_config_file(capsys):
    code, _, err = run(capsys, "calibrate", "--yes")
    assert code == 2 and "give your file with --config" in err


def test_setup_of_an_ax12a_on_protocol_1(capsys, tmp_path, monkeypatch):
    path = tmp_path / "ax.toml"
    text = SIM.read_text().replace("protocol = 2.0 ", "protocol = 1.0 ")
    for old, new in (
        ('model = "XM430-W350"', 'model = "AX-12A"'),
        ("zero_tick = 2048", "zero_tick = 512"),
        ("watchdog_ms = 100", "watchdog_ms = 0"),
        ("rate_hz = 100 ", "rate_hz = 50 "),  # 57,600 bps carries 80 Hz on this bus, not 100
    ):
        text = text.replace(old, new)
    for old in ("-170.0", "-100.0", "-150.0"):
        text = text.replace(f"min_deg = {old}", "min_deg = -140.0")
    for old in ("170.0", "100.0", "150.0"):
        text = text.replace(f"max_deg = {old}", "max_deg = 140.0")
    path.write_text(text)
    g = gimbalctl.open(path, clock=simulator.VirtualClock(), connect=False)
    for servo in list(g.simulator.servos):
        g.simulator.detach(servo)
    ax = g.simulator.attach("AX-12A", 4, baudrate=1_000_000)
    monkeypatch.setattr(gimbalctl, "open", lambda *a, **k: g)
    # a rate the config refuses is refused before anything is written
    code, _, err = run(capsys, "--config", path, "setup", "--assign", "pitch", "--baud", "500000")
    assert code == 2 and "bus.baudrate: 500000 is not one of" in err
    assert (ax.id, ax.baudrate) == (4, 1_000_000)
    code, out, err = run(capsys, "--config", path, "setup", "--assign", "pitch", "--baud", "57600")
    assert code == 0, err
    assert out.splitlines()[0] == (
        "pitch: ID 4 AX-12A (firmware 24) at 1000000 bps, Protocol 1.0 -> ID 2 at 57600 bps"
    )
    assert (ax.id, ax.baudrate) == (2, 57_143)  # 2 Mbps / 35: the AX-12A's nearest rate
    assert tomllib.loads(path.read_text())["bus"]["baudrate"] == 57_600


@pytest.mark.parametrize("command", ["setup", "calibrate"])
@pytest.mark.parametrize("given", ["sim", str(ROOT / "gimbalctl" / "data" / "sim.toml"), str(SIM)])
def test_setup_and_calibrate_refuse_to_write_a_shipped_config(capsys, command, given):
    """By name, through the package's link, or the checkout's file it links to: nothing is
    written and the message says to copy it first."""
    before = SIM.read_bytes()
    argv = ["--config", given, command] + (
        ["--assign", "yaw=1"] if command == "setup" else ["--yes"]
    )
    code, _, err = run(capsys, *argv)
    assert code == 2 and "shipped with gimbalctl; copy it first" in err
    assert SIM.read_bytes() == before
