"""look_at: camera x axis toward the target, horizon level, the vertical case, errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import InputError, look_at

from .conftest import angle_between, ypr


@pytest.mark.parametrize(
    ("target", "expect"),
    [
        ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.0, 2.0, 0.0), (90.0, 0.0, 0.0)),
        ((1.0, 0.0, -1.0), (0.0, 45.0, 0.0)),  # positive pitch tilts the camera down
        ((-1.0, -1.0, 0.0), (-135.0, 0.0, 0.0)),
        ((0.0, 0.0, -3.0), (0.0, 90.0, 0.0)),  # straight down: yaw 0 by convention
    ],
)
def test_known_targets(target: tuple, expect: tuple) -> None:
    q = look_at(target).as_xyzw()
    assert float(angle_between(q, ypr(*expect).as_xyzw())) < 1e-12


def test_random_targets_point_x_and_keep_the_horizon_level() -> None:
    rng = np.random.default_rng(5)
    targets = rng.normal(size=(300, 3)) * 10.0
    origin = np.array([0.5, -1.0, 2.0])
    q = look_at(targets, origin=origin).as_xyzw()
    m = Rotation.from_quat(q).as_matrix()
    d = (targets - origin) / np.linalg.norm(targets - origin, axis=1)[:, None]
    assert np.allclose(m[:, :, 0], d, atol=1e-12)  # camera x toward the target
    assert np.allclose(m[:, 2, 1], 0.0, atol=1e-12)  # camera y horizontal
    assert np.all(m[:, 2, 2] > 0.0)  # camera z on the up side
    # with the default ZYX chain that is roll 0
    roll = Rotation.from_quat(q).as_euler("ZYX")[:, 2]
    assert np.allclose(roll, 0.0, atol=1e-9)


def test_vertical_target_is_continuous_from_the_x_side() -> None:
    near = look_at((1e-6, 0.0, -1.0)).as_xyzw()
    at = look_at((0.0, 0.0, -1.0)).as_xyzw()
    assert float(angle_between(near, at)) < 1e-5


def test_bad_targets() -> None:
    with pytest.raises(InputError, match="origin"):
        look_at((1.0, 2.0, 3.0), origin=(1.0, 2.0, 3.0))
    with pytest.raises(InputError, match=r"look_at target: .* is not finite"):
        look_at((1.0, np.nan, 0.0))
    with pytest.raises(InputError, match="zero length"):
        look_at((1.0, 0.0, 0.0), up=(0.0, 0.0, 0.0))
    with pytest.raises(InputError, match=r"look_at target: expected a point .* got shape \(2,\)"):
        look_at((1.0, 0.0))
