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
