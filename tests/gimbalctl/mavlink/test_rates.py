"""Rates in and out: ZYX Euler-angle rates <-> the base-frame angular velocity.

Truth: SciPy. Turning the ZYX angles of an orientation at given rates for a short time and
reading the rotation vector of the change gives the angular velocity in the parent frame
(central difference); the inverse must give the rates back.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl.mavlink.rates import euler_rates_of, euler_rates_to_base
from gimbalctl.rotation.quaternion import Quaternion


def omega_by_scipy(ypr, rates, dt=1e-6):
    before = Rotation.from_euler("ZYX", np.asarray(ypr) - np.asarray(rates) * dt)
    after = Rotation.from_euler("ZYX", np.asarray(ypr) + np.asarray(rates) * dt)
    return (after * before.inv()).as_rotvec() / (2 * dt)


@pytest.mark.parametrize("seed", range(20))
def test_both_ways_against_scipy(seed):
    rng = np.random.default_rng(seed)
    ypr = rng.uniform([-3, -1.4, -3], [3, 1.4, 3])
    rates = rng.uniform(-1, 1, 3)
    q = Quaternion.from_euler("ZYX", ypr)
    omega = euler_rates_to_base(rates, q)
    assert omega == pytest.approx(omega_by_scipy(ypr, rates), abs=1e-6)
    assert euler_rates_of(omega, q) == pytest.approx(rates, abs=1e-9)


def test_a_pitch_rate_at_yaw_33_is_the_pitch_rate():
    q = Quaternion.from_euler("ZYX", [np.radians(33), 0, 0])
    omega = euler_rates_to_base([0, -0.40, 0], q)
    assert omega[:2] == pytest.approx(
        [0.40 * np.sin(np.radians(33)), -0.40 * np.cos(np.radians(33))]
    )
    assert euler_rates_of(omega, q) == pytest.approx([0, -0.40, 0])


def test_at_gimbal_lock_roll_and_yaw_rates_are_undefined():
    q = Quaternion.from_euler("ZYX", [0.3, np.pi / 2, 0.0])
    yaw_rate, pitch_rate, roll_rate = euler_rates_of([0.1, 0.2, 0.3], q)
    assert np.isnan(yaw_rate) and np.isnan(roll_rate) and np.isfinite(pitch_rate)
