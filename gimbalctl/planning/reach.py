"""Can the joints reach an orientation at all, and if not, a refusal in the user's terms.

A waypoint is refused only when no admissible joint solution exists for its orientation (any
Euler branch, any turn of a joint, inside every range): then the planner raises
:func:`unreachable_error`, which names the request as the user gave it (the waypoint's
``label``, e.g. ``--ypr 0,120,0`` or ``tour.toml: waypoint[2].ypr_deg = [0, 120, 0]``), the
joint that cannot reach it, the angle that joint would need, its range, and the nearest
reachable orientation (the best solution clamped into the ranges). Path details (which arc was
blocked where) are not part of it: a reachable target always has a path (see
:mod:`.pathchoice`).

Owns :func:`reachable`, :func:`nearest_reachable`, :func:`unreachable_error` and
:func:`angles_text`. Imports the
error tree, the rotation maths, :mod:`.geometry`, :mod:`.limits` and :mod:`.kinematics`; must
not import the path, timing or planner modules nor anything outside ``rotation/`` and
``planning/``. Units: rad inside, degrees in messages.
"""

from __future__ import annotations

import math

import numpy as np

from gimbalctl.errors import LimitError
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.kinematics import euler_branches, fk_array, ik_nearest, ik_one_or_none
from gimbalctl.planning.limits import range_text
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray
from gimbalctl.rotation.validate import fmt

__all__ = ["angles_text", "nearest_reachable", "reachable", "unreachable_error"]

_TWO_PI = 2.0 * math.pi


def reachable(geom: GimbalGeometry, q: FloatArray, prev: FloatArray) -> bool:
    """True when orientation ``q`` (4,) xyzw has an admissible joint solution (``prev`` (3,)
    rad only picks among them)."""
    if ik_one_or_none(geom, q.tolist(), prev.tolist()) is not None:  # the float path: yes
        return True
    return bool(ik_nearest(geom, q[None, :], prev[None, :])[1][0])  # lock, or none in range


def _into_range(geom: GimbalGeometry, branch: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Each joint's turn of ``branch`` (3,) rad nearest its range, and how far outside it each
    one stays (3,) rad (0 inside, always 0 for a continuous joint)."""
    out = branch.copy()
    excess = np.zeros(3)
    for j, spec in enumerate(geom.joints):
        if spec.continuous:
            continue
        best = None
        for k in (0, -1, 1, -2, 2):  # the angle as computed first, then its turns
            v = float(branch[j]) + _TWO_PI * k
            off = max(spec.min_angle - v, v - spec.max_angle, 0.0)
            if best is None or off < best[1] - 1e-12:
                best = (v, off)
        assert best is not None
        out[j], excess[j] = best
    return out, excess


def nearest_reachable(geom: GimbalGeometry, q: FloatArray) -> tuple[FloatArray, int, FloatArray]:
    """For an orientation ``q`` (4,) xyzw: the joints (3,) rad of the nearest reachable
    orientation found (each Euler branch clamped into the ranges; the nearer one to ``q``), the
    index of the joint of that branch furthest out of range, and the angles (3,) rad that branch
    would need."""
    ang, other, _locked, _sigma = euler_branches(geom, q[None, :])
    best: tuple[float, FloatArray, int, FloatArray] | None = None
    for branch in (ang[0], other[0]):
        need, excess = _into_range(geom, branch)
        clamped = np.clip(need, geom.lower, geom.upper)
        dist = float(qk.angle_between(fk_array(geom, clamped), q))
        if best is None or dist < best[0] - 1e-12:
            best = (dist, clamped, int(np.argmax(excess)), need)
    assert best is not None
    return best[1], best[2], best[3]


def _deg(value: float) -> str:
    return f"{math.degrees(value):.3f}"


def unreachable_error(
    geom: GimbalGeometry, q: FloatArray, index: int, label: str | None = None
) -> LimitError:
    """The refusal of waypoint ``index`` whose orientation ``q`` (4,) xyzw no joint solution
    reaches: names the request (``label`` as the user gave it, else the quaternion and its
    Euler angles in the gimbal's sequence), the joint, the angle it would need, its range and
    the nearest reachable orientation (in the gimbal's joint angles, degrees)."""
    clamped, j, need = nearest_reachable(geom, q)
    spec = geom.joints[j]
    if label:
        what = label
    else:
        angles = angles_text(geom, need)
        what = f"orientation xyzw={fmt(q)} ({angles})"
    near = angles_text(geom, clamped)
    away = math.degrees(float(qk.angle_between(fk_array(geom, clamped), q)))
    return LimitError(
        f"{what} is out of reach: {spec.name} would need {_deg(float(need[j]))} deg, outside "
        f"its range {range_text(spec)}; the nearest reachable orientation is {near} "
        f"({away:.3f} deg away)",
        joint=spec.name,
        waypoint=index,
        details={
            "request": what,
            "orientation_xyzw": [float(c) for c in q],
            "joint": spec.name,
            "needed_deg": round(math.degrees(float(need[j])), 6),
            "range_deg": [
                round(math.degrees(spec.min_angle), 6),
                round(math.degrees(spec.max_angle), 6),
            ],
            "nearest_joints_deg": {
                n: round(math.degrees(float(a)), 6)
                for n, a in zip(geom.names, clamped, strict=True)
            },
            "nearest_away_deg": round(away, 6),
        },
    )


def angles_text(geom: GimbalGeometry, joints: FloatArray) -> str:
    """Joint angles (3,) rad as ``"yaw 0.000, pitch 100.000, roll 0.000 deg"`` (the joints'
    names, in the gimbal's sequence)."""
    parts = [f"{n} {_deg(float(a))}" for n, a in zip(geom.names, joints, strict=True)]
    return ", ".join(parts) + " deg"
