"""The motion sources at their exact boundaries, driven one period at a time with the times
and the present ticks chosen by the test (issue 26: these survived mutation).

docs/control.md's promises, taken at their edge: a planned move's final pose is held until
every joint is *within* its tolerance (a whole number of ticks included), a ``ServoError``
comes ``settle_timeout_s`` after the last sample (at that instant, naming the joint furthest
from its goal in tolerances), the rate source follows its rate *until* its dead-man time
and brakes after it, a plan at rest within a tick of its start is played as it is (one tick
included). The tracking error is the largest |present - goal written the cycle before| over
the streamed samples (none before the move's first goal), in rad by docs/conventions.md's
4096 ticks a turn; a switch from sample k starts with the acceleration of its last period.

The sources are the gimbal's own (``cycle.planned``, the cycle's scale, geometry and motion);
the test calls ``start`` / ``advance`` / ``observe`` as the cycle does, with no bus and a
``now`` of its own (s), so a deadline can be met to the last bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gimbalctl
from gimbalctl.control.motion import Commanded, JointMotion
from gimbalctl.control.sources import PlannedSource, RateSource, TargetSource, TickScale
from gimbalctl.errors import ServoError

from .conftest import with_joint_limits

Q = gimbalctl.Quaternion
TICKS_PER_RAD = 4096 / (2 * math.pi)  # docs/conventions.md: 4096 ticks a turn (sim.toml's servos)
REST = [0.0, 0.0, 0.0]


def a_plan(gimbal, ypr=(20.0, 10.0, -15.0)):
    """A planned move of all three joints from where the gimbal is, at the cycle's rate."""
    return gimbal.plan([Q.from_euler("ZYX", list(ypr), degrees=True)])


def source_of(gimbal, traj, tolerance_ticks=None, settle_timeout_s=2.0):
    """A PlannedSource of ``traj`` as the cycle makes it, with these tolerances."""
    c = gimbal.cycle
    if tolerance_ticks is None:
        return c.planned(traj).source
    return PlannedSource(
        traj,
        c.servo_map.to_ticks(traj.joints),
        c.scale,
        c.geometry,
        tolerance_ticks=list(tolerance_ticks),
        settle_timeout_s=settle_timeout_s,
        ranges=(c.lower, c.upper),
        servo_ids=c.bus.ids,
    )


def stream(source, presents, t0=0.0, dt=0.01):
    """Start ``source`` at rest at the plan's first sample and play every sample, reading back
    ``presents(k, goal_written, goal_before)`` (ticks) at sample k; the goals written."""
    source.start(Commanded(list(source.traj.joints[0]), REST, REST), t0)
    written, before = [], None
    for k in range(len(source.traj.t)):
        goal = source.advance(t0 + k * dt)
        written.append(list(goal))
        source.observe(presents(k, goal, before), t0 + k * dt)
        before = goal
    return written


def ticks_of(gimbal, joints):
    """The goal ticks of joint angles (rad), by docs/conventions.md's formula (sim.toml:
    zero 2048, direction +1), rounded half to even."""
    assert [(j.zero_tick, j.direction) for j in gimbal.config.joints] == [(2048, 1)] * 3
    return [round(2048 + a * TICKS_PER_RAD) for a in joints]


def test_the_streamed_goals_are_the_plans_ticks_and_a_perfect_follower_has_no_lag(gimbal):
    """Servos that read back every goal exactly: the goals are the plan's samples by the tick
    formula, the tracking error is exactly 0 (the first sample's readback, 7 ticks off, has no
    goal of this move before it and is not counted), the pose is reached at the last sample.
    Catches a lag that starts above 0, one measured at the first sample, or against the goal
    just written."""
    traj = a_plan(gimbal)
    source = source_of(gimbal, traj)
    written = stream(source, lambda k, g, b: [x + 7 for x in g] if k == 0 else (b or g))
    assert written == [ticks_of(gimbal, q) for q in traj.joints]
    assert source.max_tracking_error == 0.0
    assert source.report.steps == len(traj.t)


@pytest.mark.parametrize("lags", [(3, 5, 2), (6, 1, 4), (1, 2, 9)])
def test_the_tracking_error_is_the_largest_lag_of_any_joint_in_rad(gimbal, lags):
    """Every joint lags its goal of the cycle before by ``lags`` ticks at sample 5 and by one
    tick elsewhere: the tracking error is the largest of them in rad (4096 ticks a turn).
    Catches a joint's lag scaled the wrong way, or one joint's lag left out."""
    traj = a_plan(gimbal)
    source = source_of(gimbal, traj)

    def present(k, goal, before):
        if before is None:
            return goal
        lag = lags if k == 5 else (1, 1, 1)
        return [b - d for b, d in zip(before, lag, strict=True)]

    stream(source, present)
    assert source.max_tracking_error == pytest.approx(max(lags) / TICKS_PER_RAD, rel=1e-12)


def hold(source, present, now):
    """One cycle of the hold of the final pose at ``now`` (s): advance, observe."""
    goal = source.advance(now)
    source.observe(present, now)
    return goal


def test_a_joint_exactly_its_tolerance_away_has_arrived(gimbal):
    """Whole-tick tolerances (2, 3, 1 ticks) and the servos exactly that far from the final
    goal, on either side: the move has arrived (docs/control.md: *within* the tolerance), and
    its final error is those ticks in rad. One tick more on any joint: not arrived. Catches
    the tolerance compared with ``<``, or the final error scaled the wrong way."""
    traj = a_plan(gimbal)
    for extra in (None, 0, 1, 2):
        source = source_of(gimbal, traj, tolerance_ticks=(2.0, 3.0, 1.0))
        final = ticks_of(gimbal, traj.joints[-1])
        off = [2, -3, 1]
        if extra is not None:
            off[extra] += 1 if off[extra] > 0 else -1
        there = [f + d for f, d in zip(final, off, strict=True)]
        stream(source, lambda k, g, b, there=there, final=final: there if g == final else (b or g))
        assert source.finished is (extra is None), extra  # (at the last sample already)
        goal = hold(source, there, 1.0)
        assert goal == final
        assert source.finished is (extra is None), extra
        want = [abs(d) / TICKS_PER_RAD for d in off]
        np.testing.assert_allclose(source.report.final_error, want, rtol=1e-12)


def test_the_settle_timeout_comes_at_its_instant_and_names_the_joint_furthest_in_tolerances(
    gimbal,
):
    """Tolerances (20, 2, 1) ticks and the servos 10, 4 and 0 ticks from the final goal: the
    first cycle of the hold at t = 10 s starts the 2 s settle timeout; at 11.999... s nothing is
    raised, at exactly 12 s a ServoError names the pitch joint (4 ticks = 2 tolerances; the
    yaw's 10 ticks are half of its own) and its servo, with its error in degrees. Catches the
    deadline met with ``>``, counted from elsewhere, or the worst joint picked by ticks or by
    ticks times the tolerance."""
    traj = a_plan(gimbal)
    source = source_of(gimbal, traj, tolerance_ticks=(20.0, 2.0, 1.0), settle_timeout_s=2.0)
    final = ticks_of(gimbal, traj.joints[-1])
    off = [f + d for f, d in zip(final, (10, -4, 0), strict=True)]
    stream(source, lambda k, g, b: off if g == final else (b or g))
    assert not source.finished
    for now in (10.0, 11.0, math.nextafter(12.0, 0.0)):
        hold(source, off, now)
        assert not source.finished
    with pytest.raises(ServoError, match=r"from its goal 2\.0 s after the move ended") as err:
        hold(source, off, 12.0)
    names = gimbal.geometry.names
    degrees = 4 * 360 / 4096
    ids = gimbal.cycle.bus.ids
    assert str(err.value) == (
        f"servo ID {ids[1]}: joint {names[1]!r} is {degrees:.2f} deg from its goal 2.0 s after "
        "the move ended"
    )
    assert err.value.servo_id == ids[1]


def test_state_before_the_first_sample_is_the_plans_start(gimbal):
    """A plan started at rest where it begins, before its first advance (a Ctrl-C between the
    switch and the first cycle asks for it): the commanded state is the plan's first sample,
    at its velocity, no acceleration, checked before the move. Catches a join sample taken
    for the state before any was played."""
    traj = a_plan(gimbal)
    source = source_of(gimbal, traj)
    source.start(Commanded(list(traj.joints[0]), REST, REST), 0.0)
    state = source.state()
    assert isinstance(state, Commanded)
    assert state.position == list(traj.joints[0]) and state.velocity == list(traj.velocities[0])
    assert state.acceleration == REST and source.prechecked


@pytest.mark.parametrize("k", [1, 4, 9])
def test_a_switch_after_sample_k_starts_with_its_last_periods_acceleration(gimbal, k):
    """After sample k (all three joints moving), the state a switch starts from is sample k's
    position and velocity with (v[k] - v[k-1]) / (t[k] - t[k-1]) per joint (docs/control.md),
    computed here with numpy over the trajectory. Catches a joint's acceleration with the
    velocities added or multiplied by the period."""
    traj = a_plan(gimbal)
    source = source_of(gimbal, traj)
    source.start(Commanded(list(traj.joints[0]), REST, REST), 0.0)
    for j in range(k + 1):
        source.observe(source.advance(j * 0.01), j * 0.01)
    want = (np.diff(traj.velocities, axis=0) / np.diff(traj.t)[:, None])[k - 1]
    assert np.all(np.abs(want) > 1e-6)  # every joint tells
    state = source.state()
    np.testing.assert_array_equal(state.position, traj.joints[k])
    np.testing.assert_array_equal(state.velocity, traj.velocities[k])
    np.testing.assert_allclose(state.acceleration, want, rtol=1e-12)


def start_at(source, position):
    """``source`` started at rest at ``position``: was it joined (True) or played as it is."""
    source.start(Commanded(list(position), REST, REST), 0.0)
    return bool(source.join)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_plan_at_rest_exactly_one_tick_from_its_start_is_played_as_it_is(gimbal, joint):
    """The joints at rest exactly one tick (unrounded, to the last bit) from the plan's first
    sample on one joint: played as it is (docs/control.md: within a tick); the next float
    further: joined. Catches the tick compared with ``<``, or the two poses added."""
    traj = a_plan(gimbal)
    scale = gimbal.cycle.scale
    start = list(traj.joints[0])
    here = list(start)
    here[joint] = start[joint] + 1.0 / TICKS_PER_RAD
    for _ in range(64):  # the float whose unrounded tick is exactly one from the start's
        d = scale.exact(here)[joint] - scale.exact(start)[joint]
        if d == 1.0:
            break
        here[joint] = math.nextafter(here[joint], -math.inf if d > 1.0 else math.inf)
    assert scale.exact(here)[joint] - scale.exact(start)[joint] == 1.0
    assert not start_at(source_of(gimbal, traj), here)
    further = list(here)
    while scale.exact(further)[joint] - scale.exact(start)[joint] == 1.0:
        further[joint] = math.nextafter(further[joint], math.inf)
    assert start_at(source_of(gimbal, traj), further)


def test_the_rate_source_follows_until_its_dead_man_time_and_brakes_after_it(gimbal):
    """A rate source with its dead-man time at 1.5 s: at 1.4 s and at exactly 1.5 s it follows
    the rate (mode ``rate``, no notice); at the next float after 1.5 s it says it stops and
    brakes (``stopping``). Catches the dead-man time met with ``>=``."""
    c = gimbal.cycle
    omega = np.radians([0.0, 0.0, 20.0])
    rate = RateSource(c.motion, c.scale, c.geometry, omega, "base", 1.5)
    rate.start(c.source.state(), 1.3)
    for now in (1.3, 1.4, 1.5):
        rate.advance(now)
        assert rate.mode == "rate" and rate.notice is None, now
    rate.advance(math.nextafter(1.5, 2.0))
    assert rate.mode == "stopping"
    assert rate.notice == ("stop", "rate input stopped (dead-man): braking to rest")


def test_the_hold_after_a_move_is_idle_at_its_final_pose_before_its_first_cycle(gimbal):
    """A planned move that reached its goal is replaced by the hold in its last cycle; what
    another thread reads before the next cycle (live state, ``cycle.source.goal``, which the
    MAVLink and ROS 2 front ends read) is already ``idle`` at the final joints, no joint at a
    limit. Catches the hold's first mode or goal set only by its first advance."""
    traj = a_plan(gimbal)
    with gimbal.live(thread=False) as live:
        move = gimbal.cycle.planned(traj)
        gimbal.cycle.post("planned", move)
        while not move.done:
            live.step()
        state = live.state()
        assert state.mode == "idle" and state.at_limit == (False, False, False)
        np.testing.assert_array_equal(gimbal.cycle.source.goal, traj.joints[-1])


def test_a_planned_move_before_it_is_posted(gimbal):
    """A PlannedMove not yet posted: not done (False, a bool), no error, and its source's
    commanded joints are the plan's first sample (other threads read ``cycle.source.goal``
    between the switch to it and its first cycle)."""
    traj = a_plan(gimbal)
    move = gimbal.cycle.planned(traj)
    assert move.done is False and move.error is None
    assert move.source.goal == list(traj.joints[0])


def test_a_planned_move_reports_each_samples_velocity_and_time(gimbal):
    """While a move streams, the live state's commanded velocities are the sample's (the
    trajectory's), and ``on_step`` gets each sample's index and time (s) with the present
    ticks as int64. Catches a sample's velocity or time not handed on."""
    traj = a_plan(gimbal)
    calls = []
    with gimbal.live(thread=False) as live:
        move = gimbal.cycle.planned(traj, on_step=lambda k, t, p: calls.append((k, t, p.dtype)))
        gimbal.cycle.post("planned", move)
        for k in range(len(traj.t)):
            live.step()
            np.testing.assert_array_equal(live.state().velocities, traj.velocities[k])
        while not move.done:
            live.step()
    assert calls == [(k, t, np.dtype(np.int64)) for k, t in enumerate(traj.t.tolist())]


def test_the_hold_writes_the_final_samples_ticks_when_the_last_two_differ(open_config):
    """Accelerations of 10⁵ °/s² and jerks of 10⁸ °/s³: the plan's last two samples are
    ticks apart. Past the last sample, the hold writes the final sample's ticks (the tick
    formula), not the one before. Catches the hold of another sample."""
    g = open_config(with_joint_limits(max_accel_deg_s2=1e5, max_jerk_deg_s3=1e8))
    traj = g.plan([Q.from_euler("ZYX", [60, 20, -20], degrees=True)])
    final, before = ticks_of(g, traj.joints[-1]), ticks_of(g, traj.joints[-2])
    assert final != before  # a case to tell
    source = source_of(g, traj, tolerance_ticks=(1.0, 1.0, 1.0))
    stream(source, lambda k, goal, b: [x + 50 for x in goal])  # (far: not arrived)
    assert not source.finished
    assert hold(source, [x + 50 for x in final], 1.0) == final
    assert source.goal == list(traj.joints[-1]) and source.velocity == REST


def test_a_target_held_back_to_a_brake_is_not_finished_when_the_brake_ends_at_rest():
    """From a state that cannot stop inside a joint's range (0.7 rad at 180 deg/s toward a
    1.0 rad end), a target is held back to a brake; the cycle at which the brake comes to rest
    beyond the end is not the target reached (finished only at the target, at rest)."""
    speed, accel, jerk = math.radians(180), math.radians(720), math.radians(7200)
    motion = JointMotion(0.01, [speed] * 3, [accel] * 3, [jerk] * 3, [-1.0] * 3, [1.0] * 3)
    scale = TickScale([2048.0] * 3, [TICKS_PER_RAD] * 3)
    source = TargetSource(motion, scale, [0.8, 0.0, 0.0], generation=1)
    source.start(Commanded([0.7, 0.0, 0.0], [speed, 0.0, 0.0], REST), 0.0)
    at_rest_outside = None
    for k in range(400):
        source.advance(k * 0.01)
        if motion.at_rest and motion.position[0] > 1.0 and at_rest_outside is None:
            at_rest_outside = k
            assert not source.finished
        if source.finished:
            break
    assert at_rest_outside is not None  # the brake did end at rest beyond the range end
    assert source.finished and motion.position[0] == pytest.approx(0.8, abs=1e-9)
