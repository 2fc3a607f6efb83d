"""Shared fixtures for the rotation-maths tests: a seeded generator, random rotations, and an
independent rotation-angle metric (hand-written, not gimbalctl's)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest


def _random_unit(rng: np.random.Generator, n: int) -> np.ndarray:
    """n uniformly random unit quaternions (x, y, z, w)."""
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _rot_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Sign-blind rotation angle (rad) between unit quaternions, from conj(q1)·q2 by hand."""
    x1, y1, z1, w1 = np.moveaxis(np.asarray(q1, dtype=float), -1, 0)
    x2, y2, z2, w2 = np.moveaxis(np.asarray(q2, dtype=float), -1, 0)
    rw = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    rx = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    ry = w1 * y2 - y1 * w2 - z1 * x2 + x1 * z2
    rz = w1 * z2 - z1 * w2 - x1 * y2 + y1 * x2
    return 2.0 * np.arctan2(np.sqrt(rx * rx + ry * ry + rz * rz), np.abs(rw))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture
def random_unit() -> Callable[[np.random.Generator, int], np.ndarray]:
    return _random_unit


@pytest.fixture
def rot_angle() -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    return _rot_angle
