"""The Jacobian's row-wise cross product against numpy.cross (the same numbers, bit for bit,
on random vectors over 20 orders of magnitude and on strided columns of an axes stack)."""

from __future__ import annotations

import numpy as np

from gimbalctl.planning.jacobian import _cross, axes

from .conftest import free_geometry


def test_cross_is_numpy_cross() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        scale = 10 ** rng.uniform(-10, 10, (300, 1))
        u, v = rng.normal(size=(300, 3)) * scale, rng.normal(size=(300, 3)) * scale[::-1]
        assert _cross(u, v).tobytes() == np.cross(u, v).tobytes()
    a = axes(free_geometry("ZYX"), rng.uniform(-4, 4, (400, 3)))
    assert _cross(a[:, :, 0], a[:, :, 2]).tobytes() == np.cross(a[:, :, 0], a[:, :, 2]).tobytes()


def test_regular_rows_are_those_of_lu_det() -> None:
    """path_first's triple-product det against numpy's LU det, near and at gimbal lock: the
    same regular rows (|det| > 1e-13) wherever the two are not within rounding of the
    threshold, and such rows are well inside the near-lock band that is differenced."""
    from gimbalctl.planning.jacobian import lock_distance, path_first

    rng = np.random.default_rng(9)
    for seq in ("ZYX", "ZXZ", "xyz"):
        g = free_geometry(seq)
        joints = rng.uniform(-4, 4, (3000, 3))
        lock = np.pi / 2 if seq[0].lower() != seq[2].lower() else 0.0
        joints[:2000, 1] = lock + rng.choice([-1, 1], 2000) * 10 ** rng.uniform(-16, -10, 2000)
        a, _dq, regular = path_first(g, joints, np.array([0.3, -0.2, 0.9]))
        lu = np.abs(np.linalg.det(a))
        clear = np.abs(lu - 1e-13) > 1e-15
        assert np.array_equal(regular[clear], (lu > 1e-13)[clear])
        assert regular.any() and not regular.all()
        assert np.all(lock_distance(g, joints)[~clear] < 1e-6)
