"""Setpoint flags -> base-relative targets, and the reachable part of an unreachable one.

Truth: SciPy. A vehicle attitude V (body -> earth) and a base-relative target B give the
camera's earth attitude V·B; the locks are checked on that product's ZYX angles (in NED, the
frame MAVLink states them in, through the FRD/NED conversion SciPy's numbers go through).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

from gimbalctl.formats.config import load_config
from gimbalctl.gimbal import geometry_from_config
from gimbalctl.mavlink.frames import from_mavlink_q, to_mavlink_q
from gimbalctl.mavlink.rates import euler_rates_to_base
from gimbalctl.mavlink.setpoint import (
    joint_axes,
    reachable_joints,
    resolve,
    yaw_in_earth_frame,
)
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.kinematics import fk
from gimbalctl.rotation.quaternion import Quaternion

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
F = mav
HORIZON = F.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | F.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
EARTH = F.GIMBAL_DEVICE_FLAGS_YAW_LOCK | F.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
VEHICLE = F.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME


def ned(ypr_deg):
    """A MAVLink (FRD/NED) attitude given as ZYX degrees, converted to gimbalctl's frames."""
    x, y, z, w = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    return from_mavlink_q((w, x, y, z))


def ned_ypr(q):
    """ZYX degrees of a gimbalctl quaternion, as MAVLink (FRD/NED) states them (SciPy)."""
    w, x, y, z = to_mavlink_q(q)
    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)


def test_yaw_frame_rules_of_the_protocol():
    assert yaw_in_earth_frame(F.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME)
    assert not yaw_in_earth_frame(VEHICLE | F.GIMBAL_DEVICE_FLAGS_YAW_LOCK)
    assert yaw_in_earth_frame(F.GIMBAL_DEVICE_FLAGS_YAW_LOCK)  # old managers
    assert not yaw_in_earth_frame(0)


def test_follow_takes_the_setpoint_relative_to_the_base():
    sp = ned([20, -30, 5])
    r = resolve(sp, VEHICLE, ned([70, 10, -8]))
    assert r.body.angle_to(sp) < 1e-12
    assert r.flags == VEHICLE and not r.fallback


@pytest.mark.parametrize("vehicle_yaw", [0, 60, -30, 179])
def test_yaw_lock_holds_north(vehicle_yaw):
    sp = ned([10, -20, 0])
    vehicle = ned([vehicle_yaw, 0, 0])
    r = resolve(sp, HORIZON | EARTH, vehicle)
    earth = ned_ypr(vehicle * r.body)
    assert earth == pytest.approx([10, -20, 0], abs=1e-9)
    assert r.flags & F.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME and not r.fallback


@pytest.mark.parametrize(("roll", "pitch"), [(15, 0), (-15, 0), (0, 15), (0, -15), (15, -15)])
def test_horizon_lock_holds_the_horizon_while_the_vehicle_tilts(roll, pitch):
    sp = ned([0, -30, 0])  # 30° down, relative to the heading
    vehicle = ned([40, pitch, roll])
    r = resolve(sp, HORIZON | VEHICLE, vehicle)
    yaw, p, rl = ned_ypr(vehicle * r.body)
    assert (p, rl) == pytest.approx((-30, 0), abs=1e-9)
    assert yaw == pytest.approx(40, abs=1e-9)  # yaw follows the vehicle's heading


def test_pitch_lock_alone_keeps_pitch_to_the_horizon_and_roll_with_the_body():
    vehicle = ned([0, 10, 12])
    r = resolve(ned([0, -20, 0]), F.GIMBAL_DEVICE_FLAGS_PITCH_LOCK | VEHICLE, vehicle)
    follow = ned_ypr(vehicle * ned([0, -20, 0]))
    _, pitch, roll = ned_ypr(vehicle * r.body)
    assert pitch == pytest.approx(-20, abs=1e-9)
    assert roll == pytest.approx(follow[2], abs=1e-9)


def test_without_a_vehicle_attitude_locks_fall_back_to_follow_and_say_so():
    sp = ned([30, -10, 0])
    r = resolve(sp, HORIZON | EARTH, None)
    assert r.body.angle_to(sp) < 1e-12
    assert r.fallback and r.flags == VEHICLE


def geometry():
    return geometry_from_config(load_config(SIM, env={}))


def test_reachable_setpoint_is_solved_exactly():
    g = geometry()
    target = Quaternion.from_euler("ZYX", [0.3, 0.5, -0.1])
    joints, stopped = reachable_joints(g, target, np.zeros(3))
    assert fk(g, joints).angle_to(target) < 1e-12
    assert stopped == (False, False, False)


def test_unreachable_yaw_stops_at_the_range_and_says_which_joint():
    g = geometry()  # yaw range ±170°
    target = Quaternion.from_euler("ZYX", [math.radians(175), 0.2, 0.0])
    joints, stopped = reachable_joints(g, target, np.zeros(3))
    # the other branch (yaw -5°, pitch 180-11.5°) is outside pitch's ±100°, so yaw stops
    assert stopped[0] and not stopped[2]
    assert joints[0] == pytest.approx(math.radians(170))
    assert joint_axes(g) == ("yaw", "pitch", "roll")


def test_euler_rates_turn_the_camera_angles_at_those_rates():
    g = geometry()
    joints = np.array([0.7, -0.4, 0.2])
    q = fk(g, joints)
    rates = np.array([0.5, -0.2, 0.1])  # yaw, pitch, roll rad/s
    omega = euler_rates_to_base(rates, q)
    qdot = np.linalg.solve(axes(g, joints), omega)  # ZYX joints are the ZYX angles
    assert qdot == pytest.approx(rates, abs=1e-12)
