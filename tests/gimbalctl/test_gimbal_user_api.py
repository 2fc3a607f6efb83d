"""The Gimbal API as a robot-script author expects it (issue 14): packaged configs by name from
any directory, our own error for a string orientation, on_step in radians with the sample time
(ticks on request), and torque that is off shown in status and switched on by a move, said so."""

import math
import os
from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator
from gimbalctl.errors import ConfigError, InputError

ROOT = Path(__file__).resolve().parents[2]


def test_open_finds_packaged_configs_by_name_from_another_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert not Path("config/sim.toml").exists()
    with gimbalctl.open("sim", clock=simulator.VirtualClock()) as g:
        assert g.config.bus.port == "sim" and g.simulator is not None
        g.move_to((math.radians(30), math.radians(-10), 0.0))
        assert g.status().joints_deg["yaw"] == pytest.approx(30.0, abs=0.1)
    g = gimbalctl.open("gimbal", connect=False)
    assert g.config.bus.port == os.environ.get("GIMBALCTL_PORT", "/dev/ttyUSB0")
    assert Path(g.config.source).resolve() == (ROOT / "config" / "gimbal.toml").resolve()
    assert gimbalctl.open("sim.toml", connect=False).config.bus.port == "sim"
    assert {"gimbal", "sim", "tour", "zenith"} <= set(gimbalctl.packaged_configs())
    assert gimbalctl.find_config("tour").name == "tour.toml"


def test_a_path_that_exists_wins_over_the_packaged_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "config" / "sim.toml").read_text()
    Path("sim").write_text(text.replace("rate_hz = 100", "rate_hz = 50"))
    g = gimbalctl.open("sim", connect=False)
    assert g.config.source == "sim" and g.config.control.rate_hz == 50


def test_an_unknown_name_reports_the_missing_file():
    with pytest.raises(ConfigError, match=r"^nothing-like-it: no such file, nor a packaged name "
                       r"\(gimbal, sim, tour, zenith\)$"):
        gimbalctl.open("nothing-like-it", connect=False)
    with pytest.raises(ConfigError, match=r"^simm: .*; did you mean 'sim'\?$"):
        gimbalctl.open("simm", connect=False)
    with pytest.raises(ConfigError, match=r"no/such\.toml: cannot read the file"):
        gimbalctl.open("no/such.toml", connect=False)


@pytest.mark.parametrize("bad", ["30,20,10", b"30,20,10", {"yaw": 1}, [1, "a", 2]])
def test_move_to_with_a_string_raises_our_error_naming_the_argument(bad):
    with gimbalctl.open("sim", clock=simulator.VirtualClock()) as g:
        before = g.simulated_goals()  # connect's goal = present position
        with pytest.raises(InputError, match=r"move_to: orientation: expected a Quaternion or"):
            g.move_to(bad)
        assert g.simulated_goals() == before  # nothing moved


def test_on_step_gives_the_sample_time_and_angles_in_radians_ticks_on_request():
    target = np.radians([25.0, 10.0, -5.0])
    for step_ticks in (False, True):
        seen = []
        with gimbalctl.open("sim", clock=simulator.VirtualClock()) as g:
            traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", target)])
            g.run(traj, on_step=lambda *a, seen=seen: seen.append(a), step_ticks=step_ticks)
            assert [t for _, t, _ in seen] == traj.t.tolist()
            last = seen[-1][2]
            if step_ticks:
                assert last.dtype.kind == "i"
                assert last.tolist() == [g.simulator.servo(i).present_position for i in (1, 2, 3)]
            else:
                assert last.dtype.kind == "f"
                # the simulator's own ticks, turned into radians by 4096 ticks a turn
                ticks = np.array([g.simulator.servo(i).present_position for i in (1, 2, 3)])
                np.testing.assert_allclose(last, (ticks - 2048) * 2 * math.pi / 4096)


def test_status_shows_torque_and_a_move_with_torque_off_switches_it_on_and_says_so(caplog):
    events = []

    class Events:
        def on_cycle(self, sample):
            pass

        def on_health(self, t, health):
            pass

        def on_event(self, event):
            events.append(event)

    with gimbalctl.open("sim", clock=simulator.VirtualClock()) as g:
        g.telemetry.subscribe(Events())
        assert g.status().torque == {1: True, 2: True, 3: True}
        g.torque(False)
        status = g.status()
        assert status.torque == {1: False, 2: False, 3: False}
        assert status.as_dict()["servos"]["2"]["torque"] is False
        assert not any(g.simulator.servo(i).torque_enabled for i in (1, 2, 3))
        with caplog.at_level("WARNING", logger="gimbalctl.gimbal"):
            report = g.move_to(np.radians([10.0, 0.0, 0.0]))
        assert report.torque_switched_on == [1, 2, 3]
        assert "torque was off on servo ID 1, 2, 3" in caplog.text
        torque_events = [e for e in events if e.kind == "torque"]
        assert len(torque_events) == 1 and torque_events[0].data == {"servo_ids": [1, 2, 3]}
        assert all(g.simulator.servo(i).torque_enabled for i in (1, 2, 3))
        assert g.status().joints_deg["yaw"] == pytest.approx(10.0, abs=0.1)
        assert g.move_to(np.radians([0.0, 0.0, 0.0])).torque_switched_on == []


def test_a_refused_move_with_torque_off_leaves_torque_off():
    with gimbalctl.open("sim", clock=simulator.VirtualClock()) as g:
        g.torque(False)
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [10, 0, 0], degrees=True)])
        bad = type(traj)(
            traj.geometry,
            traj.t,
            traj.quaternions,
            traj.joints + 10.0,
            traj.velocities,
            traj.waypoint,
        )
        with pytest.raises(
            gimbalctl.LimitError, match=r"joint 'yaw': XM430-W350: tick \d+ .*outside \[114, 3982\]"
        ):
            g.run(bad)
        assert not any(g.simulator.servo(i).torque_enabled for i in (1, 2, 3))


def test_connect_can_leave_torque_as_found():
    bus = simulator.SimulatedBus({1: "XM430-W350", 2: "XM430-W350", 3: "XM430-W350"})
    assert not bus.servo(1).torque_enabled  # a servo powers up with torque off (e-Manual)
    cfg = gimbalctl.load_config(gimbalctl.find_config("sim"))
    g = gimbalctl.Gimbal(cfg, clock=simulator.VirtualClock())
    report = g.connect(torque=None)
    assert report.torque_found == {1: False, 2: False, 3: False}
    assert g.status().torque == {1: False, 2: False, 3: False}
    g.torque(True)
    assert g.connect(torque=None).torque_found == {1: True, 2: True, 3: True}
    assert g.status().torque == {1: True, 2: True, 3: True}
    g.close()
