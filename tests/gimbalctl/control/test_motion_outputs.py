"""What one cycle of the online generator hands back (``MotionStep``) and how the camera cap
is shared out (``speed_shares``), against Ruckig's own numbers and the rule as documented
(docs/control.md "The camera speed cap in every mode"). Found by mutation testing (issue 26):
these outputs were computed but no test read them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from gimbalctl.control.motion import SHARE_FLOOR, SHARE_HORIZON_S, JointMotion, speed_shares

SPEED, ACCEL, JERK = math.radians(180), math.radians(720), math.radians(7200)
PERIOD = 0.01


def motion(lower=(-3.0,) * 3, upper=(3.0,) * 3, cap=None):
    return JointMotion(
        PERIOD, [SPEED] * 3, [ACCEL] * 3, [JERK] * 3, list(lower), list(upper), camera_cap=cap
    )


def test_a_position_step_reports_the_state_of_ruckigs_trajectory_one_period_on():
    """The step's position, velocity and acceleration are Ruckig's offline trajectory at
    t = one period (the same limits, time-synchronised), not held_back, not limited."""
    start, target = [0.2, -0.4, 0.1], [1.0, 0.5, -0.8]
    inp = InputParameter(3)
    inp.current_position, inp.target_position = start, target
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [SPEED] * 3, [ACCEL] * 3, [JERK] * 3
    traj = Trajectory(3)
    assert Ruckig(3).calculate(inp, traj) == Result.Working
    m = motion()
    m.reset(start)
    for k in range(1, 6):
        step = m.to_position(target)
        p, v, a = traj.at_time(k * PERIOD)
        assert step.position == pytest.approx(p, abs=1e-12)
        assert step.velocity == pytest.approx(v, abs=1e-9)
        assert step.acceleration == pytest.approx(a, abs=1e-7)
        assert step.held_back is False and step.limited == (False, False, False)
        assert step.finished is False


def test_a_rate_step_reports_its_velocity_and_acceleration():
    """From rest toward 1 rad/s on yaw: after one period the acceleration is the jerk limit
    times the period and the velocity half that times the period (constant jerk)."""
    m = motion()
    m.reset([0.0, 0.0, 0.0])
    step = m.at_rate([1.0, 0.0, 0.0])
    assert step.acceleration[0] == pytest.approx(JERK * PERIOD, rel=1e-9)
    assert step.velocity[0] == pytest.approx(JERK * PERIOD**2 / 2, rel=1e-9)
    assert step.held_back is False


DIST = st.floats(-3.0, 3.0)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.tuples(DIST, DIST, DIST),
    st.tuples(DIST, DIST, DIST),
    st.floats(0.2, 2.0),
)
def test_speed_shares_from_rest_split_the_cap_in_proportion_to_the_distance_to_go(
    position, target, cap
):
    """At rest, each joint's share is its floor (SHARE_FLOOR x cap, or distance / horizon)
    plus the rest of the cap in proportion to its distance |target - position| (from any
    position, not only from 0), the shares add up to the cap unless a joint is held at its
    own speed limit."""
    shares = speed_shares(
        cap, [SPEED] * 3, [JERK] * 3, [0.0] * 3, [0.0] * 3, list(position), list(target)
    )
    n = np.abs(np.array(target) - np.array(position))
    floors = np.maximum(SHARE_FLOOR * cap, n / SHARE_HORIZON_S)
    spare = cap - floors.sum()
    want = floors + (spare * n / n.sum() if n.sum() > 1e-12 else spare / 3.0)  # rad
    want = np.minimum(want, SPEED)
    np.testing.assert_allclose(shares, want, rtol=1e-12, atol=1e-15)
    assert sum(shares) <= cap * (1 + 1e-12)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_speed_shares_reserve_what_a_moving_joint_reaches_anyway(joint):
    """A joint at 0.5 rad/s speeding up at 2 rad/s²: it reaches 0.5 + 2·2/(2J) rad/s before
    the jerk limit stops its acceleration; that much is its own, the rest of the cap is
    shared by distance. Catches the carried-on speed left out or mis-scaled for any joint
    (the shares could then add past the cap)."""
    cap, v, a = 1.5, 0.5, 2.0
    reach = v + a * abs(a) / (2 * JERK)
    velocity, acceleration = [0.0] * 3, [0.0] * 3
    velocity[joint], acceleration[joint] = v, a
    position, target = [0.3, -0.2, 0.1], [1.3, 0.3, 0.1]
    shares = speed_shares(cap, [SPEED] * 3, [JERK] * 3, velocity, acceleration, position, target)
    n = np.abs(np.array(target) - np.array(position))
    floors = np.maximum(SHARE_FLOOR * cap, n / SHARE_HORIZON_S)
    reserve = np.zeros(3)
    reserve[joint] = reach
    spare = cap - floors.sum() - reach
    want = floors + reserve + spare * n / n.sum()
    np.testing.assert_allclose(shares, want, rtol=1e-12)
    assert sum(shares) == pytest.approx(cap, rel=1e-12)
