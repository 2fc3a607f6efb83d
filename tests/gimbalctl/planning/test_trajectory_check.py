"""``Trajectory.check`` refuses each breach on its own, not only when another limit also breaks.

The trajectories here are built by hand: joints at rest or at a gentle constant speed (well
inside the speed and acceleration limits), quaternions from SciPy's ``from_euler`` of the
gimbal's sequence (ZYX intrinsic, the camera's orientation), so only the one breach under test
can trip. Limits are config/gimbal.toml's: yaw ±170°, pitch ±100°, roll ±150°, 180 deg/s.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl.errors import LimitError, PlanError
from gimbalctl.planning.trajectory import Trajectory

RATE = 100.0  # Hz


def trajectory(geom, joints_deg, *, cap=None, velocities=None, jerk_limited=False, t=None):
    joints = np.radians(np.asarray(joints_deg, dtype=float))
    n = len(joints)
    t = np.arange(n) / RATE if t is None else np.asarray(t, dtype=float)
    if velocities is None:
        velocities = np.gradient(joints, t, axis=0) if n > 1 else np.zeros((n, 3))
    quats = Rotation.from_euler("ZYX", joints).as_quat()  # xyzw
    waypoint = np.zeros(n, dtype=int)
    return Trajectory(
        geom, t, quats, joints, np.asarray(velocities), waypoint, cap, jerk_limited=jerk_limited
    )


def ramp(start, end, n=50):
    return np.linspace(start, end, n)


def test_a_gentle_move_inside_every_limit_passes(geom):
    trajectory(geom, ramp([0, 0, 0], [10, -5, 3])).check()


@pytest.mark.parametrize(
    ("joint", "k", "limit"), [("yaw", 0, 170.0), ("pitch", 1, 100.0), ("roll", 2, 150.0)]
)
@pytest.mark.parametrize("sign", [1, -1])
def test_a_joint_resting_just_outside_its_range_is_refused_and_named(geom, joint, k, limit, sign):
    rest = np.zeros((20, 3))
    rest[:, k] = sign * (limit + 0.01)  # at rest: no speed or acceleration to trip instead
    with pytest.raises(LimitError, match=rf"angle {sign * (limit + 0.01):.4f} deg outside") as e:
        trajectory(geom, rest).check()
    assert e.value.joint == joint


@pytest.mark.parametrize(("k", "limit"), [(0, 170.0), (1, 100.0), (2, 150.0)])
def test_a_joint_resting_exactly_on_its_limit_passes(geom, k, limit):
    for sign in (1, -1):
        rest = np.zeros((20, 3))
        rest[:, k] = sign * limit
        trajectory(geom, rest).check()


def test_a_slow_drift_past_the_limit_is_refused_at_the_first_sample_outside(geom):
    joints = ramp([0, 0, 149.0], [0, 0, 151.0], n=101)  # 2 deg in 1 s: far under 180 deg/s
    with pytest.raises(LimitError, match=r"sample (\d+) .*angle 150\.0\d+ deg outside") as e:
        trajectory(geom, joints).check()
    first_outside = int(np.argmax(joints[:, 2] > 150.0))
    assert f"sample {first_outside} " in str(e.value)
    assert e.value.joint == "roll"


def test_a_stored_velocity_over_the_limit_is_refused_even_if_the_joints_rest(geom):
    rest = np.zeros((10, 3))
    vel = np.zeros((10, 3))
    vel[4, 1] = math.radians(181.0)
    with pytest.raises(LimitError, match=r"stored velocity 181\.0000 deg/s exceeds") as e:
        trajectory(geom, rest, velocities=vel).check()
    assert e.value.joint == "pitch"


def test_a_quaternion_that_is_not_the_joints_orientation_is_refused(geom):
    traj = trajectory(geom, ramp([0, 0, 0], [5, 5, 5], n=10))
    quats = traj.quaternions.copy()
    quats[3] = Rotation.from_euler("ZYX", np.radians([5.0, 5.0, 5.0])).as_quat()
    bad = Trajectory(geom, traj.t, quats, traj.joints, traj.velocities, traj.waypoint)
    with pytest.raises(PlanError, match="sample 3: quaternion differs"):
        bad.check()


def test_the_camera_speed_cap_is_checked_on_its_own(geom):
    joints = ramp([0, 0, 0], [30, 0, 0], n=101)  # 30 deg/s yaw
    trajectory(geom, joints, cap=math.radians(31.0)).check()
    with pytest.raises(LimitError, match=r"camera speed 30\.\d+ deg/s exceeds the cap 29\.0"):
        trajectory(geom, joints, cap=math.radians(29.0)).check()


def test_a_jump_in_joint_speed_is_refused_by_the_acceleration_check_alone(geom):
    # at rest, then 100 deg/s of yaw from one sample to the next: 10,000 deg/s² > 720 deg/s²;
    # stored velocities and speeds stay inside their limits
    joints = np.zeros((20, 3))
    joints[10:, 0] = np.arange(10) * 1.0  # 1 deg per 10 ms sample
    vel = np.zeros((20, 3))
    vel[10:, 0] = math.radians(100.0)
    with pytest.raises(
        LimitError, match=r"finite-difference acceleration 10000\.0+ deg/s² exceeds"
    ) as e:
        trajectory(geom, joints, velocities=vel).check()
    assert (e.value.joint, e.value.waypoint) == ("yaw", 0)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_a_step_faster_than_the_speed_limit_is_refused_even_in_a_short_trajectory(geom, n):
    joints = np.zeros((n, 3))
    joints[-1, 2] = 2.0  # 2 deg in 10 ms: 200 deg/s > 180 deg/s; stored velocities all zero
    with pytest.raises(LimitError, match=r"finite-difference speed 200\.0+ deg/s exceeds") as e:
        trajectory(geom, joints, velocities=np.zeros((n, 3))).check()
    assert e.value.joint == "roll"


def test_speed_and_camera_speed_exactly_at_their_limits_pass(geom):
    joints = ramp([0, 0, 0], [0, 0, 18.0], n=11)  # 18 deg in 0.1 s: exactly 180 deg/s
    vel = np.zeros((11, 3))
    vel[:, 2] = math.radians(180.0)
    trajectory(geom, joints, velocities=vel, cap=math.radians(180.0)).check()
    two = ramp([0, 0, 0], [0, 0, 1.8], n=2)  # a two-sample move at the cap
    trajectory(geom, two, velocities=np.zeros((2, 3)), cap=math.radians(180.0)).check()
    with pytest.raises(LimitError, match=r"camera speed 180\.0+ deg/s exceeds the cap 179\.9") as e:
        trajectory(geom, two, velocities=np.zeros((2, 3)), cap=math.radians(179.9)).check()
    assert e.value.waypoint == 0


def test_a_range_breach_names_the_range_and_the_waypoint(geom):
    rest = np.zeros((5, 3))
    rest[:, 2] = 151.0
    traj = trajectory(geom, rest)
    waypoints = np.array([0, 0, 1, 1, 1])
    bad = Trajectory(geom, traj.t, traj.quaternions, traj.joints, traj.velocities, waypoints)
    with pytest.raises(
        LimitError, match=r"angle 151\.0000 deg outside \[-150\.0000, 150\.0000\]"
    ) as e:
        bad.check()
    assert (e.value.joint, e.value.waypoint) == ("roll", 0)
    rest[:2, 2] = 0.0
    traj = trajectory(geom, rest, velocities=np.zeros((5, 3)))
    moved = Trajectory(geom, traj.t, traj.quaternions, traj.joints, traj.velocities, waypoints)
    with pytest.raises(LimitError, match="sample 2 ") as e:
        moved.check()
    assert e.value.waypoint == 1


# A step of x deg at the last of 4 samples, 10 ms apart: speed x/dt, acceleration x/dt² (the
# second difference over the mean step), jerk x/dt³. The gimbal's limits: 180 deg/s, 720 deg/s²,
# 7200 deg/s³ (config/gimbal.toml).
@pytest.mark.parametrize(("k", "joint"), [(0, "yaw"), (1, "pitch"), (2, "roll")])
def test_a_jerk_limited_trajectory_is_refused_on_its_jerk_alone(geom, k, joint):
    joints = np.zeros((4, 3))
    joints[3, k] = 0.05  # 5 deg/s, 500 deg/s², 50,000 deg/s³
    samples = trajectory(geom, joints, velocities=np.zeros((4, 3)), jerk_limited=True)
    with pytest.raises(
        LimitError,
        match=r"sample 0 \(t = 0\.0000 s\): finite-difference jerk 50000\.0000 deg/s³ exceeds "
        r"the limit 7200\.0000 deg/s³",
    ) as e:
        samples.check()
    assert e.value.joint == joint
    # the same samples planned without jerk limits keep every other limit
    trajectory(geom, joints, velocities=np.zeros((4, 3))).check()


def test_a_jerk_just_inside_the_limit_passes(geom):
    joints = np.zeros((4, 3))
    joints[3, 0] = 0.0071  # 7,100 deg/s³
    trajectory(geom, joints, velocities=np.zeros((4, 3)), jerk_limited=True).check()


def test_three_samples_are_enough_for_the_acceleration_check(geom):
    joints = np.zeros((3, 3))
    joints[2, 0] = 0.1  # at rest, then 10 deg/s within 10 ms: 1,000 deg/s² > 720
    with pytest.raises(
        LimitError, match=r"sample 0 .*finite-difference acceleration 1000\.0+ deg/s² exceeds"
    ):
        trajectory(geom, joints, velocities=np.zeros((3, 3))).check()


def test_the_acceleration_of_uneven_steps_uses_the_mean_of_its_own_two_steps(geom):
    # steps of 20, 10 and 40 ms, yaw still and then 0.4 deg in the last step (10 deg/s): the
    # last second difference over the mean of its two steps (25 ms) is 400 deg/s² (inside 720;
    # over the first and last steps it would be 333); 0.8 deg gives 800: refused
    t = [0.0, 0.02, 0.03, 0.07]
    joints = np.zeros((4, 3))
    joints[3, 0] = 0.4
    trajectory(geom, joints, velocities=np.zeros((4, 3)), t=t).check()
    joints[3, 0] = 0.8
    with pytest.raises(
        LimitError, match=r"sample 1 .*finite-difference acceleration 800\.0+ deg/s² exceeds"
    ):
        trajectory(geom, joints, velocities=np.zeros((4, 3)), t=t).check()
