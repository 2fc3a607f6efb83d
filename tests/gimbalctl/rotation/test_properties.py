"""Property-based tests (hypothesis) with SciPy as the oracle."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from gimbalctl import Quaternion, slerp
from gimbalctl.rotation import kernels as qk

BASE = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] and p[1] != p[2]]
SEQS = BASE + [s.upper() for s in BASE]

component = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
unit_quat = (
    st.tuples(component, component, component, component)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: q / np.linalg.norm(q))
)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
fast = settings(max_examples=150, deadline=None)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Independent sign-blind rotation angle via SciPy."""
    return float((Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude().max())


@fast
@given(unit_quat, st.sampled_from(SEQS))
def test_as_euler_rebuilds_rotation(q: np.ndarray, seq: str) -> None:
    angles, _ = Quaternion.from_xyzw(q).as_euler(seq, return_degenerate=True)
    assert _angle(Rotation.from_euler(seq, angles).as_quat(), q) < 1e-14


@fast
@given(
    angle,
    st.floats(-9.0, -3.0),
    st.sampled_from([-1.0, 1.0]),
    st.sampled_from([0, 1]),
    angle,
    st.sampled_from(SEQS),
)
def test_as_euler_rebuilds_near_lock(
    a0: float, log_delta: float, sign: float, which: int, a2: float, seq: str
) -> None:
    proper = seq[0].lower() == seq[2].lower()
    lock = (0.0, np.pi)[which] if proper else (np.pi / 2, -np.pi / 2)[which]
    mid = lock + sign * 10.0**log_delta
    q = Rotation.from_euler(seq, [a0, mid, a2]).as_quat()
    angles, degenerate = Quaternion.from_xyzw(q).as_euler(seq, return_degenerate=True)
    assert _angle(Rotation.from_euler(seq, angles).as_quat(), q) < 1e-14
    assert (
        degenerate == (10.0**log_delta <= 1e-7 * (1 - 1e-6)) or abs(10.0**log_delta - 1e-7) < 1e-9
    )


@fast
@given(angle, st.floats(-np.pi / 2, np.pi / 2), angle, st.sampled_from(SEQS))
def test_from_euler_matches_scipy(a0: float, a1: float, a2: float, seq: str) -> None:
    ours = Quaternion.from_euler(seq, [a0, a1, a2]).as_xyzw()
    assert _angle(ours, Rotation.from_euler(seq, [a0, a1, a2]).as_quat()) < 2e-15


@fast
@given(unit_quat, st.sampled_from(SEQS))
def test_as_euler_agrees_with_scipy_away_from_lock(q: np.ndarray, seq: str) -> None:
    ours, degenerate = Quaternion.from_xyzw(q).as_euler(seq, return_degenerate=True)
    assume(not degenerate)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = Rotation.from_quat(q).as_euler(seq)
    mid = ours[1]
    far = (
        min(abs(mid), abs(mid - np.pi))
        if seq[0].lower() == seq[2].lower()
        else abs(abs(mid) - np.pi / 2)
    )
    assume(far > 1e-6)  # the split is ill-conditioned close to the lock
    diff = np.abs((ours - ref + np.pi) % (2 * np.pi) - np.pi)
    assert diff.max() < 1e-9


@fast
@given(unit_quat, unit_quat, st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
def test_slerp_matches_scipy(q0: np.ndarray, q1: np.ndarray, ts: list[float]) -> None:
    # q0 · q1 = 0: the rotations are 180° apart and both ways round are shortest arcs (SciPy
    # and we may take either; hypothesis found (0, 0, 1, 0) -> (0, 0, 0, 1))
    assume(abs(float(np.dot(q0, q1))) > 1e-9)
    t = np.array(ts)
    ref = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))(t).as_quat()
    ours = slerp(q0, q1, t).as_xyzw()
    assert _angle(ours, ref) < 1e-14
    np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, atol=1e-15)


@fast
@given(unit_quat, unit_quat, st.floats(0.0, 1.0))
def test_slerp_angles_split_in_proportion(q0: np.ndarray, q1: np.ndarray, t: float) -> None:
    mid = slerp(q0, q1, t).as_xyzw()
    total = qk.angle_between(q0, q1)
    assert abs(qk.angle_between(q0, mid) - t * total) < 1e-14
    assert abs(qk.angle_between(mid, q1) - (1 - t) * total) < 1e-14


@fast
@given(unit_quat)
def test_matrix_round_trip(q: np.ndarray) -> None:
    back = Quaternion.from_matrix(Quaternion.from_xyzw(q).as_matrix())
    assert back.angle_to(Quaternion.from_xyzw(q)) < 3e-15


@fast
@given(unit_quat, unit_quat, unit_quat)
def test_product_associative_and_matches_scipy(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> None:
    a = (Quaternion.from_xyzw(p) * Quaternion.from_xyzw(q)) * Quaternion.from_xyzw(r)
    b = Quaternion.from_xyzw(p) * (Quaternion.from_xyzw(q) * Quaternion.from_xyzw(r))
    np.testing.assert_allclose(a.as_xyzw(), b.as_xyzw(), atol=1e-15)
    ref = (Rotation.from_quat(p) * Rotation.from_quat(q) * Rotation.from_quat(r)).as_quat()
    assert _angle(a.as_xyzw(), ref) < 3e-15


@fast
@given(unit_quat, unit_quat, st.tuples(component, component, component))
def test_rotation_composes(p: np.ndarray, q: np.ndarray, v: tuple[float, float, float]) -> None:
    P, Q = Quaternion.from_xyzw(p), Quaternion.from_xyzw(q)
    vec = np.array(v)
    np.testing.assert_allclose((P * Q).rotate(vec), P.rotate(Q.rotate(vec)), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(P.rotate(vec)), np.linalg.norm(vec), atol=1e-15)


@fast
@given(unit_quat)
def test_rotvec_round_trip(q: np.ndarray) -> None:
    quat = Quaternion.from_xyzw(q)
    rv = quat.as_rotvec()
    ref = Rotation.from_quat(q).as_rotvec()
    half_turn = abs(np.linalg.norm(rv) - np.pi) < 1e-12  # ±π·axis are the same rotation
    assert np.allclose(rv, ref, rtol=0, atol=3e-15) or (
        half_turn and np.allclose(rv, -ref, rtol=0, atol=3e-15)
    )
    assert np.linalg.norm(rv) <= np.pi + 2 * np.spacing(np.pi)
    assert Quaternion.from_rotvec(rv).angle_to(quat) < 3e-15
