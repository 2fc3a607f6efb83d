"""``Quaternion.apply`` against SciPy's ``Rotation.apply``: the same vectors and the same shapes
for every combination SciPy accepts (one or N rotations, one or M vectors, inverse)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import Quaternion
from gimbalctl.errors import InputError

RNG = np.random.default_rng(25)
QUATS = RNG.normal(size=(5, 4))
VECTORS = RNG.normal(size=(5, 3))


@pytest.mark.parametrize("inverse", [False, True])
@pytest.mark.parametrize(
    ("quats", "vectors"),
    [
        (QUATS[0], VECTORS[0]),  # one by one: (3,)
        (QUATS[0], VECTORS),  # one rotation, M vectors: (M, 3)
        (QUATS, VECTORS[0]),  # N rotations, one vector: (N, 3)
        (QUATS, VECTORS),  # pairwise: (N, 3)
        (QUATS[0], VECTORS[:1]),  # one rotation, a (1, 3) stack stays (1, 3)
        (QUATS[:1], VECTORS[0]),  # a stack of one rotation: (1, 3)
    ],
)
def test_apply_matches_scipy(quats, vectors, inverse):
    expected = Rotation.from_quat(quats).apply(vectors, inverse=inverse)
    got = Quaternion.from_xyzw(quats).apply(vectors, inverse=inverse)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_apply_refuses_mismatched_counts_like_scipy():
    with pytest.raises(ValueError, match="vectors"):
        Rotation.from_quat(QUATS).apply(VECTORS[:3])
    with pytest.raises(InputError, match="5 quaternions but 3 vectors"):
        Quaternion.from_xyzw(QUATS).apply(VECTORS[:3])
