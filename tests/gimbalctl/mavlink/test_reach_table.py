"""A setpoint the joint ranges cannot reach: each joint outside its range stops at the
admissible angle nearest its wanted angle on the circle, and says so (AT_*_LIMIT), issue 26.

Truth: a brute-force scan of each joint's range (every 0.001°) for the angle nearest on the
circle, SciPy's ZYX angles of the setpoint for the wanted joint angles, and the joints of
config/sim.toml (yaw ±170°, pitch ±100°, roll ±150°).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl.formats.config import load_config
from gimbalctl.gimbal import geometry_from_config
from gimbalctl.mavlink.setpoint import reachable_joints
from gimbalctl.rotation.quaternion import Quaternion

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
RANGES_DEG = [(-170.0, 170.0), (-100.0, 100.0), (-150.0, 150.0)]


@pytest.fixture(scope="module")
def geometry():
    return geometry_from_config(load_config(SIM, env={}))


def nearest_on_circle(wanted_deg, low, high):
    """The angle of [low, high] (deg) nearest ``wanted_deg`` on the circle, by scanning."""
    grid = np.arange(round(low * 1000), round(high * 1000) + 1) / 1000.0
    distance = np.abs((grid - wanted_deg + 180.0) % 360.0 - 180.0)
    return float(grid[np.argmin(distance)])


CASES = {
    # name: (target ZYX deg, the present joints deg the solution is seeded from)
    "yaw_beyond_the_top": ((175.0, 10.0, 0.0), (0.0, 0.0, 0.0)),
    "yaw_beyond_the_bottom": ((-178.0, -20.0, 5.0), (0.0, 0.0, 0.0)),
    "yaw_just_nearer_the_top": ((179.9, 0.0, 0.0), (0.0, 0.0, 0.0)),
    "roll_beyond_its_top_yaw_inside": ((30.0, 10.0, 160.0), (0.0, 0.0, 0.0)),
    "roll_beyond_its_bottom_yaw_inside": ((-60.0, 0.0, -165.0), (0.0, 0.0, 0.0)),
    "yaw_and_roll_beyond": ((176.0, 5.0, 160.0), (165.0, 0.0, 145.0)),
    "yaw_at_its_top_exactly_roll_beyond": ((170.0, 0.0, 160.0), (170.0, 0.0, 140.0)),
    "yaw_unwrapped_past_the_top_by_the_seed": ((-175.0, 0.0, 0.0), (169.0, 0.0, 0.0)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_an_unreachable_setpoint_stops_each_joint_at_its_nearest_admissible_angle(geometry, case):
    """Catches a joint outside its range clamped to the wrong end (the far one on the
    circle, or a candidate a turn away left out), a joint inside its range reported at its
    limit (or one a hair inside the range's end), and the other joints left unclamped."""
    target_deg, seed_deg = CASES[case]
    target = Quaternion.from_euler("ZYX", target_deg, degrees=True)
    joints, stopped = reachable_joints(geometry, target, np.radians(seed_deg))
    got = np.degrees(joints)
    # the wanted joint angles: SciPy's ZYX angles, unwrapped to the seed (a joint may turn
    # more than half a turn from zero, never more than half a turn from where it is)
    wanted = Rotation.from_euler("ZYX", target_deg, degrees=True).as_euler("ZYX", degrees=True)
    wanted = np.array(seed_deg) + (wanted - np.array(seed_deg) + 180.0) % 360.0 - 180.0
    for k, (low, high) in enumerate(RANGES_DEG):
        inside = low - 1e-7 <= wanted[k] <= high + 1e-7
        want = wanted[k] if inside else nearest_on_circle(wanted[k], low, high)
        assert got[k] == pytest.approx(want, abs=2e-3), (k, got, wanted)
        assert stopped[k] == (not inside), (k, stopped, wanted)
    assert any(stopped)
