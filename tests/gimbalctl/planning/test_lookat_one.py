"""look_at of one point in floats against its array path and SciPy, and from_matrix_one
against from_matrix: the same numbers to an ulp (bit for bit where numpy's einsum sums in
the order the float path assumes), the camera x axis on the direction and the horizon level by
SciPy, every branch of Shepperd's method, and the array path's handling of everything else
(vertical, stacks, bad values) unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import InputError
from gimbalctl.planning import lookat
from gimbalctl.planning.lookat import look_at
from gimbalctl.rotation import kernels as qk

ULP = 4e-16


def test_one_point_is_the_array_path_and_scipy() -> None:
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(3000):
        target = rng.normal(size=3) * 10 ** rng.uniform(-6, 6)
        origin = rng.normal(size=3) * (0.0 if rng.random() < 0.5 else 10 ** rng.uniform(-3, 3))
        up = (0.0, 0.0, 1.0) if rng.random() < 0.6 else rng.normal(size=3)
        one = lookat._look_at_one(target, origin, up)
        if one is None:  # vertical: the array path's own case
            continue
        checked += 1
        want = look_at(np.array([target]), origin, up).as_xyzw()[0]  # a stack: the array path
        assert np.abs(np.array(one) - want).max() <= ULP
        got = look_at(target, origin, up).as_xyzw()
        assert got.tolist() == one
        rot = Rotation.from_quat(one)
        d = (target - origin) / np.linalg.norm(target - origin)
        u = np.asarray(up) / np.linalg.norm(up)
        assert np.allclose(rot.apply([1.0, 0.0, 0.0]), d, atol=1e-12)
        assert abs(float(rot.apply([0.0, 1.0, 0.0]) @ u)) < 1e-12  # horizon level
        assert float(rot.apply([0.0, 0.0, 1.0]) @ u) >= -1e-12  # z on the up side
    assert checked > 2500


def test_the_array_path_keeps_its_cases() -> None:
    down = look_at((0.0, 0.0, -3.0))  # vertical: yaw 0, pitch +90 deg in ZYX
    assert lookat._look_at_one((0.0, 0.0, -3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)) is None
    want = Rotation.from_euler("ZYX", [0.0, np.pi / 2, 0.0])
    assert (Rotation.from_quat(down.as_xyzw()).inv() * want).magnitude() < 1e-12
    stack = look_at([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert len(stack) == 2
    for bad, why in [
        ((0.0, 0.0, 0.0), "is the origin"),
        ((1.0, float("nan"), 0.0), "not finite"),
        ((1.0, 2.0), "got shape"),
        ("abc", "could not convert"),
        ([1, "x", 2], "could not convert"),
    ]:
        with pytest.raises(InputError, match=why):
            look_at(bad)
    with pytest.raises(InputError, match="overflows"):
        look_at((1e308, 0.0, 0.0), origin=(-1e308, 0.0, 0.0))


@pytest.mark.parametrize("near", ["w", "x", "y", "z", "random"])
def test_from_matrix_one_is_from_matrix(near: str) -> None:
    rng = np.random.default_rng(ord(near[0]))
    if near == "random":
        rots = Rotation.random(2000, random_state=3)
    else:  # close to a half turn about one axis (or to identity): each branch of Shepperd's
        axis = {"w": None, "x": 0, "y": 1, "z": 2}[near]
        base = np.zeros((2000, 3))
        if axis is not None:
            base[:, axis] = np.pi
        rots = Rotation.from_rotvec(base + rng.normal(scale=0.3, size=(2000, 3)))
    mats = rots.as_matrix()
    want = qk.from_matrix(mats)
    for m, w in zip(mats, want, strict=True):
        one = qk.from_matrix_one(tuple(tuple(row) for row in m.tolist()))
        assert np.abs(np.array(one) - w).max() <= ULP
