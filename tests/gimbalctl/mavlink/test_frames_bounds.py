"""A MAVLink quaternion that is no attitude is refused with its norm named, however large its
components (issue 26: found by mutation testing). Truth: a unit quaternion has norm 1; the
field's components are 32-bit floats on the wire, so anything from 1e-45 to 3.4e38 and inf
can arrive.
"""

from __future__ import annotations

import math
import re

import pytest

from gimbalctl.errors import InputError
from gimbalctl.mavlink.frames import from_mavlink_q


@pytest.mark.parametrize(
    "wxyz",
    [
        (1e200, 0.0, 0.0, 0.0),
        (3.4e38, 3.4e38, 0.0, 0.0),
        (1e150, 0.0, 0.0, 0.0),
        (math.inf, 0.0, 0.0, 0.0),
        (0.0, -math.inf, 0.0, 0.0),
        (2.0, 0.0, 0.0, 0.0),
        (0.5, 0.0, 0.0, 0.0),
    ],
)
def test_a_quaternion_far_from_unit_norm_is_refused(wxyz):
    """Catches a huge or infinite quaternion treated as unit (normalised into an attitude
    the sender never meant) instead of refused; the norm named is the true one (inf when its
    squares overflow, never a made-up 0)."""
    true_norm = math.sqrt(math.fsum(c * c for c in wxyz))
    with pytest.raises(InputError, match=re.escape(f"norm {true_norm:.6g} is not 1")):
        from_mavlink_q(wxyz)


def test_a_nan_quaternion_is_refused_naming_a_nan_norm():
    with pytest.raises(InputError, match="norm nan is not 1"):
        from_mavlink_q((math.nan, 0.0, 0.0, 1.0))


@pytest.mark.parametrize("scale", [0.91, 1.0, 1.09])
def test_a_quaternion_within_the_tolerance_is_taken_and_normalised(scale):
    q = from_mavlink_q((0.6 * scale, 0.8 * scale, 0.0, 0.0))
    x, y, z, w = q.as_xyzw()
    assert math.hypot(x, y, z, w) == pytest.approx(1.0)
    assert (w, x) == pytest.approx((0.6, 0.8))


@pytest.mark.parametrize("scale", [0.91, 1.09])
def test_every_component_of_a_near_unit_quaternion_is_normalised_into_rep_103(scale):
    """FRD/NED (w, x, y, z) scaled off unit: each component divided by the norm, y and z with
    their signs changed (FRD -> FLU), against SciPy's normalisation of the same rotation."""
    from scipy.spatial.transform import Rotation

    unit = (0.5, 0.3, -0.6, math.sqrt(0.3))  # norm 1
    w, x, y, z = (c * scale for c in unit)
    got = from_mavlink_q((w, x, y, z)).as_xyzw()
    want = Rotation.from_quat([x, -y, -z, w]).as_quat(canonical=False)
    assert got == pytest.approx(want, abs=1e-15)


def test_rates_in_and_out_turn_frd_into_flu_by_half_a_turn_about_x():
    """FRD and FLU share x and differ by half a turn about it (SciPy's rotation of 180 deg
    about x); every component is checked both ways."""
    from scipy.spatial.transform import Rotation

    from gimbalctl.mavlink.frames import rate_from_mavlink, rate_to_mavlink

    half_turn = Rotation.from_euler("x", 180, degrees=True)
    for v in ([0.1, 0.2, 0.3], [-0.7, 0.05, -1.3]):
        want = half_turn.apply(v)
        assert rate_from_mavlink(v) == pytest.approx(want, abs=1e-15)
        assert rate_to_mavlink(want) == pytest.approx(tuple(v), abs=1e-15)
