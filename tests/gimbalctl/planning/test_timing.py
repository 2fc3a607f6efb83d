"""Time scaling kernels: textbook trapezoid/triangle, minimum-jerk numbers, constraints kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalctl.planning.timing import (
    grid_times,
    min_jerk,
    min_jerk_shortest,
    sample_profile,
    time_optimal,
)

V, A = math.radians(180.0), math.radians(720.0)
LIMV = np.array([V, V, V])
LIMA = np.array([A, A, A])


def _line(delta: float, n: int = 2001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 1.0, n)
    dq = np.zeros((n, 3))
    dq[:, 0] = delta
    return s, dq, np.zeros((n, 3))


def textbook(delta: float, v: float, a: float) -> float:
    """Rest-to-rest time of a distance under speed and acceleration limits."""
    return delta / v + v / a if delta >= v * v / a else 2.0 * math.sqrt(delta / a)


@pytest.mark.parametrize("deg", [5.0, 30.0, 45.0, 90.0, 300.0])
def test_straight_line_has_the_textbook_duration(deg: float) -> None:
    delta = math.radians(deg)
    s, dq, ddq = _line(delta)
    x = time_optimal(s, dq, ddq, LIMV, LIMA)
    assert x[0] == 0.0 and x[-1] == 0.0
    t = grid_times(s, x)
    assert t[-1] == pytest.approx(textbook(delta, V, A), rel=2e-3)
    assert t[-1] >= textbook(delta, V, A) * (1 - 1e-9)


def test_slowest_joint_and_camera_cap_bind() -> None:
    s, dq, ddq = _line(math.radians(90.0))
    dq[:, 1] = math.radians(-45.0)
    slow = np.array([V, V / 4, V])
    t = grid_times(s, time_optimal(s, dq, ddq, slow, LIMA))
    # in s: speed from joint 1 (45 deg at 45 deg/s: 1 /s), acceleration from joint 0 (8 /s²)
    assert t[-1] == pytest.approx(textbook(1.0, 1.0, A / math.radians(90.0)), rel=2e-3)
    cap = math.radians(30.0)  # camera rate dθ/ds = 90 deg per unit s
    max_x = np.full(s.shape, (cap / math.radians(90.0)) ** 2)
    t = grid_times(s, time_optimal(s, dq, ddq, LIMV, LIMA, max_x))
    assert t[-1] == pytest.approx(textbook(math.radians(90.0), cap, A), rel=2e-3)


def test_constraints_hold_at_both_ends_of_every_interval() -> None:
    rng = np.random.default_rng(3)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 400)]))
    phase = rng.uniform(0, 6, 3)
    dq = np.stack([2.0 * np.cos(7 * s + p) + 0.5 for p in phase], axis=1)
    ddq = np.stack([-14.0 * np.sin(7 * s + p) for p in phase], axis=1)
    x = time_optimal(s, dq, ddq, LIMV, LIMA)
    u = np.diff(x) / (2 * np.diff(s))
    for side in (slice(None, -1), slice(1, None)):
        acc = dq[side] * u[:, None] + ddq[side] * x[side][:, None]
        assert np.all(np.abs(acc) <= LIMA * (1 + 1e-9))
    assert np.all(np.abs(dq) * np.sqrt(x)[:, None] <= LIMV * (1 + 1e-9))
    assert np.all(x >= 0)


def test_sample_profile_is_consistent_with_the_grid() -> None:
    s, dq, ddq = _line(math.radians(90.0), 101)
    x = time_optimal(s, dq, ddq, LIMV, LIMA)
    t = grid_times(s, x)
    i, delta, sd, _ = sample_profile(s, x, t, t[:-1])
    assert np.all(i == np.arange(100))
    assert np.allclose(delta, 0.0) and np.allclose(sd, np.sqrt(x[:-1]))
    mid = 0.5 * (t[:-1] + t[1:])
    i, delta, _, _ = sample_profile(s, x, t, mid)
    assert np.all((delta > 0) & (delta < np.diff(s)))


def test_minimum_jerk_numbers() -> None:
    tau = np.linspace(0.0, 1.0, 100001)
    sig, d1, d2 = min_jerk(tau)
    assert sig[0] == 0.0 and sig[-1] == pytest.approx(1.0)
    assert d1.max() == pytest.approx(1.875, rel=1e-9)
    assert d2.max() == pytest.approx(10.0 / math.sqrt(3.0), rel=1e-6)  # at τ = (3 − √3) / 6
    assert tau[np.argmax(d2)] == pytest.approx((3 - math.sqrt(3)) / 6, abs=1e-4)
    assert np.allclose(np.gradient(sig, tau), d1, atol=1e-6)


@pytest.mark.parametrize("deg", [2.0, 90.0])
def test_min_jerk_shortest_on_a_line(deg: float) -> None:
    delta = math.radians(deg)
    s, dq, ddq = _line(delta)
    t_min, binding = min_jerk_shortest(s, dq, ddq, LIMV, LIMA)
    expect = max(1.875 * delta / V, math.sqrt(10.0 / math.sqrt(3.0) * delta / A))
    assert t_min == pytest.approx(expect, rel=1e-6)
    assert binding.joint == 0
    assert binding.kind == ("speed" if 1.875 * delta / V > expect * 0.999 else "acceleration")
