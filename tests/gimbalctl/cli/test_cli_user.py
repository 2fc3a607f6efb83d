"""The CLI as a new user meets it (issue 14), in-process on the built-in simulator's virtual
clock: global options anywhere, a simulated gimbal that remembers its servos, validated output
paths, Ctrl-C, JSON documents (checked against the published schema), torque, relative and dry
moves, verbose output, shell completion. Every test has a private ``XDG_STATE_HOME`` (the root
conftest), so the state file starts absent."""

import importlib.abc
import importlib.metadata
import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import simulator

ROOT = Path(__file__).resolve().parents[3]
SIM = str(ROOT / "config" / "sim.toml")
TOUR = str(ROOT / "config" / "tour.toml")
TICK_DEG = 360 / 4096


def state_file() -> Path:
    return Path(os.environ["XDG_STATE_HOME"]) / "gimbalctl" / "sim-state.json"


def remembered_deg() -> dict[str, float]:
    """The state file's positions as joint angles (zero_tick 2048, 4096 ticks a turn)."""
    servos = json.loads(state_file().read_text())["servos"]
    return {
        n: (servos[i]["position"] - 2048) * TICK_DEG
        for n, i in zip(("yaw", "pitch", "roll"), ("1", "2", "3"), strict=True)
    }


# -- 1: global options before or after the subcommand; --version -------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["status", "--json"],
        ["--json", "status"],
        ["status", "--config", SIM, "--json"],
        ["--config", SIM, "status", "--port", "sim", "--json"],
        ["status", "--json", "--port", "sim"],
    ],
)
def test_global_options_before_or_after_the_subcommand(cli, argv):
    code, doc, _ = cli.json(*argv)
    assert code == 0 and doc["command"] == "status" and doc["ok"] is True
    assert set(doc["status"]["servos"]) == {"1", "2", "3"}


def test_a_global_option_after_the_subcommand_wins_over_none_before(cli, tmp_path):
    code, _, err = cli("status", "--config", str(tmp_path / "absent.toml"))
    assert code == 2 and f"{tmp_path / 'absent.toml'}: cannot read" in err
    code, _, err = cli("--config", SIM, "move", "--ypr", "1,0,0", "--port", "/dev/nonexistent-x")
    assert code == 4 and "/dev/nonexistent-x" in err


def test_version(cli):
    code, out, _ = cli("--version")
    assert code == 0 and out.strip() == f"gimbalctl {importlib.metadata.version('gimbalctl')}"


# -- 2: the built-in simulator remembers its servos; sim --reset; demo --port ------------------


def test_the_built_in_simulator_remembers_where_it_was_moved(cli):
    assert not state_file().exists()
    code, _, err = cli("move", "--ypr", "30,0,0")
    assert code == 0, err
    code, doc, _ = cli.json("--json", "status")
    assert doc["status"]["joints_deg"] == pytest.approx(
        {"yaw": 30.0, "pitch": 0.0, "roll": 0.0}, abs=0.5
    )
    assert doc["status"]["joints_deg"] == pytest.approx(remembered_deg(), abs=1e-9)
    code, _, _ = cli("move", "--ypr", "-20,10,0")
    code, doc, _ = cli.json("--json", "status")
    assert doc["status"]["joints_deg"] == pytest.approx(
        {"yaw": -20, "pitch": 10, "roll": 0}, abs=0.5
    )


def test_sim_reset_forgets_the_state(cli):
    cli("move", "--ypr", "30,0,0")
    assert state_file().exists()
    code, out, _ = cli("sim", "--reset")
    assert code == 0 and f"forgot the simulator state ({state_file()})" in out
    assert not state_file().exists()
    code, doc, _ = cli.json("--json", "status")
    assert doc["status"]["joints_deg"] == {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}
    code, doc, _ = cli.json("--json", "sim", "--reset")
    assert code == 0 and doc["removed"] is True  # the status above saved a state again
    code, doc, _ = cli.json("--json", "sim", "--reset")
    assert code == 0 and doc["removed"] is False and doc["state_file"] == str(state_file())


def test_other_configs_do_not_remember(cli):
    cli("--config", SIM, "move", "--ypr", "30,0,0")
    assert not state_file().exists()
    _code, doc, _ = cli.json("--json", "--config", SIM, "status")
    assert doc["status"]["joints_deg"]["yaw"] == 0.0


def test_a_broken_state_file_is_ignored_with_a_warning(cli):
    state_file().parent.mkdir(parents=True)
    state_file().write_text('{"version": 1, "servos": {"1": {"position": 99999, "torque": true}}}')
    code, doc, err = cli.json("--json", "status")
    assert code == 0 and doc["status"]["joints_deg"]["yaw"] == 0.0
    assert f"warning: ignoring the simulator state {state_file()}" in err
    state_file().write_text("{not json")
    code, _, err = cli("status")
    assert code == 0 and "ignoring the simulator state" in err


def test_a_state_that_cannot_be_saved_is_a_warning_not_a_failure(cli, monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_STATE_HOME", str(blocker))  # gimbalctl/ cannot be made under a file
    code, doc, err = cli.json("--json", "move", "--ypr", "10,0,0")
    assert code == 0 and doc["ok"] is True
    assert "warning: cannot save the simulator state" in err


def test_help_says_the_simulator_remembers(cli):
    code, out, _ = cli("--help")
    assert code == 0 and "remembers where its servos are" in " ".join(out.split())
    assert "sim --reset" in out


def test_demo_honours_a_port_instead_of_ignoring_it(cli, tmp_path):
    missing = tmp_path / "ttyUSB9"
    code, _, err = cli("demo", "--port", str(missing))
    assert code not in (0, 2)  # it tried that port (and nothing is there), not the simulator
    assert str(missing) in err


# -- 3: plan --plot / --csv: validated up front, 'wrote FILE', '-' for stdout ------------------


@pytest.mark.parametrize(
    ("flag", "name", "words"),
    [
        ("--plot", "x.jpgx", "--plot {p}: unknown image format 'jpgx'; use one of"),
        ("--plot", "noext", "--plot {p}: no file suffix"),
        ("--plot", "", "--plot {p}: is a directory"),
        ("--csv", "", "--csv {p}: is a directory"),
        ("--plot", "missing/x.png", "the directory"),
        ("--csv", "missing/x.csv", "the directory"),
    ],
)
def test_bad_output_paths_exit_2_before_planning(cli, tmp_path, flag, name, words):
    path = tmp_path / name if name else tmp_path
    code, out, err = cli("--config", SIM, "plan", TOUR, flag, str(path))
    assert code == 2 and out == ""
    assert words.format(p=path) in err and "Traceback" not in err
    assert sorted(tmp_path.iterdir()) == []


def test_plan_says_which_files_it_wrote(cli, tmp_path):
    csv, svg = tmp_path / "p.csv", tmp_path / "p.svg"
    code, doc, err = cli.json(
        "--json", "--config", SIM, "plan", TOUR, "--csv", str(csv), "--plot", str(svg)
    )
    assert code == 0
    assert f"wrote {csv}\n" in err and f"wrote {svg}\n" in err
    assert doc["wrote"] == [str(csv), str(svg)]
    assert "<svg" in svg.read_text()[:500]
    assert len(csv.read_text().splitlines()) == doc["samples"] + 1


def test_csv_dash_writes_to_stdout_and_the_summary_to_stderr(cli):
    code, out, err = cli("--config", SIM, "plan", TOUR, "--csv", "-")
    assert code == 0
    rows = out.splitlines()
    assert rows[0].startswith("t_s,qx,qy,qz,qw,yaw_deg")
    assert all(len(r.split(",")) == 11 for r in rows)
    assert f"{len(rows) - 1} samples" in err and "wrote <stdout>" in err


def test_stdout_cannot_carry_both_json_and_csv(cli):
    code, out, err = cli("--json", "--config", SIM, "plan", TOUR, "--csv", "-")
    assert code == 2 and "--json and '-' (stdout) both write to stdout" in err
    assert json.loads(out)["ok"] is False


# -- 4: Ctrl-C ------------------------------------------------------------------------------------


class InterruptAt(simulator.VirtualClock):
    """A virtual clock whose sleep raises KeyboardInterrupt once, at ``at`` s."""

    def __init__(self, at: float) -> None:
        super().__init__()
        self.at, self.fired = at, False

    def sleep(self, seconds: float) -> None:
        super().sleep(seconds)
        if not self.fired and self.now() >= self.at:
            self.fired = True
            raise KeyboardInterrupt


def test_interrupted_json_move_prints_json_saying_where_it_stopped(cli):
    clock = InterruptAt(0.5)
    code, doc, err = cli.json("--json", "move", "--ypr", "120,0,0", clock=clock)
    assert clock.fired and code == 130
    assert doc["ok"] is False and doc["interrupted"] is True and doc["kind"] == "KeyboardInterrupt"
    yaw = doc["status"]["joints_deg"]["yaw"]
    assert 5.0 < yaw < 115.0  # stopped on the way
    # where the simulated servos are (saved from the simulator itself) is what was reported
    assert doc["status"]["joints_deg"] == pytest.approx(remembered_deg(), abs=TICK_DEG)
    assert err.strip().endswith(
        f"the move was braked and stopped at {doc['error'].split(' at ')[1]}"
    )
    assert f"yaw {yaw:.2f}°" in err


def test_interrupted_scan_does_not_claim_a_braked_move(cli, monkeypatch):
    import gimbalctl

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(gimbalctl.Gimbal, "scan", interrupted)
    code, out, err = cli("scan")
    assert code == 130 and out == ""
    assert err == "interrupted before any move started; nothing moved\n"


def test_ctrl_c_while_the_heavy_modules_import_is_exit_130_without_a_traceback(cli, monkeypatch):
    class InterruptImport(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "gimbalctl.cli.commands":
                raise KeyboardInterrupt
            return None

    monkeypatch.delitem(sys.modules, "gimbalctl.cli.commands")
    monkeypatch.setattr(sys, "meta_path", [InterruptImport(), *sys.meta_path])
    code, out, err = cli("--json", "status")
    assert code == 130 and "Traceback" not in err
    assert err == "interrupted before any move started; nothing moved\n"
    doc = json.loads(out)
    assert doc["interrupted"] is True and doc["status"] is None and doc["command"] == "status"


# -- 6: JSON ---------------------------------------------------------------------------------------


def test_a_usage_error_with_json_prints_a_json_failure(cli):
    code, doc, err = cli.json("--json", "mvoe")
    assert code == 2 and doc["ok"] is False and doc["command"] is None
    assert doc["kind"] == "UsageError" and "invalid choice: 'mvoe'" in doc["error"]
    assert "invalid choice: 'mvoe'" in err and "did you mean 'move'?" in err


def test_a_non_unit_quaternion_warns_in_one_line_and_in_the_json(cli):
    code, doc, err = cli.json("--json", "move", "--quat", "0,0,0,2")
    assert code == 0
    [warning] = doc["warnings"]
    assert warning.startswith("--quat: quaternion") and "norm 2" in warning
    assert err.splitlines()[0] == f"warning: {warning}"
    assert ".py" not in err and "warnings.warn" not in err


def test_every_command_s_json_fits_the_schema(cli, tmp_path):
    """Real documents of every command (the conftest validates each one)."""
    docs = [
        cli.json("--json", "scan")[1],
        cli.json("--json", "torque", "off")[1],
        cli.json("--json", "move", "--ypr", "10,5,0")[1],
        cli.json("--json", "run", "zenith")[1],
        cli.json("--json", "home")[1],
        cli.json("--json", "plan", "tour")[1],
        cli.json("--json", "move", "--dry-run", "--ypr", "30,0,0")[1],
        cli.json("--json", "move", "--ypr", "0,0,170")[1],  # refused: limits
        cli.json("--json", "sim", "--reset")[1],
        cli.json("--json", "demo")[1],
    ]
    assert [d["command"] for d in docs] == [
        "scan",
        "torque",
        "move",
        "run",
        "home",
        "plan",
        "move",
        "move",
        "sim",
        "demo",
    ]
    assert [d["ok"] for d in docs] == [True] * 7 + [False, True, True]
    assert docs[7]["kind"] == "LimitError"
    assert docs[1]["torque"] == {"1": False, "2": False, "3": False}
    for doc in (docs[2], docs[3], docs[4], docs[9]):  # per-joint values are objects
        assert set(doc["move"]["final_error_deg"]) == {"yaw", "pitch", "roll"}
        assert set(doc["status"]["joints_deg"]) == {"yaw", "pitch", "roll"}


def test_the_schema_rejects_what_the_old_output_looked_like(validate):
    import jsonschema

    old_move = {"ok": True, "move": {"final_error_deg": [0.1, 0.2, 0.3]}, "status": {}}
    with pytest.raises(jsonschema.ValidationError, match="schema_version"):
        validate(old_move)
    doc = {"ok": True, "schema_version": 1, "command": "plan", "warnings": [], "wrote": []}
    with pytest.raises(jsonschema.ValidationError, match="duration_s"):
        validate(doc)


def _scipy_target(table: dict) -> Rotation | None:
    if "ypr_deg" in table:
        return Rotation.from_euler("ZYX", table["ypr_deg"], degrees=True)
    if "quat" in table:
        return Rotation.from_quat(table["quat"])
    if "axis_angle" in table:
        axis = np.asarray(table["axis_angle"]["axis"], float)
        angle = math.radians(table["axis_angle"]["angle_deg"])
        return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle)
    return None  # look_at: not re-derived here


def test_plan_json_arrival_times_and_peak_speeds_agree_with_the_trajectory(cli, tmp_path):
    csv = tmp_path / "tour.csv"
    code, doc, _ = cli.json("--json", "--config", SIM, "plan", TOUR, "--csv", str(csv))
    assert code == 0
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, quats, joints = data[:, 0], data[:, 1:5], data[:, 5:8]
    tables = tomllib.loads(Path(TOUR).read_text())["waypoint"]
    assert [w["index"] for w in doc["waypoints"]] == list(range(len(tables)))
    period = 1 / doc["rate_hz"]
    departed = 0.0
    for row, table in zip(doc["waypoints"], tables, strict=True):
        assert row["hold_s"] == table.get("hold_s", 0.0)
        assert row["departure_s"] == pytest.approx(row["arrival_s"] + row["hold_s"], abs=1e-9)
        assert row["arrival_s"] >= departed + period - 1e-9  # in order, each one a move away
        departed = row["departure_s"]
        target = _scipy_target(table)
        if target is None:
            continue
        k = int(np.argmin(np.abs(t - row["arrival_s"])))
        assert t[k] == pytest.approx(row["arrival_s"], abs=1e-9)  # a sample time
        angle = [(Rotation.from_quat(quats[j]).inv() * target).magnitude() for j in range(len(t))]
        assert angle[k] < math.radians(0.05)  # there on arrival
        window = angle[k - 20 : k + 2]  # 0.2 s before it to one sample after: none nearer
        assert angle[k] <= min(window) + 1e-8
        assert angle[k - 20] > math.radians(0.05)  # 0.2 s before it was still on the way
        if row["hold_s"]:
            hold = angle[k : k + round(row["hold_s"] * doc["rate_hz"])]
            assert max(hold) < 1e-6  # holds there until departure
    speeds = np.abs(np.diff(joints, axis=0) / np.diff(t)[:, None]).max(axis=0)
    for name, fd in zip(("yaw", "pitch", "roll"), speeds, strict=True):
        peak = doc["peak_speed_deg_s"][name]
        assert peak <= 180.0 + 1e-6  # the joints' limit in the config
        assert peak == pytest.approx(fd, rel=0.05, abs=1.0)
        assert doc["peak_speed_fraction"][name] == pytest.approx(peak / 180.0, abs=1e-4)


# -- 7: torque ------------------------------------------------------------------------------------


def test_torque_off_is_shown_and_the_next_move_switches_it_on_and_says_so(cli):
    code, doc, _ = cli.json("--json", "torque", "off")
    assert code == 0 and doc["torque"] == {"1": False, "2": False, "3": False}
    code, out, _ = cli("status")  # a new run: the state file remembered torque off
    assert out.count("torque OFF") == 3
    code, doc, _ = cli.json("--json", "status")
    assert [s["torque"] for s in doc["status"]["servos"].values()] == [False] * 3
    code, doc, err = cli.json("--json", "move", "--ypr", "15,0,0")
    assert code == 0 and doc["move"]["torque_switched_on"] == [1, 2, 3]
    assert "note: torque was off on servo ID 1, 2, 3; switched on for the move" in err
    assert doc["status"]["joints_deg"]["yaw"] == pytest.approx(15.0, abs=0.5)
    code, out, _ = cli("status")
    assert out.count("torque on") == 3
    code, doc, err = cli.json("--json", "move", "--ypr", "0,0,0")
    assert doc["move"]["torque_switched_on"] == [] and "torque was off" not in err


# -- 10: --relative, --dry-run, -v, completion -----------------------------------------------------


@pytest.mark.parametrize("frame", ["camera", "base"])
def test_relative_moves_rotate_from_where_the_camera_is(cli, frame):
    cli("move", "--ypr", "30,0,0")
    code, doc, err = cli.json("--json", "move", "--relative", frame, "--ypr", "0,20,0")
    assert code == 0, err
    here = Rotation.from_euler("ZYX", [30, 0, 0], degrees=True)
    by = Rotation.from_euler("ZYX", [0, 20, 0], degrees=True)
    want = here * by if frame == "camera" else by * here  # SciPy: a * b applies b first
    got = Rotation.from_quat(doc["status"]["quaternion_xyzw"])
    assert (got.inv() * want).magnitude() < math.radians(0.5)
    if frame == "base":  # about the base's y axis from yaw 30: not the same as camera pitch
        assert (got.inv() * (here * by)).magnitude() > math.radians(5)


def test_relative_defaults_to_the_camera_frame(cli):
    cli("move", "--ypr", "30,0,0")
    _code, doc, _ = cli.json("--json", "move", "--relative", "--ypr", "10,0,0")
    assert doc["status"]["joints_deg"]["yaw"] == pytest.approx(40.0, abs=0.5)


def test_dry_run_plans_from_the_remembered_pose_and_moves_nothing(cli):
    cli("move", "--ypr", "30,0,0")
    before = state_file().read_bytes()
    code, doc, _ = cli.json("--json", "move", "--dry-run", "--relative", "--ypr", "60,0,0")
    assert code == 0 and doc["dry_run"] is True and doc["start"] == "remembered"
    assert doc["plan"]["waypoints"][0]["ypr_deg"] == pytest.approx([90.0, 0, 0], abs=0.1)
    assert doc["plan"]["duration_s"] > 0.2 and "status" not in doc
    assert state_file().read_bytes() == before
    code, doc, _ = cli.json("--json", "status")
    assert doc["status"]["joints_deg"]["yaw"] == pytest.approx(30.0, abs=0.5)
    code, out, _ = cli("--config", SIM, "move", "--dry-run", "--ypr", "10,0,0")
    assert code == 0 and "dry run (no bus, from the home pose)" in out


def test_verbose_prints_bus_counters_and_timings(cli):
    code, _, quiet = cli("move", "--ypr", "5,0,0")
    code, _, err = cli("move", "--ypr", "10,0,0", "-v")
    assert code == 0 and "bus:" not in quiet
    assert "connected in" in err and "planned" in err and "samples in" in err
    assert "bus: retries 0, timeouts 0, corrupt 0" in err and "health reads" in err


def _complete(script: Path, *words: str) -> list[str]:
    line = " ".join(f"'{w}'" for w in words)
    code = (
        f"source {script}; COMP_WORDS=({line}); COMP_CWORD={len(words) - 1}; _gimbalctl; "
        'printf "%s\\n" "${COMPREPLY[@]}"'
    )
    done = subprocess.run(["bash", "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_bash_completion_is_generated_from_the_parser(cli, tmp_path):
    code, out, _ = cli("completion", "bash")
    assert code == 0
    script = tmp_path / "gimbalctl.bash"
    script.write_text(out)
    assert _complete(script, "gimbalctl", "st") == ["status"]
    assert "completion" in _complete(script, "gimbalctl", "")
    assert _complete(script, "gimbalctl", "torque", "") == ["on", "off"]
    assert _complete(script, "gimbalctl", "move", "--dr") == ["--dry-run"]
    assert _complete(script, "gimbalctl", "status", "--js") == ["--json"]  # global, after
    assert "--relative" in _complete(script, "gimbalctl", "--json", "move", "--re")
    (tmp_path / "tour.toml").write_text("")
    assert _complete(script, "gimbalctl", "plan", str(tmp_path / "to")) == [
        str(tmp_path / "tour.toml")
    ]


def test_completion_with_json_is_a_usage_error(cli):
    code, out, err = cli("--json", "completion", "bash")
    assert code == 2 and json.loads(out)["kind"] == "UsageError"
    assert "--json does not apply" in err


def test_zsh_completion_is_the_bash_function_through_bashcompinit(cli):
    _, bash, _ = cli("completion", "bash")
    code, zsh, _ = cli("completion", "zsh")
    assert code == 0 and zsh.startswith("#compdef gimbalctl\n")
    assert "autoload -U +X bashcompinit && bashcompinit\n" in zsh and zsh.endswith(bash)


def test_one_schema_version_everywhere():
    from gimbalctl.cli import dispatch, output

    schema = json.loads((ROOT / "gimbalctl" / "cli" / "output.schema.json").read_text())
    published = schema["properties"]["schema_version"]["const"]
    assert dispatch.SCHEMA_VERSION == output.SCHEMA_VERSION == published
