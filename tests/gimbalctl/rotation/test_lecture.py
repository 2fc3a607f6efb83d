"""The source lecture's worked example and formulas, entry by entry."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalctl import Quaternion
from gimbalctl.rotation.quaternion import wrap_trusted

S2, S3 = np.sqrt(2.0), np.sqrt(3.0)
# The product printed in the lecture (quaternions-lecture.txt, "Euler Transforms").
LECTURE_RZ = np.array([[S2 / 2, S2 / 2, 0], [-S2 / 2, S2 / 2, 0], [0, 0, 1]])
LECTURE_RY = np.array([[1 / 2, 0, S3 / 2], [0, 1, 0], [-S3 / 2, 0, 1 / 2]])
LECTURE_RX = np.array([[1, 0, 0], [0, S2 / 2, -S2 / 2], [0, S2 / 2, S2 / 2]])
LECTURE_PRODUCT = np.array(
    [
        [S2 / 4, (2 + S3) / 4, (-2 + S3) / 4],
        [-S2 / 4, (2 - S3) / 4, (-2 - S3) / 4],
        [-S3 / 2, S2 / 4, S2 / 4],
    ]
)


@pytest.mark.parametrize(("i", "j"), [(i, j) for i in range(3) for j in range(3)])
def test_worked_example_entry(i: int, j: int) -> None:
    m = Quaternion.from_euler("ZYX", [-45.0, 60.0, 45.0], degrees=True).as_matrix()
    assert m[i, j] == pytest.approx(LECTURE_PRODUCT[i, j], abs=1e-15)


def test_worked_example_factors() -> None:
    for axis, angle, ref in (
        ("z", -45.0, LECTURE_RZ),
        ("y", 60.0, LECTURE_RY),
        ("x", 45.0, LECTURE_RX),
    ):
        axis_vec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
        m = Quaternion.from_axis_angle(axis_vec, angle, degrees=True).as_matrix()
        np.testing.assert_allclose(m, ref, atol=1e-15)
    # the lecture's product of the printed factors is the printed result
    np.testing.assert_allclose(LECTURE_RZ @ LECTURE_RY @ LECTURE_RX, LECTURE_PRODUCT, atol=1e-15)


def test_worked_example_as_quaternion_product() -> None:
    rz = Quaternion.from_axis_angle([0, 0, 1], np.deg2rad(-45.0))
    ry = Quaternion.from_axis_angle([0, 1, 0], np.deg2rad(60.0))
    rx = Quaternion.from_axis_angle([1, 0, 0], np.deg2rad(45.0))
    np.testing.assert_allclose((rz * ry * rx).as_matrix(), LECTURE_PRODUCT, atol=1e-15)


def test_worked_example_back_to_angles() -> None:
    q = Quaternion.from_matrix(LECTURE_PRODUCT)
    np.testing.assert_allclose(q.as_euler("ZYX", degrees=True), [-45.0, 60.0, 45.0], atol=1e-12)


def test_basis_products_match_lecture_table() -> None:
    i, j, k = (Quaternion(x=1.0), Quaternion(y=1.0), Quaternion(z=1.0))
    one = Quaternion(w=1.0)
    minus_one = wrap_trusted(np.array([0.0, 0.0, 0.0, -1.0]))
    for a, b, c in ((i, j, k), (j, k, i), (k, i, j)):
        np.testing.assert_array_equal((a * b).as_xyzw(), c.as_xyzw())
        np.testing.assert_array_equal((b * a).as_xyzw(), (-c).as_xyzw())
    for a in (i, j, k):
        np.testing.assert_array_equal((a * a).as_xyzw(), minus_one.as_xyzw())
    np.testing.assert_array_equal((i * j * k).as_xyzw(), minus_one.as_xyzw())
    np.testing.assert_array_equal((one * i).as_xyzw(), i.as_xyzw())


def test_lecture_axis_angle_form_and_two_pi() -> None:
    """q = (sin(θ/2)·u, cos(θ/2)); rotation by 2π + θ is −q (the lecture's s = −q)."""
    u = np.array([1.0, 2.0, 2.0]) / 3.0
    theta = 0.7
    q = Quaternion.from_axis_angle(u, theta)
    np.testing.assert_allclose(
        q.as_xyzw(), [*(np.sin(theta / 2) * u), np.cos(theta / 2)], atol=1e-16
    )
    s = Quaternion.from_axis_angle(u, 2 * np.pi + theta)
    np.testing.assert_allclose(s.as_xyzw(), -q.as_xyzw(), atol=1e-15)
    np.testing.assert_allclose(s.as_matrix(), q.as_matrix(), atol=1e-15)


def test_lecture_matrix_formula() -> None:
    x, y, z, w = 0.1, -0.5, 0.3, np.sqrt(1 - 0.35)
    ref = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    np.testing.assert_allclose(Quaternion(x=x, y=y, z=z, w=w).as_matrix(), ref, atol=1e-15)
