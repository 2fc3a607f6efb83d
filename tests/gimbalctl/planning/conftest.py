"""Shared fixtures of the kinematics/planner tests: the default gimbal and small helpers."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gimbalctl import GimbalGeometry, Quaternion, load_config
from gimbalctl.gimbal import geometry_from_config

CONFIG = Path(__file__).resolve().parents[3] / "config" / "gimbal.toml"
SEQUENCES = [a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c]
SEQUENCES = SEQUENCES + [s.upper() for s in SEQUENCES]


@pytest.fixture(scope="session")
def config_tables() -> dict:
    with CONFIG.open("rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="session")
def geom(config_tables: dict) -> GimbalGeometry:
    """The default gimbal of config/gimbal.toml (ZYX, 180 deg/s, 720 deg/s², pitch ±100)."""
    return geometry_from_config(load_config(CONFIG, env={}))


def ypr(yaw: float, pitch: float, roll: float) -> Quaternion:
    """Intrinsic ZYX orientation from degrees."""
    return Quaternion.from_euler("ZYX", [yaw, pitch, roll], degrees=True)


def free_geometry(seq: str = "ZYX") -> GimbalGeometry:
    """A gimbal whose three joints all turn without limit (1, 2, 3 rad/s; 4 rad/s²)."""
    return GimbalGeometry.from_values(
        seq, max_speeds=[1.0, 2.0, 3.0], max_accels=[4.0, 4.0, 4.0], continuous=[True] * 3
    )


def angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between quaternions (..., 4) xyzw, by SciPy (the oracle)."""
    from scipy.spatial.transform import Rotation

    return (Rotation.from_quat(p).inv() * Rotation.from_quat(q)).magnitude()


DEG = math.pi / 180.0


def rest_to_rest(distance: float, v: float, a: float, j: float | None = None) -> float:
    """The shortest rest-to-rest time (s) over ``distance`` (rad) under speed v, acceleration a
    and, when given, jerk j: the trapezoid (or triangle) without j, Ruckig's duration with it."""
    if j is None:
        return distance / v + v / a if distance >= v * v / a else 2.0 * math.sqrt(distance / a)
    import ruckig

    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [distance]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    out = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, out)
    return float(out.duration)
def scipy_branches(seq: str, xyzw: np.ndarray) -> list[np.ndarray]:
    """Both Euler decompositions (rad) of one orientation, by SciPy: its own (middle angle in
    [-90, 90] deg, Tait-Bryan; [0, 180] deg, proper Euler) and the other branch
    (a + π, π − b, c + π) resp. (a + π, −b, c + π), each wrapped to (−π, π]."""
    import warnings

    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: SciPy sets the third to 0
        a, b, c = Rotation.from_quat(xyzw).as_euler(seq)
    proper = seq[0].lower() == seq[2].lower()
    other = np.array([a + math.pi, -b if proper else math.pi - b, c + math.pi])
    wrap = lambda v: (np.asarray(v) + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    return [wrap([a, b, c]), wrap(other)]


def scipy_admissible(geom: GimbalGeometry, xyzw: np.ndarray, tol: float = 1e-10) -> bool:
    """Whether one of the two SciPy branches puts every joint inside its range (any turn: the
    angle plus a multiple of 2π), with the planner's documented slack ``tol`` (rad)."""
    for branch in scipy_branches(geom.sequence, xyzw):
        if all(
            any(
                lo - tol <= angle + k * 2 * math.pi <= hi + tol
                for k in (-1, 0, 1)
            )
            for angle, lo, hi in zip(branch, geom.lower, geom.upper, strict=True)
        ):
            return True
    return False
