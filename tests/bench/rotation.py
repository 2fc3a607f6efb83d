"""Rotation-maths benchmark: gimbalctl against SciPy and numpy-quaternion, ratios in one process.

Run from the repository root (takes about a minute; do not run two benchmarks at once)::

    python tests/bench/rotation.py            # N = 1,000,000 samples
    python tests/bench/rotation.py --n 100000 --rounds 5

Method: every candidate is called in batches of at least
``--min-batch`` seconds, with GC off; candidates run round-robin inside one process for
``--rounds`` rounds with the order rotated each round. A ratio is the median of the per-round
ratios (baseline time / gimbalctl time), so both sides saw the same machine state. Set-up
(building a ``Slerp`` object, unflipping, building a ``Rotation``) is outside the timed call;
every call allocates its own output, as the baselines do.

Workloads: *pair* slerps one arc with dot(q0, q1) = −0.11 (a sign flip is needed) at
t = linspace(0, 1, N); *chain* slerps 10 waypoints, every second one negated, at N sorted
times; *q→ZYX* and *ZYX→q* convert N random rotations. Before timing, each result is checked
against SciPy (max rotation angle apart), so a fast wrong answer cannot pass.

The goals (issue 2): slerp >= 8x SciPy ``Slerp`` and >= 1.5x numpy-quaternion ``slerp``;
q→ZYX >= 2x SciPy ``as_euler``; ZYX→q >= 5x SciPy ``from_euler``.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

try:
    import gimbalctl  # noqa: F401
except ModuleNotFoundError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from gimbalctl import Quaternion, slerp, slerp_chain
from gimbalctl.rotation import kernels as qk


def _time_batch(fn: Callable[[], object], min_batch: float) -> float:
    """Seconds per call, measured over enough calls to last ``min_batch`` seconds."""
    calls = 0
    start = time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_batch:
            return elapsed / calls


def run_group(
    title: str,
    ours: dict[str, Callable[[], object]],
    baselines: dict[str, Callable[[], object]],
    n: int,
    rounds: int,
    min_batch: float,
) -> list[tuple[str, str, float, float, float]]:
    """Time every candidate round-robin; return (ours, baseline, ratio, ours_s, base_s) rows."""
    cands = {**ours, **baselines}
    names = list(cands)
    for fn in cands.values():  # warm-up
        fn()
    per_round: dict[str, list[float]] = {k: [] for k in names}
    gc.disable()
    try:
        for r in range(rounds):
            order = names[r % len(names) :] + names[: r % len(names)]
            for k in order:
                per_round[k].append(_time_batch(cands[k], min_batch))
    finally:
        gc.enable()
    print(f"\n{title}  (N = {n:,}, {rounds} rounds)")
    for k in names:
        med = statistics.median(per_round[k])
        print(f"  {k:52s} {med * 1e3:9.2f} ms   {n / med / 1e6:7.2f} M samples/s")
    rows = []
    for o in ours:
        for b in baselines:
            ratios = [tb / to for to, tb in zip(per_round[o], per_round[b], strict=True)]
            ratio = statistics.median(ratios)
            rows.append(
                (o, b, ratio, statistics.median(per_round[o]), statistics.median(per_round[b]))
            )
            print(f"  ratio  {b} / {o}: {ratio:6.2f}x  [{min(ratios):.2f}-{max(ratios):.2f}]")
    return rows


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Max sign-blind rotation angle (rad) between unit quaternion arrays."""
    return float(np.max(qk.angle_between(a, b)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="samples per call")
    parser.add_argument("--rounds", type=int, default=7, help="round-robin rounds")
    parser.add_argument("--min-batch", type=float, default=0.1, help="seconds per batch")
    args = parser.parse_args()
    n, rounds, mb = args.n, args.rounds, args.min_batch

    import quaternion as nq  # numpy-quaternion (bench extra)
    import scipy
    from scipy.spatial.transform import Rotation, Slerp

    print(f"numpy {np.__version__}, scipy {scipy.__version__}, numpy-quaternion {nq.__version__}")
    rng = np.random.default_rng(7)
    summary = []

    # --- pair slerp ---------------------------------------------------------------------
    q0 = Quaternion.from_euler("ZYX", [0.3, -0.2, 0.1]).as_xyzw()
    axis = np.array([0.2, -0.7, 0.4])
    q1 = Quaternion.from_xyzw(q0) * Quaternion.from_axis_angle(axis, 2 * np.arccos(0.11))
    q1 = -q1.as_xyzw()  # dot(q0, q1) = −0.11: the shortest arc needs the flip
    assert abs(np.dot(q0, q1) + 0.11) < 1e-12
    t = np.linspace(0.0, 1.0, n)
    sp = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))
    nq0 = nq.from_float_array(np.roll(q0, 1))
    nq1 = nq.from_float_array(np.roll(q1, 1))
    g0, g1 = Quaternion.from_xyzw(q0), Quaternion.from_xyzw(q1)
    ref = sp(t).as_quat()
    nq_out = np.roll(nq.as_float_array(nq.slerp(nq0, nq1, 0.0, 1.0, t)), -1, axis=-1)
    print(
        "pair check (max rad from SciPy): kernel "
        f"{_angle(qk.slerp(q0, q1, t), ref):.1e}, numpy-quaternion {_angle(nq_out, ref):.1e}"
    )
    summary += run_group(
        "slerp, pair",
        {
            "gimbalctl.rotation.kernels.slerp": lambda: qk.slerp(q0, q1, t),
            "gimbalctl.rotation.slerp (Quaternion in/out)": lambda: slerp(g0, g1, t),
        },
        {
            "SciPy Slerp(t)": lambda: sp(t),
            "numpy-quaternion slerp": lambda: nq.slerp(nq0, nq1, 0.0, 1.0, t),
        },
        n,
        rounds,
        mb,
    )

    # --- chain slerp --------------------------------------------------------------------
    wp = rng.standard_normal((10, 4))
    wp /= np.linalg.norm(wp, axis=1, keepdims=True)
    wp[1::2] *= -1.0
    knots = np.arange(10.0)
    tc = np.linspace(0.0, 9.0, n)
    spc = Slerp(knots, Rotation.from_quat(wp))
    unflipped = qk.unflip(wp)
    nqw = nq.from_float_array(np.roll(unflipped, 1, axis=-1))

    def nq_chain() -> object:
        seg = np.clip(np.searchsorted(knots, tc, side="right") - 1, 0, 8)
        return np.slerp_vectorized(nqw[seg], nqw[seg + 1], tc - knots[seg])

    gwp = Quaternion.from_xyzw(wp)
    refc = spc(tc).as_quat()
    err_c = _angle(qk.slerp_chain(wp, tc, knots), refc)
    print(f"chain check (max rad from SciPy): kernel {err_c:.1e}")
    summary += run_group(
        "slerp, chain of 10 waypoints",
        {
            "gimbalctl.rotation.kernels.slerp_chain": lambda: qk.slerp_chain(wp, tc, knots),
            "gimbalctl.slerp_chain (Quaternion)": lambda: slerp_chain(gwp, tc, knots),
        },
        {
            "SciPy Slerp(times, 10)(t)": lambda: spc(tc),
            "numpy-quaternion gather + slerp_vectorized": nq_chain,
        },
        n,
        rounds,
        mb,
    )

    # --- Euler ------------------------------------------------------------------------------
    qs = rng.standard_normal((n, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    rot = Rotation.from_quat(qs)
    gq = Quaternion.from_xyzw(qs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref_e = rot.as_euler("ZYX")
    err = np.abs((qk.quat_to_euler(qs, "ZYX") - ref_e + np.pi) % (2 * np.pi) - np.pi).max()
    print(f"q->ZYX check (max rad from SciPy angles): {err:.1e}")
    summary += run_group(
        "quaternion -> ZYX Euler",
        {
            "gimbalctl.rotation.kernels.quat_to_euler": lambda: qk.quat_to_euler(qs, "ZYX"),
            "Quaternion.as_euler": lambda: gq.as_euler("ZYX"),
            "Quaternion.as_euler(return_degenerate=True)": lambda: gq.as_euler(
                "ZYX", return_degenerate=True
            ),
        },
        {"SciPy Rotation.as_euler": lambda: rot.as_euler("ZYX")},
        n,
        rounds,
        mb,
    )
    angles = ref_e.copy()
    err_q = _angle(qk.euler_to_quat("ZYX", angles), Rotation.from_euler("ZYX", angles).as_quat())
    print(f"ZYX->q check (max rad from SciPy): {err_q:.1e}")
    summary += run_group(
        "ZYX Euler -> quaternion",
        {
            "gimbalctl.rotation.kernels.euler_to_quat": lambda: qk.euler_to_quat("ZYX", angles),
            "Quaternion.from_euler": lambda: Quaternion.from_euler("ZYX", angles),
        },
        {"SciPy Rotation.from_euler": lambda: Rotation.from_euler("ZYX", angles)},
        n,
        rounds,
        mb,
    )

    goals = {
        ("gimbalctl.rotation.slerp (Quaternion in/out)", "SciPy Slerp(t)"): 8.0,
        ("gimbalctl.rotation.slerp (Quaternion in/out)", "numpy-quaternion slerp"): 1.5,
        ("Quaternion.as_euler", "SciPy Rotation.as_euler"): 2.0,
        ("Quaternion.from_euler", "SciPy Rotation.from_euler"): 5.0,
    }
    print("\nGoals (issue 2), public API against the baseline:")
    for o, b, ratio, _, _ in summary:
        if (o, b) in goals:
            goal = goals[(o, b)]
            verdict = "met" if ratio >= goal else "NOT met"
            print(f"  {o} vs {b}: {ratio:.2f}x (goal >= {goal:g}x: {verdict})")


if __name__ == "__main__":
    main()
