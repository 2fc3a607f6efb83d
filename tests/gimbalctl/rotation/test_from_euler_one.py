"""Quaternion.from_euler of one set of angles (the float path) against the same angles in a
stack (the array kernel) and SciPy: the same numbers bit for bit, every sequence, rad and deg,
including the right angles where the Euler kernels are most delicate."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import Quaternion

SEQUENCES = [a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c]
SEQUENCES = SEQUENCES + [s.upper() for s in SEQUENCES]


@pytest.mark.parametrize("seq", SEQUENCES)
@pytest.mark.parametrize("degrees", [False, True])
def test_one_is_the_stack_row_and_scipy(seq: str, degrees: bool) -> None:
    rng = np.random.default_rng(sum(map(ord, seq)) + degrees)
    span = 400.0 if degrees else 7.0
    ang = rng.uniform(-span, span, (200, 3))
    ang[:12] = rng.choice([0.0, 90.0, -90.0, 180.0] if degrees else [0.0, np.pi / 2], (12, 3))
    stack = Quaternion.from_euler(seq, ang, degrees=degrees).as_xyzw()
    scipy = Rotation.from_euler(seq, ang, degrees=degrees)
    for row, want, ref in zip(ang, stack, scipy, strict=True):
        got = Quaternion.from_euler(seq, row, degrees=degrees).as_xyzw()
        assert got.tobytes() == want.tobytes()
        assert (Rotation.from_quat(got).inv() * ref).magnitude() < 1e-12
