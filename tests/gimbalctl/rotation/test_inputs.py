"""The input boundary for orientations (gimbalctl.rotation.inputs) against independent truth
(SciPy's Rotation.from_euler / from_quat / from_rotvec): the numbers of every kind of input, its
fast path (plain tuples and lists skip numpy) against its numpy path, and its refusals (wrong
count, NaN, radians beyond one turn, zero quaternions and axes), each message naming where."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import InputError, NonUnitQuaternionWarning, Quaternion
from gimbalctl.rotation.inputs import (
    angular_velocity,
    as_quaternion,
    as_xyzw,
    axis_angle,
    numbers,
    point,
    quaternion,
)
from gimbalctl.rotation.inputs import ypr as from_ypr

N = 120


def same_rotation(got: np.ndarray, want: np.ndarray, atol: float = 1e-12) -> bool:
    """q and -q are the same rotation."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return bool(np.allclose(got, want, atol=atol) or np.allclose(got, -want, atol=atol))


def test_as_quaternion_is_from_euler() -> None:
    rng = np.random.default_rng(5)
    for degrees, span in ((True, 180.0), (False, 6.0)):
        for ypr in rng.uniform(-span, span, (N, 3)):
            got = as_quaternion(tuple(ypr), degrees=degrees).as_xyzw()
            want = Quaternion.from_euler("ZYX", ypr, degrees=degrees).as_xyzw()
            assert got.tolist() == want.tolist()


def test_as_xyzw_is_as_quaternion_for_every_kind_of_input() -> None:
    """The live set_target's path (plain tuples and lists skip numpy) gives as_quaternion's
    numbers and raises its errors with the same messages."""
    rng = np.random.default_rng(6)
    for degrees, span in ((True, 180.0), (False, 6.0)):
        for ypr in rng.uniform(-span, span, (N, 3)):
            want = as_quaternion(ypr, degrees=degrees).as_xyzw().tolist()
            plain = ypr.tolist()
            for given in (plain, tuple(plain), tuple(ypr), ypr, [plain[0], 2, plain[2]]):
                ref = as_quaternion(np.array(given), degrees=degrees).as_xyzw().tolist()
                assert as_xyzw(given, degrees=degrees) == ref
            assert as_xyzw(plain, degrees=degrees) == want
    q = Quaternion.from_euler("ZYX", [10, 20, 30], degrees=True)
    assert as_xyzw(q) == q.as_xyzw().tolist()
    bad = [(math.nan, 0.0, 0.0), [0.0, math.inf, 0], (0, 120, 0), (1.0, 2.0), (True, 1.0, "a")]
    for given in bad:
        with pytest.raises(InputError, match=r"^w: ") as fast:
            as_xyzw(given, where="w")
        with pytest.raises(InputError, match=r"^w: ") as slow:
            as_quaternion(np.array(given, dtype=object), where="w")
        assert str(fast.value).split(", got")[0] == str(slow.value).split(", got")[0]


@pytest.mark.parametrize("degrees", [False, True])
def test_yaw_pitch_roll_is_scipys_intrinsic_zyx(degrees: bool) -> None:
    rng = np.random.default_rng(11)
    span = 180.0 if degrees else math.pi
    for angles in rng.uniform(-span, span, (N, 3)):
        want = Rotation.from_euler("ZYX", angles, degrees=degrees).as_quat()
        assert same_rotation(as_quaternion(tuple(angles), degrees=degrees).as_xyzw(), want)
        assert same_rotation(as_xyzw(list(angles), degrees=degrees), want)
        assert same_rotation(from_ypr(angles, degrees=degrees).as_xyzw(), want)
        assert from_ypr(angles, degrees=degrees).as_xyzw().tolist() == as_xyzw(
            angles, degrees=degrees
        )


def test_the_lectures_worked_example() -> None:
    """Rz(-45°) Ry(60°) Rx(45°), given as (yaw, pitch, roll) in degrees and in radians."""
    want = Rotation.from_euler("ZYX", [-45, 60, 45], degrees=True).as_quat()
    assert same_rotation(as_xyzw((-45, 60, 45), degrees=True), want)
    assert same_rotation(as_xyzw(np.radians([-45, 60, 45])), want)


def test_a_quaternion_is_handed_back_as_is_and_a_stack_is_refused() -> None:
    q = Quaternion.from_euler("ZYX", [0.1, 0.2, 0.3])
    assert as_quaternion(q) is q
    assert as_xyzw(q) == q.as_xyzw().tolist()
    stack = Quaternion.from_euler("ZYX", [[0.1, 0.2, 0.3]] * 2)
    with pytest.raises(InputError, match=r"^set_target: expected one orientation, got 2$"):
        as_xyzw(stack, where="set_target")


def test_radians_up_to_one_turn_pass_and_beyond_are_refused_with_the_hint() -> None:
    turn = 2 * math.pi
    assert same_rotation(as_xyzw((turn, -turn, 0.0)), [0.0, 0.0, 0.0, 1.0])
    message = r"^w: \(yaw, pitch, roll\) = \[0\.0, 120\.0, 0\.0\] rad is beyond one turn"
    for call in (as_quaternion, as_xyzw, from_ypr):
        with pytest.raises(InputError, match=message + r".*pass degrees=True"):
            call((0, 120, 0), where="w")
        with pytest.raises(InputError, match=message):
            call(np.array([0.0, 120.0, 0.0]), where="w")
        call((0, 120, 0), degrees=True, where="w")  # degrees are never refused for their size
    with pytest.raises(InputError, match=r"^w: angle 7\.0 rad is beyond one turn"):
        axis_angle([0, 0, 1], 7.0, where="w")


@pytest.mark.parametrize("order", ["xyzw", "wxyz"])
def test_quaternion_components_are_scipys_from_quat(order: str) -> None:
    rng = np.random.default_rng(12)
    for xyzw in Rotation.random(N, random_state=12).as_quat():
        given = xyzw if order == "xyzw" else np.roll(xyzw, 1)
        scaled = given * rng.uniform(0.9995, 1.0005)  # within the unit-norm warning's 1e-3
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            got = quaternion(scaled.tolist(), order=order, where="q").as_xyzw()
        assert same_rotation(got, Rotation.from_quat(xyzw).as_quat(), atol=1e-15)
        assert abs(np.linalg.norm(got) - 1.0) < 1e-15


def test_a_quaternion_far_from_unit_norm_warns_naming_where_then_is_normalised() -> None:
    with pytest.warns(NonUnitQuaternionWarning, match=r"^f\.toml: waypoint\[0\]\.quat: "):
        got = quaternion([0, 0, 0, 2], where="f.toml: waypoint[0].quat")
    assert got.as_xyzw().tolist() == [0.0, 0.0, 0.0, 1.0]
    with pytest.raises(InputError, match=r"^--quat: zero quaternion"):
        quaternion([0, 0, 0, 0], where="--quat")


def test_axis_angle_is_scipys_rotation_vector() -> None:
    rng = np.random.default_rng(13)
    for axis, angle in zip(rng.standard_normal((N, 3)), rng.uniform(-360, 360, N), strict=True):
        want = Rotation.from_rotvec(axis / np.linalg.norm(axis) * math.radians(angle)).as_quat()
        assert same_rotation(axis_angle(axis, angle, degrees=True).as_xyzw(), want)
        rad = math.radians(angle) / 2  # within one turn
        want = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rad).as_quat()
        assert same_rotation(axis_angle(tuple(axis), rad).as_xyzw(), want)
    with pytest.raises(InputError, match=r"^--axis-angle: the axis \[0\.0, 0\.0, 0\.0\] has zero"):
        axis_angle([0, 0, 0], 30, degrees=True, where="--axis-angle")


def test_angular_velocity_in_rad_s_and_deg_s() -> None:
    assert angular_velocity([0.1, -0.2, 0.3]).tolist() == [0.1, -0.2, 0.3]
    assert angular_velocity((90, 0, -180), degrees=True).tolist() == pytest.approx(
        [math.pi / 2, 0.0, -math.pi]
    )
    assert angular_velocity((400, 0, 0), degrees=True)[0] == pytest.approx(math.radians(400))
    with pytest.raises(InputError, match=r"^set_rate: \[0\.0, 0\.0, 30\.0\] rad/s is beyond"):
        angular_velocity((0, 0, 30), where="set_rate")
    with pytest.raises(InputError, match=r"^r: numbers must be finite, got \[nan, 0\.0, 0\.0\]$"):
        angular_velocity((math.nan, 0, 0), where="r")
    with pytest.raises(InputError, match=r"^r: expected \(wx, wy, wz\) in rad/s, got 2 numbers"):
        angular_velocity((1, 2), where="r")


def test_a_point_is_three_finite_numbers() -> None:
    assert point((1, 2, 3)).tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(InputError, match=r"^p: expected a point \(x, y, z\), got 4 numbers"):
        point([1, 2, 3, 4], where="p")
    with pytest.raises(InputError, match=r"^p: numbers must be finite, got \[1\.0, inf, 3\.0\]"):
        point([1, math.inf, 3], where="p")


@pytest.mark.parametrize(
    ("given", "words"),
    [
        ([1.0, 2.0], r"^w: expected 3 numbers, got 2 numbers: \[1\.0, 2\.0\]$"),
        ([1.0], r"^w: expected 3 numbers, got 1 number: \[1\.0\]$"),
        ([[1.0, 2.0, 3.0]], r"^w: expected 3 numbers, got \[\[1\.0, 2\.0, 3\.0\]\]$"),
        ("abc", r"^w: expected 3 numbers, got 'abc'$"),
        ([1.0, math.nan, 3.0], r"^w: numbers must be finite, got \[1\.0, nan, 3\.0\]$"),
    ],
)
def test_numbers_one_wording_for_every_front_end(given: object, words: str) -> None:
    with pytest.raises(InputError, match=words):
        numbers(given, 3, where="w")  # type: ignore[arg-type]


def test_an_integer_beyond_the_float_range_is_refused_not_crashed() -> None:
    """TOML integers have no size limit; one beyond the float range raised OverflowError."""
    with pytest.raises(InputError, match=r"^w: expected 3 numbers, got a number beyond the float"):
        numbers([10**400, 0, 0], 3, where="w")
    for call in (as_quaternion, as_xyzw, from_ypr):  # the fast path of 3 plain numbers too
        with pytest.raises(InputError, match=r"^w: expected .*, got a number beyond the float"):
            call([10**400, 0, 0], degrees=True, where="w")
