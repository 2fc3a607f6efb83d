"""The Quaternion type: construction by name, component orders, stacks, bad input."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

from gimbalctl import InputError, NonUnitQuaternionWarning, Quaternion
from gimbalctl.rotation.quaternion import wrap_trusted


def test_named_components_and_orders() -> None:
    q = Quaternion(x=0.0, y=0.0, z=np.sin(0.25), w=np.cos(0.25))
    np.testing.assert_array_equal(q.as_xyzw(), [0.0, 0.0, np.sin(0.25), np.cos(0.25)])
    np.testing.assert_array_equal(q.as_wxyz(), [np.cos(0.25), 0.0, 0.0, np.sin(0.25)])
    p = Quaternion.from_wxyz([np.cos(0.25), 0.0, 0.0, np.sin(0.25)])
    np.testing.assert_array_equal(p.as_xyzw(), q.as_xyzw())
    assert Quaternion.from_xyzw(q.as_xyzw()).isclose(q, atol=0.0)


def test_components_as_arrays_make_a_stack() -> None:
    z = np.sin([0.1, 0.2, 0.3])
    w = np.cos([0.1, 0.2, 0.3])
    q = Quaternion(z=z, w=w)
    assert len(q) == 3 and not q.single
    np.testing.assert_allclose(q.as_rotvec()[:, 2], [0.2, 0.4, 0.6], atol=1e-15)


def test_constructors_normalise_and_opt_out() -> None:
    q = Quaternion.from_xyzw([0.0, 0.0, 0.0, 2.0])
    np.testing.assert_array_equal(q.as_xyzw(), [0.0, 0.0, 0.0, 1.0])
    raw = Quaternion.from_xyzw([0.0, 0.0, 0.0, 2.0], normalize=False)
    assert raw.norm() == 2.0
    assert raw.normalized().norm() == 1.0
    # rotation methods of a non-unit quaternion use q/|q|
    np.testing.assert_allclose(raw.as_matrix(), np.eye(3), atol=0)
    np.testing.assert_allclose(raw.inverse().as_xyzw(), [0, 0, 0, 0.5])


def test_identity() -> None:
    np.testing.assert_array_equal(Quaternion.identity().as_xyzw(), [0, 0, 0, 1])
    stack = Quaternion.identity(5)
    assert len(stack) == 5
    np.testing.assert_array_equal(stack.as_matrix(), np.broadcast_to(np.eye(3), (5, 3, 3)))
    assert len(Quaternion.identity(0)) == 0
    with pytest.raises(InputError, match="-1"):
        Quaternion.identity(-1)


def test_stack_indexing_and_iteration(rng: np.random.Generator, random_unit) -> None:
    a = random_unit(rng, 6)
    q = Quaternion.from_xyzw(a)
    np.testing.assert_array_equal(q[2].as_xyzw(), a[2])
    assert q[2].single
    np.testing.assert_array_equal(q[1:4].as_xyzw(), a[1:4])
    np.testing.assert_array_equal(q[[0, 5]].as_xyzw(), a[[0, 5]])
    assert [p.as_xyzw().tolist() for p in q] == a.tolist()
    with pytest.raises(TypeError, match="a single Quaternion has no len"):
        len(q[0])
    with pytest.raises(TypeError, match="a single Quaternion cannot be indexed"):
        q[0][0]
    with pytest.raises(IndexError, match="Quaternion stack of 6: index 6 is out of bounds"):
        q[6]


def test_immutable_and_copies() -> None:
    a = np.array([0.0, 0.0, 0.0, 1.0])
    q = Quaternion.from_xyzw(a)
    a[3] = 5.0
    assert q.as_xyzw()[3] == 1.0
    out = q.as_xyzw()
    out[0] = 9.0
    assert q.as_xyzw()[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        q._q[0] = 1.0
    # the trusted fast path leaves the caller's array writeable
    buf = np.array([[0.0, 0.0, 0.0, 1.0]])
    wrap_trusted(buf)
    buf[0, 0] = 0.0


def test_repr_round_trips() -> None:
    q = Quaternion.from_euler("ZYX", [0.1, 0.2, 0.3])
    back = eval(repr(q), {"Quaternion": Quaternion})
    np.testing.assert_array_equal(back.as_xyzw(), q.as_xyzw())
    stack = Quaternion.identity(2)
    assert "2 quaternions" in repr(stack)
    assert pickle.loads(pickle.dumps(q)).as_xyzw().tolist() == q.as_xyzw().tolist()


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ([0.0, 0.0, 0.0, 0.0], "zero"),
        ([np.nan, 0.0, 0.0, 1.0], "not finite"),
        ([np.inf, 0.0, 0.0, 1.0], "not finite"),
        ([0.0, 0.0, 1.0], r"shape \(3,\)"),
        ([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]], "quaternion 1 is zero"),
        ("abcd", "expected a quaternion"),
        (np.zeros((2, 2, 4)), r"shape \(2, 2, 4\)"),
    ],
)
def test_bad_quaternions_raise_input_error(value: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        Quaternion.from_xyzw(value)
    assert issubclass(InputError, ValueError)


def test_bad_named_components() -> None:
    with pytest.raises(InputError, match="zero"):
        Quaternion(0, 0, 0, 0)
    with pytest.raises(InputError, match="zero"):
        Quaternion(x=0.0)
    with pytest.raises(InputError, match="not finite"):
        Quaternion(w=float("nan"))
    with pytest.raises(InputError, match=r"Quaternion\(x=\[1\. 2\.\], .*shape mismatch"):
        Quaternion(x=[1.0, 2.0], w=[1.0, 2.0, 3.0])


def test_positional_components_are_x_y_z_w_and_no_components_is_identity() -> None:
    """``Quaternion(x, y, z, w)`` as a script author writes it, checked against SciPy."""
    from scipy.spatial.transform import Rotation

    q = Quaternion(0.0, 0.0, 0.3826834323650898, 0.9238795325112867)  # 45 deg about z
    want = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    np.testing.assert_allclose(q.as_matrix(), want, atol=1e-12)
    assert Quaternion(0, 0, 0, 1).as_xyzw().tolist() == [0.0, 0.0, 0.0, 1.0]
    assert Quaternion(x=1.0).as_xyzw().tolist() == [1.0, 0.0, 0.0, 0.0]  # missing ones are 0
    assert Quaternion().as_xyzw().tolist() == [0.0, 0.0, 0.0, 1.0]
    assert Quaternion.IDENTITY.as_xyzw().tolist() == [0.0, 0.0, 0.0, 1.0]
    assert (Quaternion.IDENTITY * q).isclose(q)
    np.testing.assert_allclose(Quaternion(1, 2, 3, 4).as_xyzw(), np.array([1, 2, 3, 4]) / 30**0.5)


def test_from_user_warns_far_from_unit_and_normalises() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = Quaternion.from_user([0.0, 0.0, 0.0, 1.0005], where="cfg.toml: home.quat_xyzw")
    assert q.norm() == pytest.approx(1.0, abs=1e-15)
    with pytest.warns(NonUnitQuaternionWarning, match=r"cfg.toml: home.quat_xyzw.*norm 1\.01"):
        q = Quaternion.from_user([0.0, 0.0, 0.0, 1.01], where="cfg.toml: home.quat_xyzw")
    np.testing.assert_array_equal(q.as_xyzw(), [0, 0, 0, 1])
    # a w-first value typed into an xyzw slot
    with pytest.warns(NonUnitQuaternionWarning, match="row 1"):
        Quaternion.from_user([[0, 0, 0, 1], [1, 0.5, 0.5, 0.5]], where="--waypoint")
    q = Quaternion.from_user([1.0, 0.0, 0.0, 0.0], order="wxyz")
    np.testing.assert_array_equal(q.as_xyzw(), [0, 0, 0, 1])
    with pytest.raises(InputError, match="order 'wzyx'"):
        Quaternion.from_user([1, 0, 0, 0], order="wzyx")


def test_binary_ops_check_lengths(rng: np.random.Generator, random_unit) -> None:
    p = Quaternion.from_xyzw(random_unit(rng, 3))
    q = Quaternion.from_xyzw(random_unit(rng, 4))
    with pytest.raises(InputError, match="3 and 4"):
        p * q
    with pytest.raises(InputError, match="3 quaternions but 2 vectors"):
        p.rotate(np.ones((2, 3)))
    with pytest.raises(TypeError, match=r"unsupported operand type.*'Quaternion' and 'float'"):
        p * 2.0  # type: ignore[operator]
    # single times stack broadcasts
    assert len(p[0] * q) == 4 and len(q * p[0]) == 4


def test_bad_axis_angle_and_rotvec() -> None:
    with pytest.raises(InputError, match="zero length"):
        Quaternion.from_axis_angle([0, 0, 0], 1.0)
    with pytest.raises(InputError, match="angle"):
        Quaternion.from_axis_angle([0, 0, 1], float("nan"))
    with pytest.raises(InputError, match="2 axes but 3 angles"):
        Quaternion.from_axis_angle([[0, 0, 1], [1, 0, 0]], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="rotation vector"):
        Quaternion.from_rotvec([1.0, 2.0])
