"""The planner: present joints + waypoints -> a :class:`~gimbalctl.planning.trajectory.Trajectory`.

Path (in SO(3), then followed in joint space):

- default: one shortest-arc slerp per segment, stopping at each waypoint (and holding there for
  ``Waypoint.hold`` s). The camera follows the great arc exactly: every sample's quaternion is
  the slerp at that sample's path parameter, and its joints are the IK solution of it.
- ``smooth=True``: one C2 curve through all waypoints that does not stop at them (see
  :mod:`gimbalctl.planning.smooth`).

Each arc is followed in joint space by :mod:`.arcpath` (grid refinement, continuous
IK, the IK Jacobian, and what happens at gimbal lock: smooth splits, turns in place, the
principal branch, refusal of arcs that run along the lock).

Timing (:mod:`gimbalctl.planning.timing`):

- no duration: time-optimal under every joint's speed and acceleration limit and the camera
  speed cap (the lesser of ``max_camera_speed`` and ``Waypoint.speed``, rad/s), which slows the
  camera down by itself where the joints need it (near gimbal lock);
- ``Waypoint.duration`` (s): minimum-jerk scaling over exactly that time, refused with a
  :class:`~gimbalctl.errors.LimitError` stating the shortest feasible duration if it breaks a
  limit (and with a PlanError if the move needs a null move, which stops the camera).

The limits are used scaled by :data:`LIMIT_SCALE` so that the continuous motion between grid
points stays inside them; the result is always verified by :meth:`Trajectory.check` before it is
returned. The whole move is stretched by less than one control period so that its duration is a
whole number of periods: samples are at t = k / rate_hz, k = 0..N−1, the last one at rest.

Bad input (NaN, non-positive rate or limits, a waypoint outside the joint ranges or not
reachable, a duration too short) raises :class:`~gimbalctl.errors.PlanError` or
:class:`~gimbalctl.errors.LimitError` naming the waypoint, the joint and the numbers before
anything is produced.

Owns :func:`plan` (validation, the stop-at-waypoints pieces, sampling, the re-plan loop) and
:data:`LIMIT_SCALE`; :class:`~.waypoint.Waypoint`, the type :func:`plan` takes, is re-exported
here. The top of ``planning/``: imports every planning module it needs and the rotation maths;
must not import anything outside ``rotation/`` and ``planning/`` (no driver, formats, CLI,
controller, ``Gimbal`` or simulator).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np

from gimbalctl.errors import LimitError, PlanError
from gimbalctl.planning.arcpath import GridPath
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import lock_distance
from gimbalctl.planning.jerk import (
    path_bounds,
    smoothed_profile,
    smoothing_floor,
    third_derivative,
)
from gimbalctl.planning.kinematics import fk_array, ik_nearest
from gimbalctl.planning.limits import (
    first_outside,
    range_text,
    speed_cap,
    speed_cap_bound,
)
from gimbalctl.planning.pathchoice import choose_segment
from gimbalctl.planning.piece import Piece
from gimbalctl.planning.reach import reachable, unreachable_error
from gimbalctl.planning.smooth import smooth_pieces
from gimbalctl.planning.timing import (
    Binding,
    grid_times,
    min_jerk,
    min_jerk_shortest,
    sample_profile,
    time_optimal,
)
from gimbalctl.planning.trajectory import Trajectory
from gimbalctl.planning.waypoint import Waypoint
from gimbalctl.rotation import kernels as qk
from gimbalctl.rotation.arrays import FloatArray, IntArray
from gimbalctl.rotation.quaternion import Quaternion

__all__ = ["LIMIT_SCALE", "Waypoint", "plan"]

#: The joint limits are planned at this fraction of their value (grid discretisation margin).
LIMIT_SCALE = 0.998
#: The most samples one plan may hold (2.8 h at 100 Hz, ~80 MB of arrays); a longer plan is
#: refused before anything is allocated: split it into shorter moves.
MAX_SAMPLES = 1_000_000


# --- validation ------------------------------------------------------------------------------


def _positive(value: Any, what: str, allow_none: bool = False, allow_zero: bool = False) -> Any:
    if value is None and allow_none:
        return None
    ok = (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )
    if not ok or value < 0 or (value == 0 and not allow_zero):
        want = ">= 0" if allow_zero else "> 0"
        raise PlanError(f"{what} must be a finite number {want}, got {value!r}")
    return float(value)


def _start(geom: GimbalGeometry, start_joints: Any) -> FloatArray:
    try:
        arr = np.asarray(start_joints, dtype=np.float64)
    except (TypeError, ValueError):
        raise PlanError(
            f"start_joints: expected 3 joint angles (rad), got {start_joints!r}"
        ) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PlanError(f"start_joints: expected 3 finite joint angles (rad), got {start_joints!r}")
    outside = first_outside(geom, arr[None, :])
    if outside is not None:
        spec = geom.joints[outside[1]]
        raise LimitError(
            f"start angle {math.degrees(arr[outside[1]]):.3f} deg is outside {range_text(spec)}",
            joint=spec.name,
        )
    return arr


def _waypoints(waypoints: Any) -> list[Waypoint]:
    if isinstance(waypoints, Waypoint | Quaternion) or not isinstance(waypoints, Sequence):
        raise PlanError(
            f"waypoints: expected a sequence of Waypoint or Quaternion, got {waypoints!r}"
        )
    if len(waypoints) == 0:
        raise PlanError("waypoints: expected at least one waypoint, got none")
    out = []
    for i, wp in enumerate(waypoints):
        if isinstance(wp, Quaternion):
            if not wp.single:
                raise PlanError(f"waypoint {i}: expected one quaternion, got a stack of {len(wp)}")
            wp = Waypoint(wp)
        elif not isinstance(wp, Waypoint):
            raise PlanError(f"waypoint {i}: expected a Waypoint or a Quaternion, got {wp!r}")
        _positive(wp.hold, f"waypoint {i}: hold (s)", allow_zero=True)
        _positive(wp.duration, f"waypoint {i}: duration (s)", allow_none=True)
        _positive(wp.speed, f"waypoint {i}: speed (rad/s)", allow_none=True)
        if wp.duration is not None and wp.speed is not None:
            raise PlanError(f"waypoint {i}: give a duration or a speed, not both")
        out.append(wp)
    return out


# --- timing ----------------------------------------------------------------------------------


def _jerks(geom: GimbalGeometry, scale: float) -> FloatArray | None:
    """The joint jerk limits (rad/s³) planned moves honour, scaled; None without the key."""
    if not geom.jerk_configured:
        return None
    return np.array([j.max_jerk for j in geom.joints], dtype=np.float64) * scale


def _shortest_min_jerk(
    geom: GimbalGeometry, path: GridPath, cap: float | None, scale: float
) -> tuple[float, Binding]:
    """Shortest feasible duration (s) of a minimum-jerk move along ``path``, and its binding."""
    wmax = None if cap is None else cap * scale
    vmax, amax = geom.max_speeds * scale, geom.max_accels * scale
    jmax = _jerks(geom, scale)
    return min_jerk_shortest(path.s, path.dq, path.ddq, vmax, amax, path.rate, wmax, jmax)


def _time_path(
    geom: GimbalGeometry, path: GridPath, index: int, wp: Waypoint, cap: float | None, scale: float
) -> Piece:
    vmax = geom.max_speeds * scale
    amax = geom.max_accels * scale
    wmax = None if cap is None else cap * scale
    jmax = _jerks(geom, scale)
    if wp.duration is None:
        max_x = None if wmax is None else speed_cap_bound(path.rate, wmax)
        x = time_optimal(path.s, path.dq, path.ddq, vmax, amax, max_x)
        t_grid = grid_times(path.s, x)
        if jmax is None:
            return Piece(index, float(t_grid[-1]), path, t_grid, x)
        # jerk-limited: the faster of one S-curve under bounds that hold along the whole path
        # (optimal for a straight joint move) and the time-optimal profile smoothed
        dddq = third_derivative(path.s, path.ddq)
        curve = path_bounds(path.s, path.dq, path.ddq, vmax, amax, jmax, path.rate, wmax, dddq)
        if curve.duration <= float(t_grid[-1]) + smoothing_floor(amax, jmax):
            return Piece(index, curve.duration, path, profile=curve)  # no smoothing beats it
        smoothed = smoothed_profile(
            path.s, path.dq, path.ddq, x, t_grid, vmax, amax, jmax, path.rate, wmax, dddq
        )
        profile = curve if curve.duration <= smoothed.duration else smoothed
        return Piece(index, profile.duration, path, profile=profile)
    shortest, binding = _shortest_min_jerk(geom, path, cap, scale)
    if wp.duration < shortest:
        shortest_ms = math.ceil(shortest * 1000.0) / 1000.0
        if binding.joint is None:
            what = f"the camera speed cap {math.degrees(cap or 0.0):.3f} deg/s"
            joint = None
        else:
            spec = geom.joints[binding.joint]
            joint = spec.name
            value = {
                "speed": f"{math.degrees(spec.max_speed):.3f} deg/s",
                "acceleration": f"{math.degrees(spec.max_accel):.3f} deg/s²",
                "jerk": f"{math.degrees(spec.max_jerk or 0.0):.3f} deg/s³",
            }[binding.kind]
            what = f"the {binding.kind} limit {value}"
        raise LimitError(
            f"duration {wp.duration:g} s breaks {what}; the shortest feasible duration is "
            f"{shortest_ms:.3f} s",
            joint=joint,
            waypoint=index,
        )
    return Piece(index, float(wp.duration), path, min_jerk=True)


# --- sampling --------------------------------------------------------------------------------


class _ArcSamples:
    """The samples of great-arc pieces, solved in one batch at the end of sampling: each is
    q = exp(δ ω) q(s_i) (a rotation vector δ ω (3,) rad applied to a grid quaternion) and the
    admissible IK nearest a guess (3,) rad, the joints interpolated on the grid. Row by row,
    so the same numbers as one piece at a time."""

    def __init__(self) -> None:
        self.rows: list[slice] = []
        self.rotvecs: list[FloatArray] = []
        self.bases: list[FloatArray] = []
        self.guesses: list[FloatArray] = []

    def add(self, rows: slice, rotvec: FloatArray, base: FloatArray, guess: FloatArray) -> None:
        """Samples ``rows`` of the trajectory: rotation vectors (n, 3) rad, grid quaternions
        (n, 4) xyzw and IK guesses (n, 3) rad."""
        self.rows.append(rows)
        self.rotvecs.append(rotvec)
        self.bases.append(base)
        self.guesses.append(guess)

    def solve(self, geom: GimbalGeometry, quats: FloatArray, joints: FloatArray) -> None:
        """Write the quaternions (N, 4) and joints (N, 3) rad of every sample added."""
        if not self.rows:
            return
        cat = np.concatenate
        q = qk.multiply(qk.from_rotvec(cat(self.rotvecs)), cat(self.bases))
        j, ok = ik_nearest(geom, q, cat(self.guesses))
        if not ok.all():  # pragma: no cover - the grid was admissible around every sample
            raise PlanError("internal: a sample of an admissible path has no admissible IK")
        index = np.concatenate([np.arange(rows.start, rows.stop) for rows in self.rows])
        quats[index], joints[index] = q, j


def _eval_piece(
    geom: GimbalGeometry, piece: Piece, tau: FloatArray, rows: slice, arcs: _ArcSamples
) -> tuple[FloatArray | None, FloatArray | None, FloatArray, IntArray]:
    """Quaternions, joints, joint velocities and waypoint indices of a piece at local times
    ``tau`` (s), the trajectory's samples ``rows``; a great-arc piece's quaternions and
    joints are left to ``arcs`` (None here)."""
    n = tau.shape[0]
    if piece.path is None:
        assert piece.hold_joints is not None
        joints = np.broadcast_to(piece.hold_joints, (n, 3)).copy()
        wp = np.full(n, piece.waypoint, dtype=np.int64)
        return fk_array(geom, joints), joints, np.zeros((n, 3)), wp
    path = piece.path
    if piece.min_jerk or piece.profile is not None:
        if piece.profile is not None:
            along, sd, _ = piece.profile.sample(tau)
            s = path.s[0] + along
        else:
            span = path.s[-1] - path.s[0]
            sig, d1, _ = min_jerk(np.clip(tau / piece.duration, 0.0, 1.0))
            s = path.s[0] + span * sig
            sd = span * d1 / piece.duration
        i = np.clip(np.searchsorted(path.s, s, side="right") - 1, 0, len(path.s) - 2)
        delta = s - path.s[i]
    else:
        assert piece.t_grid is not None and piece.x is not None
        i, delta, sd, _ = sample_profile(path.s, piece.x, piece.t_grid, tau)
    frac = (delta / (path.s[i + 1] - path.s[i]))[:, None]
    dq = path.dq[i] + frac * (path.dq[i + 1] - path.dq[i])
    vel = dq * sd[:, None]
    if piece.interval_waypoint is None:
        wp = np.full(n, piece.waypoint, dtype=np.int64)
    else:
        wp = piece.interval_waypoint[i]
    if path.omega is not None:
        # q(s_i + δ) = exp(δ ω) q(s_i) on the great arc: exact even where the grid is 1e-13 fine
        guess = path.joints[i] + frac * (path.joints[i + 1] - path.joints[i])
        arcs.add(rows, delta[:, None] * path.omega, path.quats[i], guess)
        return None, None, vel, wp
    if piece.joints_at is not None:
        joints = piece.joints_at(i, delta)
    else:  # a straight joint-space line: linear on its grid
        joints = path.joints[i] + frac * (path.joints[i + 1] - path.joints[i])
    return fk_array(geom, joints), joints, vel, wp


# --- the planner -----------------------------------------------------------------------------


def plan(
    geom: GimbalGeometry,
    start_joints: Any,
    waypoints: Sequence[Waypoint | Quaternion],
    rate_hz: float = 100.0,
    max_camera_speed: float | None = None,
    smooth: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Plan a timed move from the present joints through the waypoints.

    Parameters
    ----------
    geom : the gimbal.
    start_joints : (3,) present joint angles, rad (inside the joint ranges).
    waypoints : :class:`Waypoint` or bare :class:`Quaternion` objects, in order.
    rate_hz : control rate, Hz (> 0): the trajectory's sample rate.
    max_camera_speed : cap on the camera's angular speed, rad/s, or None.
    smooth : one C2 path through the waypoints without stopping (see :mod:`.smooth`).
    progress : called as ``progress(done, total)`` after each waypoint's segment is planned
        (a progress display; smooth mode calls it once, at the end).

    Returns
    -------
    Trajectory, already verified by :meth:`Trajectory.check`.

    Raises
    ------
    PlanError / LimitError naming the waypoint, the joint and the numbers.
    """
    if not isinstance(geom, GimbalGeometry):
        raise PlanError(f"geom: expected a GimbalGeometry, got {geom!r}")
    rate = _positive(rate_hz, "rate_hz (Hz)")
    cap = _positive(max_camera_speed, "max_camera_speed (rad/s)", allow_none=True)
    start = _start(geom, start_joints)
    wps = _waypoints(waypoints)
    if not isinstance(smooth, bool):
        raise PlanError(f"smooth: expected True or False, got {smooth!r}")

    scale = LIMIT_SCALE
    failure: LimitError | None = None
    for _attempt in range(6):
        if smooth:
            pieces = smooth_pieces(geom, start, wps, cap, scale)
            kinds = ["spline"] * len(wps)
            if progress is not None:
                progress(len(wps), len(wps))
        else:  # (a re-plan with scaled limits below reports its waypoints again)
            pieces, kinds = _stop_pieces(geom, start, wps, cap, scale, progress)
        traj = _sample(geom, pieces, rate, cap, tuple(kinds))
        try:
            traj.check()
        except LimitError as exc:
            # overshoots between grid points (a few tenths of a percent; up to tens of percent
            # on arcs that hug gimbal lock, where dq/ds is known less well) are re-planned with
            # the limits scaled down; anything larger is a bug, reported as such
            ratio = _worst_ratio(traj)
            if not 1.0 < ratio < 2.0 or any(p.min_jerk for p in pieces):
                raise _check_failure(traj, exc) from exc
            scale = scale / ratio * 0.999
            failure = exc
            continue
        return traj
    assert failure is not None
    raise _check_failure(traj, failure)


def _check_failure(traj: Trajectory, exc: LimitError) -> PlanError:
    """The error for a planned trajectory that fails its own check (refused, never returned)."""
    g = traj.geometry
    dist = lock_distance(g, traj.joints)
    if float(dist.min()) < 1e-6:
        return PlanError(
            f"waypoint {exc.waypoint}: the move runs within "
            f"{math.degrees(float(dist.min())):.2g} deg of gimbal lock, along it, where the "
            f"joint path cannot be timed reliably ({exc}); add a waypoint away from the lock"
        )
    return PlanError(f"internal: the planned trajectory fails its check: {exc}")


def _time_legs(
    geom: GimbalGeometry,
    legs: list[list[GridPath]],
    index: int,
    wp: Waypoint,
    cap: float | None,
    scale: float,
) -> list[Piece]:
    """Time the legs of one segment (each leg from rest to rest): time-optimal, or sharing
    ``wp.duration`` between the legs in proportion to their shortest minimum-jerk durations."""
    legs = [leg for leg in legs if leg]
    if wp.duration is None:
        return [_time_path(geom, path, index, wp, cap, scale) for leg in legs for path in leg]
    if any(len(leg) > 1 for leg in legs):
        raise PlanError(
            f"waypoint {index}: the move touches gimbal lock, where the aligned joints must turn "
            f"in place while the camera waits; a duration of {wp.duration:g} s cannot be kept "
            "through that stop: give a speed instead, or a waypoint beside the lock"
        )
    if len(legs) == 1:
        return [_time_path(geom, legs[0][0], index, wp, cap, scale)]
    shortest = [_shortest_min_jerk(geom, leg[0], cap, scale)[0] for leg in legs]
    total = sum(shortest)
    if wp.duration < total:
        raise LimitError(
            f"duration {wp.duration:g} s is too short for the path through "
            f"{len(legs) - 1} via-orientation(s); the shortest feasible duration is "
            f"{math.ceil(total * 1000.0) / 1000.0:.3f} s",
            waypoint=index,
        )
    return [
        Piece(index, wp.duration * t / total, leg[0], min_jerk=True)
        for t, leg in zip(shortest, legs, strict=True)
    ]


def _stop_pieces(
    geom: GimbalGeometry,
    start: FloatArray,
    wps: list[Waypoint],
    cap: float | None,
    scale: float,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[Piece], list[str]]:
    pieces: list[Piece] = []
    kinds: list[str] = []
    q_prev = fk_array(geom, start)
    j_prev = start
    for i, wp in enumerate(wps):
        q_next = wp.orientation.as_xyzw()
        if not reachable(geom, q_next, j_prev):
            raise unreachable_error(geom, q_next, i, wp.label)
        wcap = speed_cap(cap, wp.speed)
        if float(qk.angle_between(q_prev, q_next)) < 1e-12:
            # already there: the joints stay (IK nearest the present joints is the present joints)
            kinds.append("shortest")
            if wp.duration is not None:
                pieces.append(Piece(i, float(wp.duration), hold_joints=j_prev))
        else:
            time_legs = partial(_time_legs, geom, index=i, wp=wp, cap=wcap, scale=scale)
            seg = choose_segment(
                geom, q_prev, q_next, j_prev, time_legs, wcap, wp.duration is not None
            )
            kinds.append(seg.kind)
            pieces.extend(seg.pieces)
            j_prev = seg.end_joints
        if wp.hold > 0:
            pieces.append(Piece(i, wp.hold, hold_joints=j_prev))
        q_prev = q_next
        if progress is not None:
            progress(i + 1, len(wps))
    if not pieces:  # every waypoint is the present orientation: a one-sample trajectory
        pieces.append(Piece(len(wps) - 1, 0.0, hold_joints=j_prev))
    return pieces, kinds


def _count(samples: float) -> str:
    """A sample count for a message: ``3.6e+06``, or ``too many`` when it is not finite."""
    return f"{samples:.3g}" if math.isfinite(samples) else "too many"


def _sample(
    geom: GimbalGeometry,
    pieces: list[Piece],
    rate: float,
    cap: float | None,
    kinds: tuple[str, ...],
) -> Trajectory:
    total = sum(p.duration for p in pieces)
    if not total * rate < MAX_SAMPLES:  # also catches inf and NaN
        longest = max(pieces, key=lambda p: p.duration)
        raise PlanError(
            f"waypoint {longest.waypoint}: the plan lasts {total:.6g} s, {_count(total * rate)} "
            f"samples at {rate:g} Hz, more than the {MAX_SAMPLES:,} one plan may hold (its "
            f"longest piece, {longest.duration:.6g} s, goes to waypoint {longest.waypoint}); "
            "split it into shorter moves or check the limits"
        )
    periods = max(0, math.ceil(total * rate - 1e-9))
    n = periods + 1
    t = np.arange(n) / rate
    stretch = (periods / rate) / total if total > 0 else 1.0
    t_plan = t / stretch if total > 0 else t
    quats = np.empty((n, 4))
    joints = np.empty((n, 3))
    vel = np.zeros((n, 3))
    wp_index = np.zeros(n, dtype=np.int64)
    if not pieces:
        raise PlanError("internal: no pieces")  # pragma: no cover
    # piece k holds the times t0_k <= t < t1_k (the last one also every later time): the ends
    # t1_k are summed in order, as the pieces follow each other, so a sorted search finds each
    # piece's run of samples (one pass, not one mask over all samples per piece)
    ends = list(itertools.accumulate(p.duration for p in pieces))
    starts = [0.0, *ends[:-1]]
    owner = np.minimum(np.searchsorted(np.array(ends), t_plan, side="right"), len(pieces) - 1)
    bounds = np.searchsorted(owner, np.arange(len(pieces) + 1), side="left").tolist()
    arcs = _ArcSamples()
    for k, piece in enumerate(pieces):
        lo, hi = bounds[k], bounds[k + 1]
        if hi > lo:
            tau = np.minimum(t_plan[lo:hi] - starts[k], piece.duration)
            q, j, v, w = _eval_piece(geom, piece, tau, slice(lo, hi), arcs)
            if q is not None and j is not None:
                quats[lo:hi], joints[lo:hi] = q, j
            vel[lo:hi], wp_index[lo:hi] = v / stretch, w
    arcs.solve(geom, quats, joints)
    vel[-1] = 0.0
    jerk_limited = geom.jerk_configured
    return Trajectory(
        geom, t, quats, joints, vel, wp_index, cap, paths=kinds, jerk_limited=jerk_limited
    )


def _worst_ratio(traj: Trajectory) -> float:
    """Largest finite-difference speed or acceleration as a fraction of its limit."""
    g = traj.geometry
    if len(traj) < 3:
        return 1.0
    dt = np.diff(traj.t)
    v = np.diff(traj.joints, axis=0) / dt[:, None]
    a = 2.0 * np.diff(v, axis=0) / (dt[1:] + dt[:-1])[:, None]
    ratios = [
        float((np.abs(v) / g.max_speeds).max()),
        float((np.abs(a) / g.max_accels).max()),
        float((np.abs(traj.velocities) / g.max_speeds).max()),
    ]
    if traj.jerk_limited and len(traj) >= 4:
        jerk = np.diff(a, axis=0) / dt[2:, None]
        ratios.append(float((np.abs(jerk) / g.jerk_limits).max()))
    if traj.max_camera_speed is not None:
        w = qk.angle_between(traj.quaternions[:-1], traj.quaternions[1:]) / dt
        ratios.append(float(w.max()) / traj.max_camera_speed)
    return max(ratios)
