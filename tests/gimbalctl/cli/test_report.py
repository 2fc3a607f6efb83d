"""``report``, ``--record`` and ``status --watch`` in-process, on the simulator's virtual clock.

The recorded demo tour is read back with the ``mcap`` reader itself (not gimbalctl's): message
counts per channel equal the cycles run, the commanded angles equal the plan's samples; the
``report --json`` numbers are recomputed here from the plan and the simulator's recorder.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import gimbalctl
import simulator
from gimbalctl.cli import main
from gimbalctl.formats.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[3]
SIM = str(ROOT / "config" / "sim.toml")
TOUR = ROOT / "config" / "tour.toml"


def run(capsys, *argv, clock=None):
    code = main(list(argv), clock=clock or simulator.VirtualClock())
    out, err = capsys.readouterr()
    return code, out, err


def raw_messages(path):
    """topic -> [decoded JSON or raw bytes], read by the mcap library alone."""
    out = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            body = json.loads(message.data) if channel.message_encoding == "json" else message.data
            out.setdefault(channel.topic, []).append(body)
    return out


@pytest.fixture(scope="module")
def demo_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("demo") / "demo.mcap"
    code = main(["--json", "demo", "--record", str(path)], clock=simulator.VirtualClock())
    assert code == 0
    return path


def tour_plan():
    tour = load_waypoints(TOUR)
    with gimbalctl.open(SIM, connect=False) as g:
        return g.plan(list(tour.waypoints), smooth=tour.smooth)


def test_a_recorded_demo_has_one_message_per_cycle_and_the_plans_goals(demo_recording):
    traj = tour_plan()
    messages = raw_messages(demo_recording)
    n = len(traj.t)
    assert len(messages["/gimbal/cycle"]) == len(messages["/tf"]) == n
    goals = np.array([m["goal"] for m in messages["/gimbal/cycle"]])
    np.testing.assert_array_equal(goals, traj.joints)
    kinds = [m["kind"] for m in messages["/gimbal/events"]]
    assert kinds == ["plan", "move_start", "move_end"] and len(messages["/log"]) == 3
    assert messages["/gimbal/events"][-1]["data"]["steps"] == n


def test_report_json_numbers_match_the_plan_and_the_simulators_recorder(capsys, tmp_path):
    path = tmp_path / "tour.mcap"
    tour = load_waypoints(TOUR)
    with gimbalctl.open(SIM, clock=simulator.VirtualClock()) as g:
        traj = g.plan(list(tour.waypoints), smooth=tour.smooth)
        read = []
        before = len(g.simulator.recorder.goals)
        with g.record(path):
            g.run(traj, on_step=lambda step, t, ticks: read.append(ticks.copy()), step_ticks=True)
        sent = [(r.servo_id, r.position) for r in list(g.simulator.recorder.goals)[before:]]
        present = g.joints_from_ticks(np.array(read))
        ticks_per_rad = g.servo_map.ticks_per_rad
    code, out, _ = run(capsys, "report", str(path), "--json")
    assert code == 0
    doc = json.loads(out)["report"]
    n = len(traj.t)
    assert doc["cycles"] == n and doc["cycles_by_source"] == {"move": n}
    assert doc["late_cycles"] == 0 and doc["faults"] == {"count": 0, "listed": []}
    assert doc["dropped"] == 0 and doc["complete"] is True
    assert doc["channels"]["/tf"] == {"messages": n, "schema": "foxglove.FrameTransform"}
    # goals on the wire: the recorded ticks in the simulator's recorder, in order
    goal_ticks = np.rint(traj.joints * ticks_per_rad) + 2048  # sim.toml: zero 2048, direction +1
    assert [tick for sid, tick in sent if sid == 1][:n] == goal_ticks[:, 0].astype(int).tolist()
    worst = np.degrees(np.abs(present[1:] - traj.joints[:-1]).max(axis=0))
    rms = np.degrees(np.sqrt(np.mean((present[1:] - traj.joints[:-1]) ** 2, axis=0)))
    names = ("yaw", "pitch", "roll")
    assert [doc["tracking_error_deg"]["worst"][k] for k in names] == pytest.approx(worst, abs=1e-3)
    assert [doc["tracking_error_deg"]["rms"][k] for k in names] == pytest.approx(rms, abs=1e-3)
    peak = np.degrees(np.abs(np.diff(traj.joints, axis=0)).max(axis=0)) * 100.0  # 100 Hz
    commanded = doc["peak_speed_deg_s"]["commanded"]
    assert [commanded[k] for k in names] == pytest.approx(peak, abs=1e-3)
    assert doc["peak_speed_deg_s"]["limit"] == {"yaw": 180.0, "pitch": 180.0, "roll": 180.0}
    assert doc["duration_s"] == pytest.approx(traj.duration, abs=0.05)


def test_report_text_and_global_json_flag(capsys, demo_recording):
    code, out, _ = run(capsys, "report", str(demo_recording))
    assert code == 0
    assert f"{len(tour_plan().t)} cycles" in out and "tracking error worst (deg)" in out
    assert "faults       none" in out
    code, out, _ = run(capsys, "--json", "report", str(demo_recording))
    assert code == 0 and json.loads(out)["report"]["cycles"] == len(tour_plan().t)


def test_report_plot_writes_a_png(capsys, demo_recording, tmp_path):
    import matplotlib.image

    png = tmp_path / "report.png"
    code, _, _ = run(capsys, "report", str(demo_recording), "--plot", str(png))
    assert code == 0
    image = matplotlib.image.imread(png)
    assert image.shape[0] == 1500 and image.shape[1] == 1000  # 5 panels, 10 x 15 in at 100 dpi
    assert image.std() > 0.05  # not a blank page


def test_a_truncated_recording_is_reported_up_to_the_cut_with_one_warning_line(
    capsys, demo_recording, tmp_path
):
    cut = tmp_path / "cut.mcap"
    data = demo_recording.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    code, out, err = run(capsys, "report", str(cut))
    assert code == 0 and out.startswith(f"{cut}: ")
    assert err.startswith(f"warning: {cut}: read ") and "the rest (" in err and "is cut" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_record_to_an_unwritable_path_is_a_usage_error(capsys, tmp_path):
    bad = tmp_path / "missing" / "x.mcap"
    code, _, err = run(capsys, "--config", SIM, "move", "--ypr", "10,0,0", "--record", str(bad))
    assert code == 2 and f"--record {bad}: cannot create the file" in err


def test_record_on_run_and_move(capsys, tmp_path):
    path = tmp_path / "run.mcap"
    code, _, err = run(capsys, "--config", SIM, "run", str(TOUR), "--record", str(path))
    assert code == 0 and f"to {path}" in err
    assert gimbalctl.read_recording(path).counts["/gimbal/cycle"] == len(tour_plan().t)
    path = tmp_path / "move.mcap"
    code, _, _ = run(capsys, "--config", SIM, "move", "--ypr", "30,0,0", "--record", str(path))
    rec = gimbalctl.read_recording(path)
    assert code == 0 and math.degrees(rec.goal[-1][0]) == pytest.approx(30.0, abs=1e-9)


class StopAfter(simulator.VirtualClock):
    """A virtual clock on which the ``n``-th sleep of ``period`` s raises KeyboardInterrupt."""

    def __init__(self, period, n):
        super().__init__()
        self.period, self.left = period, n

    def sleep(self, seconds):
        if seconds == self.period:
            self.left -= 1
            if self.left < 0:
                raise KeyboardInterrupt
        super().sleep(seconds)


def test_status_watch_refreshes_until_ctrl_c_then_exits_0(capsys, monkeypatch):
    clock = StopAfter(0.5, 3)
    code, out, _ = run(
        capsys, "--config", SIM, "--json", "status", "--watch", "--rate", "2", clock=clock
    )
    assert code == 0
    docs = [json.loads(line) for line in out.splitlines()]
    assert [d["t"] for d in docs] == pytest.approx([0.0, 0.5, 1.0, 1.5], abs=0.01)
    assert all(set(d["servos"]) == {"1", "2", "3"} for d in docs)
    # not a terminal (a file, a pipe): one plain line per refresh, each flushed
    code, out, _ = run(
        capsys, "--config", SIM, "status", "--watch", "--rate", "2", clock=StopAfter(0.5, 2)
    )
    assert code == 0
    lines = out.splitlines()
    assert [float(line.split()[1]) for line in lines] == pytest.approx([0.0, 0.5, 1.0], abs=0.02)
    assert all("yaw" in line and line.endswith("servos ok") for line in lines)
    # a terminal: the rich view, redrawn in place
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    code, out, _ = run(
        capsys, "--config", SIM, "status", "--watch", "--rate", "2", clock=StopAfter(0.5, 2)
    )
    assert code == 0
    assert "yaw" in out and "quaternion (x, y, z, w)" in out and "servo 3" in out


def test_status_watch_rate_out_of_range(capsys):
    code, _, err = run(capsys, "--config", SIM, "status", "--watch", "--rate", "0")
    assert code == 2 and "status --rate 0: expected 0.1 to 50 Hz" in err
