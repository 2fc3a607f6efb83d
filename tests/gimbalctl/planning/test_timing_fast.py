"""The fast passes of :func:`time_optimal` against the plain row-by-row recursion.

``reference_time_optimal`` below is the pass as it was before the fast path (a loop over
every grid row, backward then forward): the fast one must give the same squared path speeds
bit for bit, on random paths (wavy, with joints at rest, spikes as near gimbal lock, a speed
cap) and on the grids of real planned arcs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalctl.planning.arcpath import slerp_paths
from gimbalctl.planning.timing import time_optimal
from gimbalctl.rotation import kernels as qk

from .conftest import ypr


@np.errstate(over="ignore", divide="ignore")
def reference_time_optimal(s, dq, ddq, max_speed, max_accel, max_x=None):  # type: ignore[no-untyped-def]
    """The time-optimal pass row by row (the original implementation, kept as the oracle)."""
    m = s.shape[0]
    ds = np.diff(s)[:, None]
    a = np.asarray(max_accel, dtype=np.float64)[None, :]
    v = np.asarray(max_speed, dtype=np.float64)[None, :]
    two_da = 2.0 * ds * a
    p0, r0, p1, r1 = dq[:-1], ddq[:-1], dq[1:], ddq[1:]
    alpha = np.concatenate([p0, p1 + 2.0 * ds * r1], axis=1)
    beta = np.concatenate([p0 - 2.0 * ds * r0, p1], axis=1)
    limit = np.concatenate([two_da, two_da], axis=1)
    moving = np.abs(alpha) > 1e-12 * np.maximum(1.0, np.abs(beta))
    safe_alpha = np.where(moving, alpha, 1.0)
    slope = np.where(moving, beta / safe_alpha, 0.0)
    half_width = np.where(moving, limit / np.abs(safe_alpha), 0.0)
    static = np.full(m - 1, np.inf)
    absp = np.abs(p0)
    nz = absp > 0
    static = np.minimum(static, np.where(nz, (v / np.where(nz, absp, 1.0)) ** 2, np.inf).min(1))
    absb = np.abs(beta)
    flat = ~moving & (absb > 0)
    static = np.minimum(static, np.where(flat, limit / np.where(flat, absb, 1.0), np.inf).min(1))
    for k in range(slope.shape[1]):
        coef = slope[:, k : k + 1] - slope
        both = moving[:, k : k + 1] & moving & (coef > 0)
        rhs = half_width[:, k : k + 1] + half_width
        static = np.minimum(static, np.where(both, rhs / np.where(both, coef, 1.0), np.inf).min(1))
    neg = moving & (slope < 0)
    static = np.minimum(
        static, np.where(neg, half_width / np.where(neg, -slope, 1.0), np.inf).min(axis=1)
    )
    if max_x is not None:
        static = np.minimum(static, np.asarray(max_x, dtype=np.float64)[:-1])
    static = np.minimum(static, 1e300)
    rising = moving & (slope > 0)
    safe = np.where(rising, slope, 1.0)
    a_b = np.where(rising, 1.0 / safe, 0.0)
    b_b = np.where(rising, half_width / safe, np.inf)
    rows_b = np.column_stack([static, a_b, b_b]).tolist()
    big = [0.0] * m
    k_next = 0.0
    for i in range(m - 2, -1, -1):
        st, *coef_a = rows_b[i][:7]
        coef_b = rows_b[i][7:]
        k_next = min(st, *(ak * k_next + bk for ak, bk in zip(coef_a, coef_b, strict=True)))
        big[i] = k_next
    rows_f = np.column_stack([np.where(moving, slope, 0.0), np.where(moving, half_width, np.inf)])
    x = [0.0] * m
    xi = 0.0
    for i in range(m - 1):
        c, d = rows_f[i, :6].tolist(), rows_f[i, 6:].tolist()
        xi = min(big[i + 1], *(dk + ck * xi for ck, dk in zip(c, d, strict=True)))
        if xi < 0.0:
            xi = 0.0
        x[i + 1] = xi
    return np.array(x)


V = np.radians([180.0, 120.0, 240.0])
A = np.radians([720.0, 500.0, 900.0])


def _random_path(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, m - 2)]))
    s = np.unique(s)
    phase = rng.uniform(0, 6, 3)
    freq = rng.uniform(0.5, 20.0, 3)
    amp = rng.uniform(0.1, 4.0, 3)
    dq = np.stack([amp[j] * np.cos(freq[j] * s + phase[j]) for j in range(3)], axis=1)
    ddq = np.stack([-amp[j] * freq[j] * np.sin(freq[j] * s + phase[j]) for j in range(3)], axis=1)
    if rng.random() < 0.3:  # a joint at rest
        j = int(rng.integers(3))
        dq[:, j] = 0.0
        ddq[:, j] = 0.0
    if rng.random() < 0.5:  # a spike, as the joints near gimbal lock
        c, w = rng.uniform(0.2, 0.8), rng.uniform(1e-3, 0.05)
        bump = 1.0 / (np.abs(s - c) + w)
        dq[:, 0] += bump
        ddq[:, 0] += -np.sign(s - c) * bump**2
    return s, dq, ddq


@pytest.mark.parametrize("seed", range(60))
def test_fast_passes_match_the_row_by_row_recursion(seed: int) -> None:
    rng = np.random.default_rng(seed)
    s, dq, ddq = _random_path(rng, int(rng.integers(2, 900)))
    max_x = None
    if seed % 3 == 0:  # a camera speed cap, sometimes binding
        max_x = np.full(s.shape, rng.uniform(0.01, 4.0))
    got = time_optimal(s, dq, ddq, V, A, max_x)
    want = reference_time_optimal(s, dq, ddq, V, A, max_x)
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize(
    ("start", "end"),
    [((0, 0, 0), (120, 40, -60)), ((-60, 10, 80), (40, 89.999, 0)), ((0, 89.5, 0), (90, -60, 30))],
)
def test_fast_passes_match_on_planned_arcs(geom, start, end) -> None:  # type: ignore[no-untyped-def]
    q0, q1 = ypr(*start).as_xyzw(), ypr(*end).as_xyzw()
    j0 = np.radians(start, dtype=np.float64)
    assert qk.angle_between(q0, q1) > 0
    for path in slerp_paths(geom, q0, q1, j0):
        for cap in (None, math.radians(30.0)):
            max_x = None if cap is None else np.full(path.s.shape, (cap / path.rate.max()) ** 2)
            got = time_optimal(path.s, path.dq, path.ddq, geom.max_speeds, geom.max_accels, max_x)
            want = reference_time_optimal(
                path.s, path.dq, path.ddq, geom.max_speeds, geom.max_accels, max_x
            )
            assert got.tobytes() == want.tobytes()
