"""JointMotion against Ruckig's own numbers: extrema from dense sampling of Ruckig's
trajectory, durations from Ruckig's offline calculation, and the ranges never left."""

import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory

from gimbalctl.control.motion import JointMotion, extrema
from gimbalctl.errors import PlanError

SPEED, ACCEL, JERK = math.radians(180), math.radians(720), math.radians(7200)
PERIOD = 0.01


def limits_input(current, velocity, acceleration, target):
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity = list(current), list(velocity)
    inp.current_acceleration, inp.target_position = list(acceleration), list(target)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [SPEED] * 3, [ACCEL] * 3, [JERK] * 3
    return inp


def motion(lower=(-3.0,) * 3, upper=(3.0,) * 3):
    return JointMotion(PERIOD, [SPEED] * 3, [ACCEL] * 3, [JERK] * 3, list(lower), list(upper))


def test_extrema_match_dense_sampling_of_ruckigs_trajectory():
    rng = np.random.default_rng(7)
    for _ in range(60):
        inp = limits_input(
            rng.uniform(-1, 1, 3),
            rng.uniform(-SPEED, SPEED, 3),
            rng.uniform(-ACCEL, ACCEL, 3),
            rng.uniform(-1, 1, 3),
        )
        traj = Trajectory(3)
        assert Ruckig(3).calculate(inp, traj) in (Result.Working, Result.Finished)
        samples = np.array([traj.at_time(t)[0] for t in np.linspace(0, traj.duration, 4001)])
        lows, highs = extrema(traj)
        step = SPEED * traj.duration / 4000  # the most a sample grid can miss
        assert np.all(np.array(lows) <= samples.min(axis=0) + 1e-12)
        assert np.all(np.array(highs) >= samples.max(axis=0) - 1e-12)
        assert np.all(np.array(lows) >= samples.min(axis=0) - step)
        assert np.all(np.array(highs) <= samples.max(axis=0) + step)


def test_a_known_case_where_ruckigs_position_extrema_misses_the_peak():
    # pantor/ruckig#215: moving at 3 rad/s toward a target 0.1 rad ahead overshoots to ~0.5
    inp = InputParameter(1)
    inp.current_velocity, inp.target_position = [3.0], [0.1]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [3.14], [12.5], [125.0]
    traj = Trajectory(1)
    Ruckig(1).calculate(inp, traj)
    peak = max(traj.at_time(t)[0][0] for t in np.linspace(0, traj.duration, 2001))
    assert extrema(traj)[1][0] == pytest.approx(peak, abs=1e-6)
    assert peak > 0.49


def test_rest_to_rest_takes_ruckigs_own_duration():
    rng = np.random.default_rng(3)
    for _ in range(10):
        start, target = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        traj = Trajectory(3)
        Ruckig(3).calculate(limits_input(start, [0] * 3, [0] * 3, target), traj)
        m = motion()
        m.reset(list(start))
        cycles = 1
        while not m.to_position(list(target)).finished:
            cycles += 1
        assert cycles == math.ceil(traj.duration / PERIOD - 1e-9)
        assert m.position == pytest.approx(list(target), abs=1e-9)


def test_the_state_after_a_retarget_continues_without_a_jump():
    m = motion()
    m.reset([0.0, 0.0, 0.0])
    for _ in range(15):
        m.to_position([1.0, -1.0, 0.5])
    before_v, before_a = np.array(m.velocity), np.array(m.acceleration)
    m.to_position([-1.0, 1.0, 0.0])
    assert np.all(np.abs(np.array(m.acceleration) - before_a) <= JERK * PERIOD + 1e-9)
    assert np.all(np.abs(np.array(m.velocity) - before_v) <= ACCEL * PERIOD + 1e-9)
    assert np.linalg.norm(m.velocity) > 1.0  # still moving: no stop at the switch


def test_a_retarget_that_would_overshoot_a_range_brakes_first_and_stays_inside():
    m = motion(lower=(-1.0,) * 3, upper=(1.0,) * 3)
    m.reset([0.0, 0.0, 0.0])
    for _ in range(40):  # fast toward +0.95
        m.to_position([0.95, 0.0, 0.0])
    assert m.velocity[0] > 2.0
    held = False
    positions = []
    for _ in range(300):
        step = m.to_position([0.9, 0.0, 0.0])
        held |= step.held_back
        positions.append(step.position[0])
        if step.finished:
            break
    assert step.finished and m.position[0] == pytest.approx(0.9, abs=1e-9)
    assert max(positions) <= 1.0
    assert not held  # this retarget can stop inside: its own trajectory is taken


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_retarget_whose_trajectory_leaves_the_range_is_held_back_to_a_brake(direction):
    """From a state that no trajectory to the target keeps inside (Ruckig's own extrema say
    so), the step is held back: the joints brake (at rate 0, not flagged as braked for a
    range end: the brake is the stop itself), then go to the target."""
    lower, upper = (-1.0,) * 3, (1.0,) * 3
    state = ([0.7 * direction, 0.0, 0.0], [SPEED * direction, 0.0, 0.0], [0.0, 0.0, 0.0])
    target = [0.8 * direction, 0.0, 0.0]
    traj = Trajectory(3)
    assert Ruckig(3).calculate(limits_input(*state, target), traj) == Result.Working
    end = traj.position_extrema[0].max if direction > 0 else -traj.position_extrema[0].min
    assert end > upper[0]  # the direct trajectory would leave
    m = motion(lower=lower, upper=upper)
    m.set_state(*state)
    steps = [m.to_position(target) for _ in range(3)]
    assert all(s.held_back and not s.finished for s in steps)
    assert all(s.limited == (False, False, False) for s in steps)
    speeds = [abs(s.velocity[0]) for s in steps]
    assert speeds[0] < SPEED and speeds[1] < speeds[0] and speeds[2] < speeds[1]  # braking
    for _ in range(500):
        step = m.to_position(target)
        if step.finished:
            break
    assert step.finished and m.position[0] == pytest.approx(target[0], abs=1e-9)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_rate_mode_beyond_a_range_end_may_come_back_but_not_go_further(direction):
    """A joint braked to rest beyond its range's end (from a state that could not stop
    inside): a rate back toward the range is followed, a rate further out is braked."""
    m = motion(lower=(-1.0,) * 3, upper=(1.0,) * 3)
    m.set_state([0.7 * direction, 0.0, 0.0], [SPEED * direction, 0.0, 0.0], [0.0] * 3)
    for _ in range(200):
        m.at_rate([0.0, 0.0, 0.0])
        if m.at_rest:
            break
    assert m.at_rest and m.position[0] * direction > 1.0  # beyond the end
    outside = m.position[0]
    step = m.at_rate([-direction * 0.5, 0.0, 0.0])
    assert not step.limited[0] and step.velocity[0] * direction < 0.0
    back = motion(lower=(-1.0,) * 3, upper=(1.0,) * 3)
    back.set_state([outside, 0.0, 0.0], [0.0] * 3, [0.0] * 3)
    step = back.at_rate([direction * 0.5, 0.0, 0.0])
    assert step.limited[0] and step.velocity[0] == 0.0


def test_holding_still_at_rest_reports_rest():
    m = motion()
    m.reset([0.1, -0.2, 0.3])
    step = m.at_rate([0.0, 0.0, 0.0])
    assert step.finished and step.position == [0.1, -0.2, 0.3]
    assert step.velocity == [0.0] * 3 and step.acceleration == [0.0] * 3


def test_a_failed_online_generation_names_the_joints_and_velocities():
    """Ruckig refuses a non-finite target: a PlanError naming the state (rad, rad/s, rounded
    to 6 decimals), never a trajectory."""
    m = motion()
    m.set_state([0.1234567891, 0.0, 0.0], [0.5, -0.25, 0.0], [0.0] * 3)
    with pytest.raises(PlanError, match="online trajectory generation failed") as info:
        m.to_position([math.nan, 0.0, 0.0])
    assert str(info.value).endswith(
        "from joints [0.123457, 0.0, 0.0] rad, velocities [0.5, -0.25, 0.0] rad/s"
    )


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_rate_mode_brakes_before_the_range_end_and_reports_it(direction):
    m = motion(lower=(-1.0,) * 3, upper=(1.0,) * 3)
    m.reset([0.0, 0.0, 0.0])
    seen, limited = [], False
    for _ in range(200):
        step = m.at_rate([direction * SPEED, 0.0, 0.0])
        seen.append(step.position[0])
        limited |= step.limited[0]
    assert limited and step.limited[0]
    assert m.at_rest
    assert max(np.abs(seen)) <= 1.0
    assert abs(m.position[0]) > 0.95  # it used the range, braking only at its end
    step = m.at_rate([-direction * 1.0, 0.0, 0.0])  # away from the end is allowed
    assert not step.limited[0]


def test_a_rate_above_the_speed_limit_is_a_plan_error_not_a_silent_clamp():
    m = motion()
    m.reset([0.0, 0.0, 0.0])
    with pytest.raises(PlanError, match="beyond its speed limit"):
        m.at_rate([SPEED * 2, 0.0, 0.0])
