"""ik_path, vectorised with restarts, against the row-by-row rule it must reproduce: each row the
admissible IK nearest the row before (ik_nearest one row at a time), bit for bit, on paths
whose branch changes come far apart (a vectorised restart after each) and close together (the
row loop), with runs restarted mid-path, rows at gimbal lock and blocked rows."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gimbalctl import GimbalGeometry, LimitError
from gimbalctl.planning import kinematics
from gimbalctl.planning.kinematics import ik_nearest, ik_path, refusals_unread


def _row_by_row(
    geom: GimbalGeometry, q: np.ndarray, start: np.ndarray, restarts: dict[int, np.ndarray]
) -> np.ndarray | None:
    """The sequential rule; None where a row has no admissible joints."""
    out = np.empty((q.shape[0], 3))
    prev = start
    for r in range(q.shape[0]):
        prev = restarts.get(r, prev)
        sol, ok = ik_nearest(geom, q[r : r + 1], prev[None, :])
        if not ok[0]:
            return None
        out[r] = prev = sol[0]
    return out


def _geometries() -> list[GimbalGeometry]:
    d = math.radians
    return [
        GimbalGeometry.from_values(
            "ZYX",
            max_speeds=[3, 2, 4],
            max_accels=[10, 8, 12],
            min_angles=[-d(170), -d(100), -d(150)],
            max_angles=[d(170), d(100), d(150)],
        ),
        GimbalGeometry.from_values(
            "ZYX", max_speeds=[1, 2, 3], max_accels=[4, 4, 4], continuous=[True] * 3
        ),
        GimbalGeometry.from_values(
            "xyz",
            max_speeds=[2, 1, 2],
            max_accels=[4, 4, 4],
            min_angles=[-d(120), -d(95), -d(179)],
            max_angles=[d(120), d(95), d(179)],
        ),
        GimbalGeometry.from_values(
            "ZXZ",
            max_speeds=[2, 2, 2],
            max_accels=[6, 6, 6],
            min_angles=[-d(170), d(-5), -d(170)],
            max_angles=[d(170), d(175), d(170)],
        ),
    ]


def _path(rng: np.random.Generator, n: int, seq: str, jumpy: float) -> np.ndarray:
    """A random walk of n orientations: small steps, with a share ``jumpy`` of large ones
    (where the nearest branch may change), and some rows exactly at gimbal lock."""
    steps = rng.normal(scale=0.01, size=(n, 3))
    big = rng.random(n) < jumpy
    steps[big] = rng.normal(scale=1.0, size=(int(big.sum()), 3))
    rot = Rotation.from_rotvec(rng.normal(size=3))
    rows = []
    for k in range(n):
        rot = Rotation.from_rotvec(steps[k]) * rot
        rows.append(rot.as_quat())
    q = np.array(rows)
    lock = np.flatnonzero(rng.random(n) < 0.02)
    if lock.size:
        angles = rng.uniform(-3, 3, (lock.size, 3))
        angles[:, 1] = (0.0 if seq[0].lower() == seq[2].lower() else math.pi / 2) * rng.choice(
            [-1, 1], lock.size
        )
        q[lock] = Rotation.from_euler(seq, angles).as_quat()
    return q


@pytest.mark.parametrize("unread", [False, True])
@pytest.mark.parametrize("jumpy", [0.002, 0.05, 0.5])
def test_ik_path_is_the_row_by_row_rule(jumpy: float, unread: bool) -> None:
    """Also inside ``refusals_unread``, where a row that no joints reach refuses the path at
    once, before the rows ahead of it are solved: the same refusal, its short message."""
    rng = np.random.default_rng(int(jumpy * 1000))
    message = "details not kept" if unread else "for orientation xyzw="
    compared = refused = 0
    for geom in _geometries():
        for _ in range(12):
            n = int(rng.integers(2, 400))
            q = _path(rng, n, geom.sequence, jumpy)
            start, ok = ik_nearest(geom, q[:1], np.zeros((1, 3)))
            if not ok[0]:
                continue
            restarts = {}
            for r in rng.choice(np.arange(1, n), size=min(n - 1, 3), replace=False).tolist():
                sol, ok = ik_nearest(geom, q[r : r + 1], rng.uniform(-1, 1, (1, 3)))
                if ok[0]:
                    restarts[int(r)] = sol[0]
            truth = _row_by_row(geom, q, start[0], restarts)
            context = refusals_unread() if unread else contextlib.nullcontext()
            if truth is None:
                with context, pytest.raises(LimitError, match=message):
                    ik_path(geom, q, start[0], restarts)
                refused += 1
                continue
            with context:
                got = ik_path(geom, q, start[0], restarts)
            assert got.tobytes() == truth.tobytes()
            compared += 1
    assert compared >= 10 and compared + refused >= 40, (compared, refused)


def test_restarts_are_taken_far_apart_and_rows_looped_close_together(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Both ways of going on after a fixed row are exercised (and each gives the rule's
    joints, above): a vectorised restart when the next row to fix is far, the row loop when
    it is near."""
    calls: list[int] = []
    loop = kinematics._ik_loop

    def counting(geom, q, *rest):  # type: ignore[no-untyped-def]
        calls.append(q.shape[0])
        return loop(geom, q, *rest)

    monkeypatch.setattr(kinematics, "_ik_loop", counting)
    rng = np.random.default_rng(3)
    geom = _geometries()[1]
    for jumpy in (0.002, 0.5):
        for _ in range(10):
            q = _path(rng, 300, geom.sequence, jumpy)
            truth = _row_by_row(geom, q, np.zeros(3), {})
            assert truth is not None
            assert ik_path(geom, q, np.zeros(3)).tobytes() == truth.tobytes()
    assert 1 in calls  # single rows fixed, then a vectorised restart
    assert any(c > 1 for c in calls)  # the rest of a run looped


def test_an_unreachable_row_refuses_an_unread_path_before_any_row_is_solved(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Yaw ±170°: the arc from yaw 0 to yaw 178° ends where no joints reach. Unread, it is
    refused without solving a row; read, the refusal names the first orientation beyond the
    range (yaw 170.844°)."""
    geom = _geometries()[0]
    path = Rotation.from_euler("ZYX", [[t, 0.0, 0.0] for t in np.linspace(0, 178, 200)], True)
    q = path.as_quat()
    solved: list[int] = []
    runs = kinematics._ik_runs

    def counting(geom, ang, *rest):  # type: ignore[no-untyped-def]
        solved.append(ang.shape[0])
        return runs(geom, ang, *rest)

    monkeypatch.setattr(kinematics, "_ik_runs", counting)
    with refusals_unread(), pytest.raises(LimitError, match="details not kept"):
        ik_path(geom, q, np.zeros(3))
    assert solved == []
    with pytest.raises(LimitError, match=r"along the path: .* \(ZYX \[170.844, 0.0, 0.0\] deg\)"):
        ik_path(geom, q, np.zeros(3))
    assert solved == [200]
