"""Limit-aware path choice for one stop-to-stop segment q0 -> q1 from joints j0.

The camera moves on great arcs (slerp) wherever the joint ranges allow. The options, in order:

- ``"shortest"``: the shortest great arc (today's path);
- ``"long"``: the long arc of the same great circle (the other way round, 2π − θ), tried when
  the shortest is blocked, or when it is so slow (e.g. close to gimbal lock) that the long arc
  might be faster than it (two lower bounds on the long arc's duration decide without planning
  it: the camera's rotation under the joints' summed speed and acceleration and the camera
  speed cap, :func:`long_arc_bound`, and the joints' travel along a coarse IK of the long arc,
  :func:`long_joint_bound`);
- when both arcs are blocked: ``"via"``, great arcs through one or two via-orientations on the
  joint-space line from j0 to the target's joints (the camera stops at each via, as at a corner
  of any great-arc path), and ``"joint"``, that straight joint-space line itself (the camera
  leaves the great circle, but does not stop). Both stay inside the ranges. Without a given
  duration a via is planned only when a lower bound on its duration could beat the joint line
  (it rarely can: it stops at the via); with one, the via is preferred (great arcs).

Of the admissible options the fastest is chosen (for a given duration every option takes it:
the great arcs are preferred, in the order above). A target with an admissible joint solution
always has the ``"joint"`` option, so a segment is refused only when the target is out of reach
(:func:`.reach.unreachable_error`) or its duration is too short for every option.

:data:`PATH_KINDS` lists the kinds (``"spline"`` is smooth mode's one path).

Owns :func:`choose_segment`, the bounds, :class:`Segment` and :data:`PATH_KINDS`.
Imports the error tree, the rotation kernels and the planning modules below it (geometry,
kinematics, jacobian, limits, arcpath, piece); must not import the planner or :mod:`.smooth`
nor anything outside ``rotation/`` and ``planning/``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from functools import lru_cache, partial

import numpy as np

from gimbalctl.errors import PlanError
from gimbalctl.planning.arcpath import GridPath, joint_line, slerp_paths
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import lock_distance
from gimbalctl.planning.kinematics import (
    euler_branches,
    fk_array,
    ik_nearest,
    ik_path,
    refusals_unread,
)
from gimbalctl.planning.limits import outside_range
from gimbalctl.planning.piece import Piece
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["PATH_KINDS", "Segment", "choose_segment", "long_arc_bound", "long_joint_bound"]

_TWO_PI = 2.0 * math.pi

#: The path kinds a :class:`~.trajectory.Trajectory` records per waypoint.
PATH_KINDS = ("shortest", "long", "via", "joint", "spline")

#: Legs of a segment -> its timed pieces (raises LimitError/PlanError when it cannot be timed).
TimeLegs = Callable[[list[list[GridPath]]], list[Piece]]


@dataclass
class Segment:
    """The chosen path of one segment: its ``kind`` (one of :data:`PATH_KINDS`), its timed
    ``pieces`` and the joints (3,) rad where it ends."""

    kind: str
    pieces: list[Piece]
    end_joints: FloatArray


def long_arc_bound(geom: GimbalGeometry, angle: float, cap: float | None) -> float:
    """A lower bound (s) on the duration of a rest-to-rest camera rotation of ``angle`` rad.

    The camera's angular speed is at most Σ v_j (and the cap, rad/s), its angular acceleration at
    most Σ a_j + Σ_{i<j} v_i v_j (each axis is turned by the joints before it)."""
    v = geom.max_speeds
    speed = float(v.sum()) if cap is None else min(float(v.sum()), cap)
    accel = float(geom.max_accels.sum()) + float(v[0] * v[1] + v[0] * v[2] + v[1] * v[2])
    if angle >= speed * speed / accel:
        return angle / speed + speed / accel
    return 2.0 * math.sqrt(angle / accel)


def _trapezoid(distance: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
    """Rest-to-rest times (s) over ``distance`` under speed v and acceleration a (each (3,))."""
    return np.where(distance >= v * v / a, distance / v + v / a, 2.0 * np.sqrt(distance / a))


#: Closer than this (rad, to first order) to gimbal lock the coarse long arc is followed by
#: continuous IK instead of unwrapping one Euler branch.
_BOUND_LOCK_MARGIN = math.radians(5.0)


def long_joint_bound(geom: GimbalGeometry, q0: FloatArray, q1: FloatArray, j0: FloatArray) -> float:
    """A lower bound (s) on the long arc's duration from the joints' travel along it; inf when
    the long arc leaves the joint ranges (it is then blocked).

    At 33 points of the long arc the Euler branch that starts nearest j0, unwrapped, is the
    continuous IK of the arc (without angle limits) as long as it stays away from the lock
    (there :func:`.kinematics.ik_path` follows it instead); those joints vary at most as much
    as along the whole arc, and a joint that travels d rad from rest to rest needs at least the
    trapezoid's time for d. Where they leave a range the limited IK cannot follow the arc. The
    bound only ever serves to skip the long arc when the shortest arc is already admissible."""
    angle = float(qk.angle_between(q0, q1))
    half = qk.slerp(q0, q1, 0.5)
    omega = 2.0 * qk.to_rotvec(qk.multiply(half, qk.conjugate(q0)))
    omega = -omega * ((2.0 * math.pi - angle) / angle)
    s = np.linspace(0.0, 1.0, 33)
    quats = qk.multiply(qk.from_rotvec(s[:, None] * omega), q0)
    ang, other, _locked, _sigma = euler_branches(geom, quats)
    weight = 1.0 / geom.max_speeds**2
    best = math.inf
    joints = ang
    for branch in (ang, other):
        track = np.unwrap(branch, axis=0)
        track = track + _TWO_PI * np.round((j0 - track[0]) / _TWO_PI)
        cost = float((((track[0] - j0) ** 2) * weight).sum())
        if cost < best:
            best, joints = cost, track
    if float(lock_distance(geom, joints).min()) < _BOUND_LOCK_MARGIN:
        # near the lock one coarse step may turn a joint by more than π: follow it properly
        joints = ik_path(_free(geom), quats, j0)
    if outside_range(geom, joints).any():
        return math.inf
    travel = np.abs(np.diff(joints, axis=0)).sum(axis=0)
    return float(_trapezoid(travel, geom.max_speeds, geom.max_accels).max())


@lru_cache(maxsize=8)
def _free(geom: GimbalGeometry) -> GimbalGeometry:
    return geom.without_angle_limits()


def _end(legs: list[list[GridPath]], j0: FloatArray) -> FloatArray:
    for leg in reversed(legs):
        if leg:
            return leg[-1].joints[-1]
    return j0


def _via_legs(
    geom: GimbalGeometry, q0: FloatArray, q1: FloatArray, j0: FloatArray, j1: FloatArray, n: int
) -> list[list[GridPath]]:
    """Shortest arcs through the n − 1 orientations at k/n of the joint line j0 -> j1."""
    frac = np.arange(1, n)[:, None] / n
    vias = fk_array(geom, j0 + frac * (j1 - j0))
    points = [q0, *vias, q1]
    legs: list[list[GridPath]] = []
    joints = j0
    for a, b in itertools.pairwise(points):
        leg = slerp_paths(geom, a, b, joints)
        legs.append(leg)
        joints = _end(legs, joints)
    return legs


def choose_segment(
    geom: GimbalGeometry,
    q0: FloatArray,
    q1: FloatArray,
    j0: FloatArray,
    time_legs: TimeLegs,
    cap: float | None,
    fixed: bool = False,
) -> Segment:
    """The fastest admissible path q0 -> q1 (xyzw) from joints j0 (rad), timed by
    ``time_legs``; ``cap`` is the camera speed cap (rad/s) for the duration bounds; ``fixed``
    when the segment has a given duration (every option takes it: the great arcs are preferred).

    The caller has checked that q1 is reachable. Raises the joint line's error when no
    option can be timed (a duration too short for all of them)."""
    errors: dict[str, PlanError] = {}  # the first error of each kind
    best: Segment | None = None

    def total(seg: Segment | None) -> float:
        return math.inf if seg is None else sum(p.duration for p in seg.pieces)

    def consider(kind: str, build: Callable[[], list[list[GridPath]]], tie: bool = False) -> None:
        nonlocal best
        try:  # only the joint line's error is ever raised: the others need no details
            with nullcontext() if kind == "joint" else refusals_unread():
                legs = build()
                pieces = time_legs(legs)
        except PlanError as exc:  # LimitError too: a blocked path or a duration too short
            errors.setdefault(kind, exc)
            return
        took = sum(p.duration for p in pieces)
        limit = total(best) * (1.0 + 1e-9 if tie else 1.0 - 1e-9)
        if best is None or took < limit:
            best = Segment(kind, pieces, _end(legs, j0))

    consider("shortest", lambda: [slerp_paths(geom, q0, q1, j0)])
    angle = float(qk.angle_between(q0, q1))
    if best is None or (
        not fixed
        and total(best) > long_arc_bound(geom, 2 * math.pi - angle, cap)
        and total(best) > long_joint_bound(geom, q0, q1, j0)
    ):
        consider("long", lambda: [slerp_paths(geom, q0, q1, j0, long=True)])
    if best is None:
        sol, ok = ik_nearest(geom, q1[None, :], j0[None, :])
        if not ok[0]:  # pragma: no cover - the planner checks reach first
            raise PlanError("internal: choose_segment on an unreachable target")
        j1 = sol[0]
        consider("joint", lambda: [[joint_line(geom, j0, j1)]])
        for n in (2, 3):
            # a via stops the camera at every via-orientation: without a given duration it is
            # tried only when a lower bound on its duration could beat the joint line
            frac = np.arange(n + 1)[:, None] / n
            points = np.concatenate([q0[None], fk_array(geom, j0 + frac[1:-1] * (j1 - j0)), [q1]])
            legs_angle = qk.angle_between(points[:-1], points[1:]).tolist()
            bound = sum(long_arc_bound(geom, a, cap) for a in legs_angle)
            if not fixed and bound >= total(best):
                break
            before = best
            consider("via", partial(_via_legs, geom, q0, q1, j0, j1, n), tie=fixed)
            if best is not before:
                break
    if best is None:  # the joint line is always geometrically admissible: its error says why
        raise errors["joint"]  # it cannot be timed (e.g. a duration too short)
    return best
