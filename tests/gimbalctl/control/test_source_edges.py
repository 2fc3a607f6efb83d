"""The motion sources at their edges, on the real cycle and the virtual clock (issue 26: these
survived mutation): the dead-man brake really stops, a planned move flags no joint at a
limit, the hold of a planned move's final pose (the goal it writes, the velocity it reports,
the state a switch starts from), and a switch right after a planned move's first sample.

Truth: the simulator's servos and accepted goals (docs/conventions.md's tick formula),
Ruckig's offline trajectory from the state docs/control.md says a switch starts from (at the
final pose at rest; at a plan's first sample: its position and velocity, no acceleration),
and the virtual clock. Without the camera speed cap where Ruckig's numbers are compared (with
it the per-cycle speed shares change the limits).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory
from scipy.spatial.transform import Rotation

import gimbalctl

Q = gimbalctl.Quaternion
TICKS_PER_RAD = 4096 / (2 * math.pi)
PROFILE_VELOCITY = 112
SYNC_WRITE = 0x83  # Protocol 2.0 instruction (docs/dynamixel.md §2.4)


def ruckig_from(geometry, position, velocity, acceleration, target, t):
    """Ruckig's offline trajectory (the joints' limits) from the state, at time ``t`` (s)."""
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity = list(position), list(velocity)
    inp.current_acceleration, inp.target_position = list(acceleration), list(target)
    inp.max_velocity = geometry.max_speeds.tolist()
    inp.max_acceleration = geometry.max_accels.tolist()
    inp.max_jerk = geometry.jerk_limits.tolist()
    traj = Trajectory(3)
    assert Ruckig(3).calculate(inp, traj) in (Result.Working, Result.Finished)
    return traj.at_time(t)[0]


def test_the_dead_man_brake_brings_the_joints_to_rest_and_holds(gimbal, recorder):
    """One set_rate (timeout 0.3 s), then nothing: one "stop" event, and within a second the
    joints are at rest (mode idle, velocities 0) and the servos stay where they stopped.
    Catches a dead-man that announces the stop but keeps following the rate."""
    with gimbal.live(thread=False) as live:
        live.set_rate((0.0, 0.0, 40.0), frame="base", degrees=True, timeout_s=0.3)
        for _ in range(130):
            live.step()
        state = live.state()
        held = [gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]
        for _ in range(20):
            live.step()
        assert [gimbal.simulator.servo(i).present_position for i in (1, 2, 3)] == held
        assert recorder.kinds().count("stop") == 1  # (close() adds its own after the block)
    assert state.mode == "idle" and not state.moving
    assert np.all(state.velocities == 0.0)
    assert held[0] > 2048 + 100  # it did turn before braking


def test_a_planned_move_flags_no_joint_at_a_limit(gimbal, recorder):
    """Catches a planned source that reports a joint braked at its range's end (a "limit"
    event, ``state().at_limit``) while it plays a move well inside every range."""
    with gimbal.live(thread=False) as live:
        move = gimbal.cycle.planned(gimbal.plan([Q.from_euler("ZYX", [60, 20, 0], degrees=True)]))
        gimbal.cycle.post("planned", move)
        flags = []
        while not move.done:
            live.step()
            flags.append(live.state().at_limit)
    assert set(flags) == {(False, False, False)}
    assert "limit" not in recorder.kinds()


def lagging_plan_in_hold(g, live):
    """A 90° yaw plan inside live with the yaw servo held to 55 °/s: stepped past its last
    sample into the hold of its final pose; (the PlannedMove, its final joints)."""
    g.simulator.servo(1).poke(PROFILE_VELOCITY, 4, 40)
    traj = g.plan([Q.from_euler("ZYX", [90, 0, 0], degrees=True)])
    move = g.cycle.planned(traj)
    g.cycle.post("planned", move)
    for _ in range(len(traj.t) + 3):
        live.step()
    assert not move.done  # still holding: the servo lags
    return move, traj.joints[-1]


def test_the_hold_of_a_planned_moves_final_pose_writes_that_pose_at_rest(open_sim):
    """After the last sample, until the lagging servo arrives, every cycle writes the final
    sample's ticks, publishes the final sample as the commanded joints and reports zero
    commanded velocity. Catches a hold that writes or publishes another sample, or that
    reports a velocity."""
    g, rec = open_sim(max_camera_speed_deg_s=0)
    with g.live(thread=False) as live:
        move, final = lagging_plan_in_hold(g, live)
        want = [round(2048 + a * TICKS_PER_RAD) for a in final]
        while not move.done:
            goal = [g.simulator.servo(i).item_value("Goal Position") for i in (1, 2, 3)]
            assert goal == want
            assert np.all(live.state().velocities == 0.0)
            live.step()
            np.testing.assert_array_equal(rec.cycles[-1].goal, final)
    assert move.error is None and not move.report.stopped


def test_a_planned_moves_report_counts_every_sample_and_the_planned_duration(gimbal):
    """A move the servos follow: ``steps`` is every sample streamed (the trajectory's
    length, its last sample too) and ``planned_duration_s`` the trajectory's duration.
    Catches the last sample left to the hold (one step short) or the duration dropped."""
    traj = gimbal.plan([Q.from_euler("ZYX", [10, 5, 0], degrees=True)])
    report = gimbal.run(traj)
    assert not report.stopped and report.fault is None
    assert report.steps == len(traj.t) > 2
    assert report.planned_duration_s == traj.duration > 0


def test_a_target_from_the_hold_of_a_planned_move_starts_at_rest_at_its_final_pose(open_sim):
    """A target posted while a planned move holds its final pose: the target's first samples
    are Ruckig's from rest at the plan's final joints. Catches a switch from the hold that
    starts from another sample, with a velocity or acceleration, or that crashes."""
    g, rec = open_sim(max_camera_speed_deg_s=0)
    target = np.radians([40.0, -20.0, 10.0])
    dt = 1 / g.config.control.rate_hz
    with g.live(thread=False) as live:
        move, final = lagging_plan_in_hold(g, live)
        first = len(rec.cycles)
        live.set_joint_target(target)
        for _ in range(5):
            live.step()
        assert live.state().fault is None
    assert move.report.stopped and move.report.replaced_by == "target"
    for k in range(5):
        want = ruckig_from(g.geometry, final, [0] * 3, [0] * 3, target, (k + 1) * dt)
        np.testing.assert_allclose(rec.cycles[first + k].goal, want, atol=1e-12)


@pytest.mark.parametrize("played", [1, 2, 3, 7])
def test_a_target_right_after_a_planned_moves_nth_sample_starts_from_that_sample(open_sim, played):
    """A planned move plays its first ``played`` samples, then a target replaces it: the
    target's samples are Ruckig's from the last played sample's position and velocity, with
    the acceleration of its last period (docs/control.md; at the first sample, at rest: none).
    Catches a switch that crashes or starts elsewhere (another sample's position, the
    acceleration dropped, the first sample's state used for the second)."""
    g, rec = open_sim(max_camera_speed_deg_s=0)
    target = np.radians([-30.0, 15.0, 0.0])
    dt = 1 / g.config.control.rate_hz
    with g.live(thread=False) as live:
        traj = g.plan([Q.from_euler("ZYX", [90, 0, 0], degrees=True)])
        g.cycle.post("planned", g.cycle.planned(traj))
        for _ in range(played):
            live.step()
        first = len(rec.cycles)
        live.set_joint_target(target)
        for _ in range(5):
            live.step()
        assert live.state().fault is None
    k = played - 1
    start, velocity = traj.joints[k], traj.velocities[k]
    accel = [0.0] * 3 if k == 0 else (velocity - traj.velocities[k - 1]) / dt
    if k > 0:
        assert np.any(np.abs(velocity) > 0) and np.any(np.abs(accel) > 0)  # a case to tell
    for j in range(5):
        want = ruckig_from(g.geometry, start, velocity, accel, target, (j + 1) * dt)
        np.testing.assert_allclose(rec.cycles[first + j].goal, want, atol=1e-12)
    assert rec.cycles[first - 1].goal == pytest.approx(list(start), abs=1e-12)


@pytest.mark.parametrize("lagging", [1, 2, 3])
def test_a_planned_moves_tracking_error_is_the_largest_lag_of_any_joint(gimbal, lagging):
    """One servo held to 55 °/s lags a 90° move of its joint: ``max_tracking_error`` is the
    largest |present - previous goal| over the streamed samples, from the present joints each
    step reports (as ticks by the formula) and the goals the simulator accepted. Catches a
    joint's lag compared with another joint's, or the last lag kept instead of the largest."""
    gimbal.simulator.servo(lagging).poke(PROFILE_VELOCITY, 4, 40)
    ypr = [0.0, 0.0, 0.0]
    ypr[{1: 0, 2: 1, 3: 2}[lagging]] = 80.0 if lagging != 2 else 60.0
    traj = gimbal.plan([Q.from_euler("ZYX", ypr, degrees=True)])
    seen = []
    gimbal.simulator.recorder.goals.clear()
    report = gimbal.run(traj, on_step=lambda k, t, joints: seen.append(joints.copy()))
    goals = np.array(
        [
            r.position
            for r in gimbal.simulator.recorder.goals
            if r.servo_id == lagging and r.instruction == SYNC_WRITE
        ]
    )[: len(seen)]
    present = np.round(2048 + np.array(seen)[:, lagging - 1] * TICKS_PER_RAD)  # the formula
    lag = np.abs(present[1:] - goals[:-1])  # each step's present against the goal before
    assert report.max_tracking_error == pytest.approx(lag.max() / TICKS_PER_RAD, rel=1e-12)
    assert lag.max() > lag[-1]  # the largest is not the last one


def test_the_dead_man_and_stop_say_what_they_do_and_the_mode_follows(gimbal, recorder):
    """The dead-man's stop event says why; stop() while moving reports ``stopping`` until at
    rest, then ``idle``; stop() once a target has arrived is ``idle`` at once. Catches the
    mode names or the event's text changed (a ground station and the CLI show them)."""
    with gimbal.live(thread=False) as live:
        live.set_rate((0.0, 0.0, 40.0), frame="base", degrees=True, timeout_s=0.1)
        for _ in range(40):
            live.step()
        stop = next(e for e in recorder.events if e.kind == "stop")
        assert stop.text == "rate input stopped (dead-man): braking to rest"
        live.set_target((60.0, 0.0, 0.0), degrees=True)
        for _ in range(30):
            live.step()
        live.stop()
        live.step()
        assert live.state().mode == "stopping"
        for _ in range(60):
            live.step()
        assert live.state().mode == "idle"
        live.set_target((10.0, 0.0, 0.0), degrees=True)
        assert live.wait(5.0)
        live.stop()
        live.step()
        assert live.state().mode == "idle"


@pytest.mark.parametrize(
    "offset_ticks, joined",
    [
        ((0.0, 0.0, 0.0), False),  # the plan starts where the joints are
        ((0.7, -0.8, 0.4), False),  # within a tick on every joint: played as it is
        ((0.0, 0.9, -0.95), False),
        ((1.4, 0.0, 0.0), True),  # more than a tick on one joint: joined
        ((0.3, -0.2, -1.6), True),
    ],
)
def test_a_plan_at_rest_within_a_tick_of_its_start_is_played_as_it_is(
    gimbal, recorder, offset_ticks, joined
):
    """At rest, a plan whose first sample is within one tick of the commanded joints (the
    same goal ticks, give or take the rounding) is played from its first sample, no join;
    more than a tick away on any joint, it is joined from where the joints are: the first
    goal is the commanded pose (no jump), and the move still ends at the plan's last sample.
    Catches the tolerance made 0 (every plan from a pose rounded to ticks joined) or 2 ticks
    (a 1.5-tick jump written at the start of a move)."""
    with gimbal.live(thread=False) as live:
        live.set_joint_target([0.4, 0.2, -0.3])
        assert live.wait(5.0)
        here = np.array(gimbal.cycle.source.goal)
        assert not live.state().moving  # at rest: the case the tolerance is for
        start = here + np.array(offset_ticks) / TICKS_PER_RAD  # direction +1 (config/sim.toml)
        traj = gimbal.plan([Q.from_euler("ZYX", [-20, 10, 5], degrees=True)], start=start)
        move = gimbal.cycle.planned(traj)
        first = len(recorder.cycles)
        gimbal.cycle.post("planned", move)
        while not move.done:
            live.step()
        assert move.error is None
    played = np.array([c.goal for c in recorder.cycles[first:]])
    assert move.report.joined is joined
    if not joined:  # the plan's own samples from the first cycle, every one of them
        np.testing.assert_array_equal(played[: len(traj.t)], traj.joints)
    else:
        step = np.abs(played[0] - here) * TICKS_PER_RAD
        assert np.all(step < 0.2), f"a jump of {step} ticks at the start of the move"
        assert not np.array_equal(played[0], traj.joints[0])
        np.testing.assert_allclose(played[-1], traj.joints[-1], atol=1e-12)


def test_the_dead_man_brake_reports_stopping_until_at_rest_then_idle(gimbal, recorder):
    """docs/live.md: the state's mode is ``stopping`` while braking. After the dead-man
    time the rate source brakes: ``stopping`` (still moving) from the cycle of its "stop"
    event until the joints are at rest, then ``idle``. Catches another mode name while the
    dead-man brakes (a ground station and the CLI show it)."""
    with gimbal.live(thread=False) as live:
        live.set_rate((0.0, 0.0, 40.0), frame="base", degrees=True, timeout_s=0.1)
        while "stop" not in recorder.kinds():
            live.step()
        modes = []
        for _ in range(200):
            state = live.state()
            modes.append((state.mode, state.moving))
            if state.mode == "idle":
                break
            live.step()
    assert modes[0] == ("stopping", True)
    assert modes[-1] == ("idle", False)
    assert {m for m, _ in modes[:-1]} == {"stopping"}


def test_a_plan_posted_mid_rate_is_joined_under_the_camera_cap(gimbal, recorder):
    """config/sim.toml caps the camera at 120 °/s. A rate of (20, 40, 100) °/s, then a planned
    move to yaw 170°: the join is planned under the cap (docs/control.md: the cap shared out
    as per-joint speed limits), so the move is joined, not refused, and the camera's speed
    (SciPy, from the commanded joints) stays under the cap through the join and the plan.
    Catches a join planned without the cap (the guard then refuses it at 125 °/s)."""
    cap = gimbal.config.control.max_camera_speed
    dt = 1 / gimbal.config.control.rate_hz
    with gimbal.live(thread=False) as live:
        for _ in range(40):
            live.set_rate((20.0, 40.0, 100.0), frame="base", degrees=True)
            live.step()
        first = len(recorder.cycles)
        move = gimbal.cycle.planned(gimbal.plan([Q.from_euler("ZYX", [170, 30, 10], degrees=True)]))
        gimbal.cycle.post("planned", move)
        while not move.done:
            live.step()
    assert move.error is None and move.report.joined
    r = Rotation.from_euler("ZYX", [c.goal for c in recorder.cycles[first - 1 :]])
    speed = np.linalg.norm((r[1:] * r[:-1].inv()).as_rotvec(), axis=1) / dt
    assert cap is not None and speed.max() <= cap * (1 + 1e-6)
