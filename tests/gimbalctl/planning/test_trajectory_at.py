"""``Trajectory.at(t)``: the state between samples, against independent interpolation; and
what a Trajectory refuses to be built from (shapes named by field) and keeps read-only.

Truth: ``numpy.interp`` per joint for the joints and velocities, SciPy's ``Slerp`` for the
quaternion (sign-insensitive comparison), the samples themselves at their own times; the
trajectory is a planned move on config/gimbal.toml.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from gimbalctl import Quaternion
from gimbalctl.errors import InputError
from gimbalctl.planning.planner import plan
from gimbalctl.planning.trajectory import Trajectory


@pytest.fixture(scope="module")
def traj(geom):
    """A stop-to-stop move of all three joints (geom: config/gimbal.toml, planning conftest)."""
    target = Quaternion.from_euler("ZYX", [40.0, -25.0, 10.0], degrees=True)
    return plan(geom, np.zeros(3), [target], rate_hz=100.0)


def angle(q1, q2):
    """The rotation angle (rad) between two xyzw quaternions, by SciPy."""
    return float(
        np.linalg.norm((Rotation.from_quat(q1).inv() * Rotation.from_quat(q2)).as_rotvec())
    )


@settings(max_examples=200, deadline=None)
@given(u=st.floats(0.0, 1.0, allow_nan=False))
def test_between_samples_the_state_is_interpolated(traj, u):
    t = float(u * traj.t[-1] * 0.999999)
    s = traj.at(t)
    assert s.t == t
    for j in range(3):
        assert s.joints[j] == pytest.approx(np.interp(t, traj.t, traj.joints[:, j]), abs=1e-12)
        assert s.velocity[j] == pytest.approx(np.interp(t, traj.t, traj.velocities[:, j]), abs=1e-9)
    expected = Slerp(traj.t, Rotation.from_quat(traj.quaternions))([t]).as_quat()[0]
    assert angle(np.asarray(s.quaternion), expected) < 1e-9


def test_at_a_sample_time_it_is_that_sample(traj):
    for k in (0, 1, len(traj) // 2, len(traj) - 2):
        s = traj.at(float(traj.t[k]))
        np.testing.assert_allclose(s.joints, traj.joints[k], atol=1e-12)
        np.testing.assert_allclose(s.velocity, traj.velocities[k], atol=1e-9)
        assert angle(np.asarray(s.quaternion), traj.quaternions[k]) < 1e-9


def test_at_and_after_the_end_it_rests_at_the_last_sample(traj):
    end = traj.at(float(traj.t[-1]))
    np.testing.assert_array_equal(end.joints, traj.joints[-1])
    np.testing.assert_array_equal(end.velocity, traj.velocities[-1])
    assert angle(np.asarray(end.quaternion), traj.quaternions[-1]) == 0.0
    later = traj.at(float(traj.t[-1]) + 3.0)
    assert angle(np.asarray(later.quaternion), traj.quaternions[-1]) == 0.0
    np.testing.assert_array_equal(later.joints, traj.joints[-1])
    np.testing.assert_array_equal(later.velocity, np.zeros(3))
    assert later.t == float(traj.t[-1]) + 3.0
    later.joints[0] = 99.0  # a copy: the trajectory is untouched
    assert traj.joints[-1, 0] != 99.0


@pytest.mark.parametrize(
    ("t", "message"),
    [
        ("soon", r"Trajectory\.at: t must be a time in s, got 'soon'"),
        (None, r"Trajectory\.at: t must be a time in s, got None"),
        (-0.5, r"Trajectory\.at: t must be a finite time >= 0 s, got -0\.5"),
        (math.nan, r"Trajectory\.at: t must be a finite time >= 0 s, got nan"),
        (math.inf, r"Trajectory\.at: t must be a finite time >= 0 s, got inf"),
    ],
)
def test_a_bad_time_is_refused(traj, t, message):
    with pytest.raises(InputError, match=message):
        traj.at(t)


def test_a_trajectory_that_ends_moving_gives_its_last_velocity_at_the_end_and_rest_after(geom):
    # built by hand: yaw at a constant 20 deg/s over 3 samples, its velocity stored
    t = np.array([0.0, 0.01, 0.02])
    joints = np.zeros((3, 3))
    joints[:, 0] = np.radians([0.0, 0.2, 0.4])
    vel = np.zeros((3, 3))
    vel[:, 0] = math.radians(20.0)
    quats = Rotation.from_euler("ZYX", joints).as_quat()
    moving = Trajectory(geom, t, quats, joints, vel, np.zeros(3, dtype=int))
    np.testing.assert_array_equal(moving.at(0.02).velocity, vel[-1])
    np.testing.assert_array_equal(moving.at(0.03).velocity, np.zeros(3))
    two = Trajectory(geom, t[:2], quats[:2], joints[:2], vel[:2], np.zeros(2, dtype=int))
    assert two.at(0.005).joints[0] == pytest.approx(math.radians(0.1), abs=1e-15)


def arrays(n=3):
    """Consistent arrays of an n-sample trajectory at rest (t, quaternions, joints, velocities,
    waypoint)."""
    joints = np.zeros((n, 3))
    return [
        np.arange(n) / 100.0,
        Rotation.from_euler("ZYX", joints).as_quat(),
        joints,
        np.zeros((n, 3)),
        np.zeros(n, dtype=int),
    ]


@pytest.mark.parametrize(
    ("k", "name", "bad", "want", "got"),
    [
        (0, "t", np.zeros((3, 1)), r"\(-1,\)", r"\(3, 1\)"),
        (1, "quaternions", np.zeros((3, 3)), r"\(3, 4\)", r"\(3, 3\)"),
        (2, "joints", np.zeros((2, 3)), r"\(3, 3\)", r"\(2, 3\)"),
        (3, "velocities", np.zeros((3, 2)), r"\(3, 3\)", r"\(3, 2\)"),
        (4, "waypoint", np.zeros(4, dtype=int), r"\(3,\)", r"\(4,\)"),
    ],
)
def test_arrays_of_the_wrong_shape_are_refused_naming_the_field(geom, k, name, bad, want, got):
    parts = arrays()
    parts[k] = bad
    with pytest.raises(InputError, match=rf"Trajectory\.{name}: expected shape {want}, got {got}"):
        Trajectory(geom, *parts)


def test_an_empty_trajectory_is_refused(geom):
    with pytest.raises(InputError, match=r"Trajectory\.t: expected shape \(0,\), got \(0,\)"):
        Trajectory(geom, *arrays(0))


def test_a_trajectorys_arrays_are_read_only(geom):
    traj = Trajectory(geom, *arrays())
    for name in ("t", "quaternions", "joints", "velocities", "waypoint"):
        with pytest.raises(ValueError, match=r"read-only"):
            getattr(traj, name)[0] = 1
