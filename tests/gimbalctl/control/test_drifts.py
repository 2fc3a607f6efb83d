"""Issue 20's four safety drifts between the old planned loop and the old live loop, each
pinned by a test on the virtual clock that the one control cycle must pass.

Truth is never the code under test: the simulator's own control table and goal records
(written from the e-Manual), docs/conventions.md's tick formula (tick = 2048 + angle · 4096 / 2π for
config/sim.toml) and SciPy's rotations.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import gimbalctl

IDS = (1, 2, 3)
TICKS_PER_RAD = 4096 / (2 * math.pi)
GOAL_POSITION = 116  # X series control table, 4 bytes (e-Manual)
TARGET_DEG = (60.0, -30.0, 20.0)


def formula_ticks(angles_rad):
    """docs/conventions.md's tick formula for config/sim.toml (zero 2048, direction +1)."""
    return [round(2048 + a * TICKS_PER_RAD) for a in angles_rad]


def present(g, ids=IDS):
    return [g.simulator.servo(i).present_position for i in ids]


def goal_register(g, ids=IDS):
    return [g.simulator.servo(i).read(GOAL_POSITION, 4, signed=True) for i in ids]


def goal_rows(g, since=0):
    """The simulator's accepted goals as (t, [servo 1, 2, 3 ticks]), one per Sync Write."""
    goals = list(g.simulator.recorder.goals)[since:]
    rows = []
    for k in range(0, len(goals) - 2, 3):
        chunk = goals[k : k + 3]
        assert [r.servo_id for r in chunk] == [1, 2, 3]
        rows.append((chunk[0].t, [r.position for r in chunk]))
    return rows


def at_step(n, action):
    def on_step(step, t, ticks):
        if step == n:
            action()

    return on_step


# -- a. the servos bus.stop() could not hold are reported after a fault ----------------------


def test_a_fault_mid_planned_move_names_the_servos_not_held_and_holds_the_others(gimbal):
    """Drift 1: the old planned loop dropped the list that ``bus.stop()`` returns, so a
    silent servo (its cycle read and stop's own read both fail) went unreported. Catches a
    missing or wrong "servos not held" note, and a stop that does not hold servos 1 and 3
    (their Goal Position register equal to where they are, and staying there)."""
    g = gimbal
    traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", TARGET_DEG, degrees=True)])
    with pytest.raises(gimbalctl.BusTimeoutError, match="servo ID 2") as info:
        g.run(traj, on_step=at_step(20, lambda: g.simulator.faults.silence(2)), step_ticks=True)
    notes = info.value.__notes__
    assert "servos not held after the fault: [2]" in notes
    assert any("during the move, at step" in n for n in notes)
    held = present(g, (1, 3))
    assert goal_register(g, (1, 3)) == held  # stop wrote Present Position as the goal
    assert held != [2048, 2048]  # stopped mid-move, not at the start
    g.clock.sleep(1.0)
    assert present(g, (1, 3)) == held
    assert not any(g.simulator.servo(i).moving for i in (1, 3))


def test_a_fault_in_live_control_names_the_servos_not_held_too(gimbal):
    """The same safety path for live control (one cycle, one fault path): catches a live
    fault that lost the note."""
    live = gimbal.live(thread=False)
    live.set_target((120.0, 50.0, 0.0), degrees=True)
    for _ in range(20):
        live.step()
    gimbal.simulator.faults.silence(3)
    with pytest.raises(gimbalctl.BusTimeoutError, match="servo ID 3") as info:
        for _ in range(50):
            live.step()
    assert "servos not held after the fault: [3]" in info.value.__notes__
    assert goal_register(gimbal, (1, 2)) == present(gimbal, (1, 2))
    live.close()


# -- b. a stall between the Sync Write and the Sync Read of a planned move --------------------


def test_a_stall_mid_planned_move_rearms_the_watchdog_and_rewrites_the_goals(gimbal, recorder):
    """Drift 2: only the old live loop re-armed the Bus Watchdog *and rewrote the goals* after
    a stall inside a cycle. Here a planned move's cycle stalls 150 ms (> watchdog_ms = 100)
    between its Sync Write and its Sync Read. Catches a planned path without the cycle's
    re-arm (no count, no "watchdog" event, the stalled cycle's goals not written again after
    the stall: the simulator records them a second time) or a move that does not end at
    its goal (a latched trip makes the servos ignore every later goal)."""
    g = gimbal
    real_read = g.bus.read_position_list
    calls, stalled = [0], []

    def stalled_read():
        calls[0] += 1
        if calls[0] == 25:
            g.clock.sleep(0.15)
            stalled.append(g.clock.now())
            assert all(g.simulator.servo(i).watchdog_tripped for i in IDS)
        return real_read()

    start = len(g.simulator.recorder.goals)
    g.bus.read_position_list = stalled_read
    try:
        report = g.move_to(TARGET_DEG, degrees=True)
    finally:
        g.bus.read_position_list = real_read
    assert stalled and not report.stopped
    assert g.cycle.watchdog_rearms == 1
    assert recorder.kinds().count("watchdog") == 1
    rows = goal_rows(g, start)
    after = [k for k, (t, _) in enumerate(rows) if t >= stalled[0]]
    k = after[0]  # the first Sync Write after the stall: the stalled cycle's goals again
    assert rows[k][1] == rows[k - 1][1]
    assert rows[k - 1][1] != rows[k - 2][1]  # mid-move: the goals change every cycle there
    assert not any(g.simulator.servo(i).watchdog_tripped for i in IDS)
    assert present(g) == formula_ticks(np.radians(TARGET_DEG))


# -- c. live control obeys control.max_camera_speed_deg_s ---------------------------------------


def camera_speeds(goals, dt):
    """Camera angular speed between consecutive cycle goals (yaw, pitch, roll rad), rad/s,
    from SciPy: the angle of R_k⁻¹ R_k+1 over the period (a chord: never more than the
    largest speed in between)."""
    r = Rotation.from_euler("ZYX", np.asarray(goals))
    return (r[:-1].inv() * r[1:]).magnitude() / dt


def test_a_50_hz_track_sweep_stays_under_the_camera_speed_cap(gimbal, recorder):
    """Drift 3: the old live loop ignored ``max_camera_speed_deg_s``: a 50 Hz sweep through
    ``track`` commanded 180 °/s with the cap at 120 °/s. Catches any cycle whose camera speed
    (SciPy, from the commanded goals) is more than 1 % above the cap, and a cap so
    conservative that the camera never gets within 90 % of it."""
    cap = gimbal.config.control.max_camera_speed
    dt = 1 / gimbal.config.control.rate_hz
    assert math.degrees(cap) == pytest.approx(120.0)
    with gimbal.live(thread=False) as live:
        for k in range(400):  # 4 s: a new yaw/pitch target every 2 cycles (50 Hz)
            if k % 2 == 0:
                t = k * dt
                yaw = 100.0 * math.sin(2 * math.pi * 0.6 * t)  # peak 377 °/s asked
                pitch = 40.0 * math.sin(2 * math.pi * 0.9 * t)  # peak 226 °/s asked
                live.set_target((yaw, pitch, 0.0), degrees=True)
            live.step()
    goals = np.array([c.goal for c in recorder.cycles if c.source == "live"])
    speeds = camera_speeds(goals, dt)
    assert speeds.max() <= cap * 1.01, math.degrees(speeds.max())
    assert speeds.max() >= 0.9 * cap, math.degrees(speeds.max())


@pytest.mark.parametrize("frame", ["camera", "base"])
def test_a_rate_above_the_cap_is_scaled_to_it_with_a_limit_event(gimbal, recorder, frame):
    """Drift 3 for rates: 100 °/s about two axes (141 °/s) against the 120 °/s cap. Catches
    a rate that is not scaled (the camera would reach 141 °/s), scaled too far (under 90 %
    of the cap), or scaled silently (no "limit" event naming the requested speed)."""
    cap = gimbal.config.control.max_camera_speed
    dt = 1 / gimbal.config.control.rate_hz
    with gimbal.live(thread=False) as live:
        for _ in range(60):
            live.set_rate((0.0, 100.0, 100.0), frame=frame, degrees=True)
            live.step()
    goals = np.array([c.goal for c in recorder.cycles if c.source == "live"])
    speeds = camera_speeds(goals, dt)
    assert speeds.max() <= cap * 1.01, math.degrees(speeds.max())
    assert speeds.max() >= 0.9 * cap, math.degrees(speeds.max())
    limits = [e for e in recorder.events if e.kind == "limit"]
    assert limits and limits[0].data["requested_deg_s"] == pytest.approx(100 * math.sqrt(2))


# -- d. planned moves and look_at inside live() -------------------------------------------------


def look_angles(point):
    """Yaw, pitch (REP 103: positive pitch looks down) and roll 0 of a camera x axis at
    ``point``, horizon level: the joints of intrinsic ZYX from plain trigonometry."""
    x, y, z = point
    return [math.atan2(y, x), -math.atan2(z, math.hypot(x, y)), 0.0]


def assert_points_at(g, point, tol_deg=0.1):
    joints = (np.array(present(g)) - 2048) / TICKS_PER_RAD
    axis = Rotation.from_euler("ZYX", joints).apply([1.0, 0.0, 0.0])
    u = np.asarray(point, dtype=float) / np.linalg.norm(point)
    assert math.degrees(math.acos(min(1.0, float(axis @ u)))) < tol_deg


def test_planned_moves_inside_stepped_live_end_at_their_goals_and_live_goes_on(gimbal):
    """Drift 4: a planned move or ``look_at`` inside ``live()`` raised "close() it first".
    Catches any of move_to, follow, look_at, home refused inside live(thread=False), ending
    anywhere but its goal (formula ticks), or leaving live control unusable afterwards."""
    g = gimbal
    point = (2.0, 1.0, -0.5)
    with g.live(thread=False) as live:
        live.set_target((-20.0, 10.0, 0.0), degrees=True)
        for _ in range(15):  # a planned move while the live target is still moving
            live.step()
        report = g.move_to(TARGET_DEG, degrees=True)
        assert not report.stopped and report.joined
        assert present(g) == formula_ticks(np.radians(TARGET_DEG))
        waypoints = [
            gimbalctl.Quaternion.from_euler("ZYX", ypr, degrees=True)
            for ypr in ((10.0, 5.0, 0.0), (-40.0, 20.0, 15.0))
        ]
        assert not g.follow(waypoints).stopped
        assert present(g) == formula_ticks(np.radians([-40.0, 20.0, 15.0]))
        assert not g.look_at(point).stopped
        assert present(g) == formula_ticks(look_angles(point))
        assert_points_at(g, point)
        assert not g.home().stopped
        assert present(g) == [2048, 2048, 2048]
        live.set_target((30.0, -15.0, 5.0), degrees=True)  # live goes on after the moves
        assert live.wait(3.0)
        assert present(g) == formula_ticks(np.radians([30.0, -15.0, 5.0]))
        assert live.state().mode == "target"


def test_a_planned_move_inside_threaded_live_ends_at_its_goal(gimbal):
    """Drift 4 with the cycle on its background thread: catches a move_to that is refused,
    deadlocks waiting for the live thread, or ends elsewhere; and a live loop that is dead
    after it."""
    g = gimbal
    with g.live() as live:
        live.set_target((40.0, 0.0, 0.0), degrees=True)
        report = g.move_to((-50.0, 25.0, -10.0), degrees=True)
        assert not report.stopped
        assert present(g) == formula_ticks(np.radians([-50.0, 25.0, -10.0]))
        live.set_target((0.0, 30.0, 0.0), degrees=True)
        assert live.wait(5.0)
        assert present(g) == formula_ticks(np.radians([0.0, 30.0, 0.0]))


@pytest.mark.parametrize("point", [(2.0, 1.0, 0.5), (0.3, -1.0, -0.8), (-1.0, 0.5, 0.2)])
def test_live_look_at_points_the_camera_x_axis_at_the_point(gimbal, point):
    """``LiveControl.look_at`` exists (drift 4's "look_at inside live()") and points the
    camera's x axis (SciPy: R.apply([1, 0, 0]) of the held joints) at the point, horizon
    level (roll 0). Catches a missing method, a wrong sign of pitch or yaw, a rolled camera."""
    with gimbal.live(thread=False) as live:
        live.look_at(point)
        assert live.wait(5.0)
        joints = (np.array(present(gimbal)) - 2048) / TICKS_PER_RAD
    assert_points_at(gimbal, point)
    camera = Rotation.from_euler("ZYX", joints)
    y_axis = camera.apply([0.0, 1.0, 0.0])
    assert abs(y_axis[2]) < math.radians(0.1)  # horizon level: camera y stays horizontal
