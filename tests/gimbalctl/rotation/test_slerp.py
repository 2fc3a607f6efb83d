"""slerp and slerp_chain: endpoints, constant angular speed, shortest arc, SciPy agreement."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from gimbalctl import InputError, Quaternion, slerp, slerp_chain
from gimbalctl.rotation import kernels as qk


def test_endpoints_and_unit_norm(rng, random_unit, rot_angle) -> None:
    for _ in range(20):
        q0, q1 = random_unit(rng, 2)
        out = slerp(Quaternion.from_xyzw(q0), Quaternion.from_xyzw(q1), [0.0, 0.5, 1.0])
        arr = out.as_xyzw()
        np.testing.assert_allclose(arr[0], q0, atol=1e-15)
        assert rot_angle(arr[2], q1) < 1e-15
        np.testing.assert_allclose(np.linalg.norm(arr, axis=1), 1.0, atol=1e-15)


def test_scalar_t_gives_single() -> None:
    q = slerp(Quaternion.identity(), Quaternion(z=1.0), 0.5)
    assert q.single
    np.testing.assert_allclose(q.as_rotvec(), [0, 0, np.pi / 2], atol=1e-15)


def test_constant_angular_speed(rng, random_unit, rot_angle) -> None:
    q0, q1 = random_unit(rng, 2)
    total = rot_angle(q0, q1)
    t = np.linspace(0.0, 1.0, 1001)
    out = slerp(q0, q1, t).as_xyzw()
    np.testing.assert_allclose(
        rot_angle(np.broadcast_to(q0, out.shape), out), total * t, atol=2e-15
    )
    steps = rot_angle(out[:-1], out[1:])
    np.testing.assert_allclose(steps, total / 1000, rtol=1e-9)


def test_shortest_arc_with_negated_end(rng, random_unit, rot_angle) -> None:
    q0, q1 = random_unit(rng, 2)
    t = np.linspace(0.0, 1.0, 101)
    a = slerp(q0, q1, t).as_xyzw()
    b = slerp(q0, -q1, t).as_xyzw()
    assert rot_angle(a, b).max() < 1e-15
    total = rot_angle(q0, q1)
    assert total <= np.pi
    # never further from q0 than the final rotation: no long way round
    assert rot_angle(np.broadcast_to(q0, a.shape), a).max() <= total + 1e-15


def test_agrees_with_scipy(rng, random_unit, rot_angle) -> None:
    q = random_unit(rng, 40)
    t = rng.uniform(0.0, 1.0, 300)
    for q0, q1 in zip(q[::2], q[1::2], strict=True):
        ref = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))(t).as_quat()
        assert rot_angle(slerp(q0, q1, t).as_xyzw(), ref).max() < 2e-15


def test_tiny_and_zero_arcs_use_nlerp(rot_angle) -> None:
    q0 = Quaternion.from_euler("ZYX", [0.1, 0.2, 0.3])
    for delta in (0.0, 1e-12, 1e-8, 1.9e-6):
        q1 = q0 * Quaternion.from_rotvec([delta, 0.0, 0.0])
        t = np.linspace(0.0, 1.0, 11)
        out = slerp(q0, q1, t).as_xyzw()
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-15)
        np.testing.assert_allclose(
            rot_angle(np.broadcast_to(q0.as_xyzw(), out.shape), out), delta * t, atol=1e-15
        )


def test_pairwise_stacks(rng, random_unit, rot_angle) -> None:
    a, b = random_unit(rng, 50), random_unit(rng, 50)
    t = rng.uniform(0, 1, 50)
    out = slerp(Quaternion.from_xyzw(a), Quaternion.from_xyzw(b), t).as_xyzw()
    for i in range(50):
        assert rot_angle(out[i], slerp(a[i], b[i], t[i]).as_xyzw()) < 1e-15
    half = slerp(Quaternion.from_xyzw(a), Quaternion.from_xyzw(b), 0.5).as_xyzw()
    assert half.shape == (50, 4)
    with pytest.raises(InputError, match="lengths"):
        slerp(Quaternion.from_xyzw(a), Quaternion.from_xyzw(b), t[:10])


def test_extrapolation_stays_on_great_circle(rng, random_unit, rot_angle) -> None:
    q0 = Quaternion.from_xyzw(random_unit(rng, 1)[0])
    q1 = q0 * Quaternion.from_rotvec([0.3, -0.4, 1.2])  # 1.3 rad apart
    out = slerp(q0, q1, [-0.5, 1.5])
    np.testing.assert_allclose(out.angle_to(q0), [0.65, 1.95], atol=1e-14)
    np.testing.assert_allclose(out.angle_to(q1), [1.95, 0.65], atol=1e-14)


def test_bad_t_raises() -> None:
    q = Quaternion.identity()
    with pytest.raises(InputError, match="not finite"):
        slerp(q, q, [0.0, np.nan])
    with pytest.raises(InputError, match="shape"):
        slerp(q, q, np.zeros((2, 2)))


# --- chain -----------------------------------------------------------------------------------


def test_chain_matches_scipy_with_flipped_signs(rng, random_unit, rot_angle) -> None:
    wp = random_unit(rng, 10)
    wp[1::2] *= -1.0  # an upstream source that ignores the sign
    times = np.cumsum(rng.uniform(0.5, 2.0, 10))
    t = np.linspace(times[0], times[-1], 5000)
    ref = Slerp(times, Rotation.from_quat(wp))(t).as_quat()
    ours = slerp_chain(Quaternion.from_xyzw(wp), t, times).as_xyzw()
    assert rot_angle(ours, ref).max() < 3e-15
    # unsorted t goes through the gather path and must agree
    perm = rng.permutation(t.size)
    shuffled = slerp_chain(wp, t[perm], times).as_xyzw()
    np.testing.assert_allclose(shuffled, ours[perm], atol=1e-15)
    # continuous in sign: neighbours never jump to −q
    assert np.all(np.einsum("ij,ij->i", ours[:-1], ours[1:]) > 0.0)


def test_chain_knots_and_default_times(rng, random_unit, rot_angle) -> None:
    wp = random_unit(rng, 4)
    out = slerp_chain(wp, [0.0, 1.0, 2.0, 3.0]).as_xyzw()
    assert rot_angle(out, wp).max() < 1e-15
    single = slerp_chain(wp, 1.5)
    assert single.single
    assert rot_angle(single.as_xyzw(), slerp(wp[1], wp[2], 0.5).as_xyzw()) < 1e-15


@pytest.mark.parametrize(("n", "shuffle"), [(7, True), (500, True), (500, False)])
def test_chain_with_repeated_and_tiny_segments(
    n: int, shuffle: bool, rng, random_unit, rot_angle
) -> None:
    """Unsorted t takes the per-sample gather path, long sorted t the slice path."""
    q = random_unit(rng, 1)[0]
    near = (Quaternion.from_xyzw(q) * Quaternion.from_rotvec([0.0, 0.0, 1e-9])).as_xyzw()
    far = (Quaternion.from_xyzw(q) * Quaternion.from_rotvec([0.0, 0.5, 0.0])).as_xyzw()
    wp = np.array([q, -q, near, far])
    t = np.linspace(0, 3, n)
    if shuffle:
        t = rng.permutation(t)
    out = slerp_chain(wp, t).as_xyzw()
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-15)
    qs = np.broadcast_to(q, out.shape)
    expected = np.where(t <= 1, 0.0, np.where(t <= 2, (t - 1) * 1e-9, 1e-9 + (t - 2) * 0.5))
    # angle from q: 0 on the repeated segment, then growing linearly
    np.testing.assert_allclose(rot_angle(qs, out)[t <= 2], expected[t <= 2], atol=1e-15)
    last = out[t > 2]
    ref = slerp(near, far, t[t > 2] - 2).as_xyzw()
    assert rot_angle(last, ref).max() < 1e-15


def test_chain_bad_input() -> None:
    wp = Quaternion.identity(3)
    with pytest.raises(InputError, match="outside the knots"):
        slerp_chain(wp, [0.5, 2.5])
    with pytest.raises(InputError, match="strictly increasing"):
        slerp_chain(wp, [0.5], times=[0.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"expected \(3,\)"):
        slerp_chain(wp, [0.5], times=[0.0, 1.0])
    with pytest.raises(InputError, match="at least 2"):
        slerp_chain(Quaternion.identity(), [0.0])
    with pytest.raises(InputError, match="at least 2"):
        slerp_chain(Quaternion.identity(1), [0.0])


def test_kernel_unflip(rng, random_unit) -> None:
    wp = random_unit(rng, 8)
    wp[[1, 2, 5]] *= -1
    u = qk.unflip(wp)
    assert np.all(np.einsum("ij,ij->i", u[:-1], u[1:]) >= 0)
    np.testing.assert_array_equal(np.abs(u), np.abs(wp))


def test_kernels_match_public_functions(rng, random_unit) -> None:
    from gimbalctl.rotation.euler import CHUNK

    wp = random_unit(rng, 5)
    times = np.array([0.0, 0.5, 2.0, 2.5, 4.0])
    t = np.sort(rng.uniform(0.0, 4.0, 300))
    np.testing.assert_array_equal(
        qk.slerp_chain(wp, t, times), slerp_chain(wp, t, times=times).as_xyzw()
    )
    # pairwise kernel across a block boundary equals the one-pair kernel row by row
    n = CHUNK + 5
    a, b, u = random_unit(rng, n), random_unit(rng, n), rng.uniform(0, 1, n)
    out = qk.slerp(a, b, u)
    for i in (0, CHUNK - 1, CHUNK, n - 1):
        np.testing.assert_allclose(out[i], qk.slerp(a[i], b[i], u[i]), atol=1e-15)
