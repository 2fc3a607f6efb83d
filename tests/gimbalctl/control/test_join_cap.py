"""Entering a planned move whose start is not where the joints are, and joins that must share
the camera speed cap: the join keeps every limit and the cap, and never jumps."""

import math

import numpy as np

from gimbalctl.control.join import join_path
from gimbalctl.control.motion import Commanded
from gimbalctl.planning.jacobian import axes


def camera_speeds(geometry, joints, velocities):
    omega = np.einsum("nij,nj->ni", axes(geometry, np.asarray(joints)), np.asarray(velocities))
    return np.linalg.norm(omega, axis=1)


def test_a_rest_to_rest_join_that_breaks_the_cap_at_full_joint_speeds_shares_it(gimbal):
    """From rest at (0, 0, 0) onto a plan starting at rest at (60°, -30°, 40°): at full joint
    speeds (180 °/s each, arriving together) the camera would turn faster than the 120 °/s cap;
    the join shares the cap as per-joint limits instead of refusing the move."""
    g = gimbal
    cap = g.settings.loop.max_camera_speed
    start = np.radians([60.0, -30.0, 40.0])
    traj = g.plan([g.home_orientation], start=start)
    state = Commanded([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    ranges = (g.cycle.lower, g.cycle.upper)
    rows, k = join_path(traj, state, g.geometry, ranges, None)  # without the cap ...
    uncapped = camera_speeds(g.geometry, [r.position for r in rows], [r.velocity for r in rows])
    assert uncapped.max() > cap * 1.05  # ... the cap would be broken (the case is real)
    rows, k = join_path(traj, state, g.geometry, ranges, cap)
    speeds = camera_speeds(g.geometry, [r.position for r in rows], [r.velocity for r in rows])
    assert speeds.max() <= cap * (1 + 1e-6)
    assert np.allclose(rows[-1].position, traj.joints[k])


def test_a_planned_move_made_from_a_pose_the_joints_left_is_joined_not_jumped_to(gimbal, recorder):
    """At rest at yaw 40° with a plan that starts at yaw 0° (made from a commanded pose since
    left): the cycle joins from yaw 40° and plays the plan; no goal step is faster than the
    joints' speed limit (a jump would be one 40° step)."""
    g = gimbal
    traj = g.plan([g.home_orientation], start=np.radians([0.0, 20.0, 0.0]))
    with g.live(thread=False) as live:
        live.set_joint_target(np.radians([40.0, 0.0, 0.0]))
        assert live.wait(5.0)
        n = len(recorder.cycles)
        report = g.cycle.play(g.cycle.planned(traj))
    assert report.joined and not report.stopped and report.fault is None
    goals = np.array([c.goal for c in recorder.cycles[n - 1 :]])
    dt = 1 / g.config.control.rate_hz
    steps = np.abs(np.diff(goals, axis=0)) / dt
    assert steps.max() <= math.radians(180.0) * 1.01
    assert np.allclose(g.joints(), traj.joints[-1], atol=math.radians(0.2))
