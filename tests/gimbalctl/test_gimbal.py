"""The Gimbal API end to end on the in-process simulator, on its virtual clock.

Truth is independent of gimbalctl's code: expected ticks come from docs/conventions.md's formula
tick = zero_tick + direction · angle · 4096 / 2π, orientations from SciPy, and what the servos
hold is read from the simulator's control table (written from the e-Manual, not our driver).
"""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.formats.config import parse_config

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "sim.toml"
PRESENT_POSITION, GOAL_POSITION = 132, 116  # XM430-W350 control table (e-Manual)


def sim_config(**joint_overrides):
    data = tomllib.loads(SIM.read_text())
    for index, values in joint_overrides.items():
        data["joint"][int(index[1:])].update(values)
    return parse_config(data, source="test.toml", env={})


def open_sim(config=None, connect=True):
    clock = simulator.VirtualClock()
    return gimbalctl.open(config or SIM, clock=clock, connect=connect)


def expected_ticks(angles_deg, zero=(2048, 2048, 2048), direction=(1, 1, 1)):
    return [
        round(z + d * math.radians(a) * 4096 / (2 * math.pi))
        for a, z, d in zip(angles_deg, zero, direction, strict=True)
    ]


def design_ticks(config, joints):
    """The tick formula (docs/conventions.md): zero_tick + direction · angle · 4096 / 2π
    (XM430-W350), rounded to the nearest tick, for joints (N, 3) rad: the truth for the
    goals, not ``servo_map.to_ticks``."""
    zero = np.array([j.zero_tick for j in config.joints])
    sign = np.array([j.direction for j in config.joints])
    return np.rint(zero + sign * np.asarray(joints) * 4096 / (2 * np.pi)).astype(np.int64)


def held_ticks(g):
    return [g.simulator.servo(i).read(PRESENT_POSITION, 4, signed=True) for i in (1, 2, 3)]


def test_move_to_ypr_holds_the_ticks_of_zero_direction_and_ik():
    with open_sim() as g:
        report = g.move_to(np.radians([30.0, 20.0, 10.0]))
        assert held_ticks(g) == expected_ticks([30, 20, 10])
        assert report.steps > 10 and not report.stopped
        assert max(report.final_error) <= g.config.control.position_tolerance


def test_direction_and_zero_tick_are_applied_per_joint():
    cfg = sim_config(
        j0={"direction": -1, "zero_tick": 1500, "min_deg": -90.0, "max_deg": 90.0},
        j2={"zero_tick": 2500, "min_deg": -100.0, "max_deg": 130.0},
    )
    with open_sim(cfg) as g:
        g.move_to(np.radians([30.0, 20.0, 10.0]))
        assert held_ticks(g) == expected_ticks([30, 20, 10], (1500, 2048, 2500), (-1, 1, 1))


def test_status_reports_the_pose_that_scipy_computes():
    with open_sim() as g:
        target = gimbalctl.Quaternion.from_euler("ZYX", [-40.0, 25.0, 5.0], degrees=True)
        g.move_to(target)
        status = g.status()
        tick = 360 / 4096
        assert status.joints_deg["yaw"] == pytest.approx(-40.0, abs=tick)
        assert status.joints_deg["pitch"] == pytest.approx(25.0, abs=tick)
        truth = Rotation.from_euler("ZYX", [-40.0, 25.0, 5.0], degrees=True)
        got = Rotation.from_quat(status.quaternion.as_xyzw())
        assert (truth.inv() * got).magnitude() < math.radians(2 * tick)
        assert set(status.servos) == {1, 2, 3}
        assert all(h.hardware_error == 0 for h in status.servos.values())


def test_look_at_points_the_camera_x_axis_at_the_target():
    with open_sim() as g:
        point = np.array([2.0, 1.0, 0.5])
        g.look_at(point)
        axis = Rotation.from_quat(g.status().quaternion.as_xyzw()).apply([1.0, 0.0, 0.0])
        angle = math.acos(np.clip(axis @ point / np.linalg.norm(point), -1, 1))
        assert angle < math.radians(0.3)


def test_follow_a_waypoint_file_ends_at_its_last_waypoint():
    from gimbalctl.formats.waypoints import load_waypoints

    tour = load_waypoints(ROOT / "config" / "tour.toml")
    with open_sim() as g:
        report = g.follow(list(tour.waypoints))
        assert held_ticks(g) == expected_ticks([0, 0, 0])
        # holds and per-waypoint speeds make the tour longer than its bare moves
        assert report.planned_duration_s > 3.0
        assert report.elapsed_s == pytest.approx(report.planned_duration_s, abs=0.1)


def test_a_ten_second_move_runs_in_virtual_time():
    import time

    with open_sim() as g:
        start = time.perf_counter()
        report = g.move_to(np.radians([120.0, 0.0, 0.0]), duration=10.0)
        wall = time.perf_counter() - start
        assert report.elapsed_s >= 10.0
        assert wall < report.elapsed_s / 5  # 100 Hz for 10 s, yet no real waiting


def test_every_goal_on_the_bus_is_a_planned_sample():
    with open_sim() as g:
        before = len(g.simulator.recorder.goals)
        target = gimbalctl.Quaternion.from_euler("ZYX", [50.0, -30.0, 20.0], degrees=True)
        traj = g.plan([target])
        g.run(traj)
        sent = list(g.simulator.recorder.goals)[before:]
        planned = design_ticks(g.config, traj.joints)
        by_servo = {i: [r.position for r in sent if r.servo_id == i] for i in (1, 2, 3)}
        for k, servo_id in enumerate((1, 2, 3)):
            assert by_servo[servo_id] == planned[:, k].tolist()


def test_a_refused_plan_sends_nothing():
    with open_sim() as g:
        before = len(g.simulator.recorder.goals)
        with pytest.raises(
            gimbalctl.LimitError, match=r"joint 'roll': .*outside its range \[-150\.000"
        ) as info:
            g.move_to(np.radians([0.0, 0.0, 170.0]))  # roll limit is ±150°
        assert info.value.joint == "roll"
        assert len(g.simulator.recorder.goals) == before


def test_plan_is_a_dry_run_without_a_bus():
    g = open_sim(connect=False)
    traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [90.0, 0.0, 0.0], degrees=True)])
    traj.check()
    assert traj.joints[-1] == pytest.approx(np.radians([90.0, 0.0, 0.0]), abs=1e-9)
    assert len(g.simulator.recorder.goals) == 0
    with pytest.raises(gimbalctl.InputError, match="not connected"):
        g.joints()


def test_torque_off_frees_the_servos_and_on_holds_where_they_are():
    with open_sim() as g:
        g.move_to(np.radians([10.0, 0.0, 0.0]))
        g.torque(False)
        assert not any(g.simulator.servo(i).torque_enabled for i in (1, 2, 3))
        g.torque(True)
        assert all(g.simulator.servo(i).torque_enabled for i in (1, 2, 3))
        for i in (1, 2, 3):  # goal = present: switching torque on makes no servo jump
            servo = g.simulator.servo(i)
            assert servo.read(GOAL_POSITION, 4) == servo.read(PRESENT_POSITION, 4)


def test_home_returns_to_the_configured_pose():
    with open_sim() as g:
        g.move_to(np.radians([45.0, 10.0, -10.0]))
        g.home()
        assert held_ticks(g) == expected_ticks([0, 0, 0])


def test_orientation_arguments_are_checked():
    with open_sim() as g, pytest.raises(gimbalctl.InputError, match="yaw, pitch, roll"):
        g.move_to([1.0, 2.0])


def test_an_ax12a_gimbal_on_protocol_1_moves_to_its_ticks():
    data = tomllib.loads(SIM.read_text())
    data["bus"]["protocol"] = 1.0
    for joint in data["joint"]:
        joint.update(model="AX-12A", zero_tick=512, min_deg=-140.0, max_deg=140.0)
    cfg = parse_config(data, source="ax.toml", env={})
    with open_sim(cfg) as g:
        g.move_to(np.radians([30.0, 20.0, 10.0]))
        ticks_per_deg = 1024 / 300  # AX-12A: 1024 ticks over 300° (e-Manual)
        expected = [round(512 + a * ticks_per_deg) for a in (30, 20, 10)]
        held = [g.simulator.servo(i).read(36, 2) for i in (1, 2, 3)]  # AX Present Position
        assert held == expected
