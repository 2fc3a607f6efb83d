"""MAVLink's FRD/NED (w, x, y, z) <-> gimbalctl's REP 103 (x, y, z, w), with numbers.

The oracle is SciPy and plain geometry: in FRD a camera looking 30° down has its optical axis
at (cos 30°, 0, +sin 30°) (z points down), in REP 103 at (cos 30°, 0, −sin 30°) (z up); 45°
right is FRD yaw +45° and REP 103 yaw −45°; a 10° roll is +10° in both.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl.mavlink.frames import (
    from_mavlink_q,
    is_nan_quaternion,
    rate_from_mavlink,
    rate_to_mavlink,
    to_mavlink_q,
    ypr_to_mavlink,
)
from gimbalctl.rotation.quaternion import Quaternion

C = np.diag([1.0, -1.0, -1.0])  # the 180° turn about x that maps FRD <-> FLU

# (name, FRD yaw/pitch/roll deg as MAVLink means them, optical axis in FRD)
CASES = [
    ("30 down", (0, -30, 0), (math.cos(math.radians(30)), 0, math.sin(math.radians(30)))),
    ("45 right", (45, 0, 0), (math.cos(math.radians(45)), math.sin(math.radians(45)), 0)),
    ("rolled 10", (0, 0, 10), (1, 0, 0)),
    ("all three", (45, -30, 10), None),
]


def frd_wxyz(ypr_deg):
    x, y, z, w = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    return (w, x, y, z)


def same_rotation(a_wxyz, b_wxyz, atol=1e-12):
    a, b = np.asarray(a_wxyz), np.asarray(b_wxyz)
    return np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol)


@pytest.mark.parametrize(("name", "ypr", "axis"), CASES, ids=[c[0] for c in CASES])
def test_known_cases_from_mavlink(name, ypr, axis):
    ours = from_mavlink_q(frd_wxyz(ypr))
    r_frd = Rotation.from_euler("ZYX", ypr, degrees=True).as_matrix()
    assert np.allclose(ours.as_matrix(), C @ r_frd @ C, atol=1e-12)
    if axis is not None:
        assert np.allclose(ours.rotate([1, 0, 0]), C @ np.asarray(axis, dtype=float), atol=1e-12)
    yaw, pitch, roll = ours.as_euler("ZYX", degrees=True)
    assert np.allclose([yaw, pitch, roll], [-ypr[0], -ypr[1], ypr[2]], atol=1e-9)


@pytest.mark.parametrize(("name", "ypr", "axis"), CASES, ids=[c[0] for c in CASES])
def test_known_cases_to_mavlink(name, ypr, axis):
    ours = Quaternion.from_euler("ZYX", [-ypr[0], -ypr[1], ypr[2]], degrees=True)
    wxyz = to_mavlink_q(ours)
    assert same_rotation(wxyz, frd_wxyz(ypr))
    assert wxyz[0] >= 0
    assert np.allclose(
        ypr_to_mavlink(*np.radians([-ypr[0], -ypr[1], ypr[2]])), np.radians(ypr), atol=1e-15
    )


def test_round_trip_of_random_rotations():
    rng = np.random.default_rng(12)
    for q in Rotation.random(200, random_state=rng).as_quat():
        ours = Quaternion.from_xyzw(q)
        back = from_mavlink_q(to_mavlink_q(ours))
        assert back.angle_to(ours) < 1e-12


def test_angular_velocity_yaw_right_is_negative_z_here():
    # FRD z is down: +0.5 rad/s about it turns the camera right; in REP 103 that is -z
    assert np.allclose(rate_from_mavlink([0.0, 0.0, 0.5]), [0.0, 0.0, -0.5])
    assert rate_to_mavlink([0.1, 0.2, 0.3]) == pytest.approx((0.1, -0.2, -0.3))
    assert np.isnan(rate_from_mavlink([math.nan, 0, 0])[0])


@pytest.mark.parametrize("q", [(math.nan,) * 4, (1.0, math.nan, 0, 0), (0.0, 0.0, 0.0, 0.0)])
def test_nan_or_zero_quaternion_means_ignore(q):
    assert is_nan_quaternion(q)


def test_a_real_quaternion_is_not_ignored():
    assert not is_nan_quaternion((1.0, 0.0, 0.0, 0.0))
