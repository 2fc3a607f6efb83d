"""Benchmark: what recording costs the control loop, recording off vs on in the same run.

1. In-process (``config/sim.toml`` on the simulator's virtual clock, so bus time is free and
   what is timed is host CPU): ``Gimbal.run`` of the same planned moves, and as many live
   cycles (``Gimbal.live(thread=False)``), in rounds alternating nobody subscribed ("off"), a
   recorder subscribed whose writer sleeps until the end ("held": the loop's own cost of
   publishing) and ``Gimbal.record`` on ("on"). Per cycle: the loop thread's own CPU
   (``time.thread_time``: what the observer costs on the hot path), the process CPU (loop +
   writer thread) and wall time. Medians over the rounds, with min-max.
2. Over a pty at 100 Hz on the wall clock (a ``python -m simulator --pty`` process, wire timing,
   Return Delay Time 500 µs, as ``tests/bench/cpu.py``): ``ControlCycle.play`` of a planned
   move (``Gimbal.run`` minus its Torque Enable read; ``Controller.run`` before issue 20's
   unified cycle, which now also runs the limit guard only for online samples and Sync Writes
   the held goal each settle cycle) with recording off, held, nosync (chunks left open to
   1 MB, no fsync: before issue 24) and on (chunks closed and fsynced every 0.5 s),
   alternating; CPU/wall of this process (writer thread included) and of the loop thread
   alone, late cycles, and the file size per minute of recording. A run that ends in a bus
   fault (a starved server on a loaded machine) is repeated (up to 3 tries) and listed.

Run: ``python tests/bench/record.py [--rounds N] [--seconds S] [--pty-rounds N]
[--pty-seconds S] [--only in-process|pty]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.append(str(ROOT / "tests" / "bench"))  # after ROOT: bench/simulator.py must not shadow

import gimbalctl  # noqa: E402
import simulator  # noqa: E402
from gimbalctl.clock import MonotonicClock  # noqa: E402
from gimbalctl.recording import GimbalInfo, Recorder  # noqa: E402

TARGETS = ([40.0, -15.0, 10.0], [-40.0, 15.0, -10.0])


def plan_moves(g: gimbalctl.Gimbal, seconds: float) -> list[gimbalctl.Trajectory]:
    """Two moves of ``seconds`` each, there and back, planned from the present pose."""
    first = gimbalctl.Waypoint(
        gimbalctl.Quaternion.from_euler("ZYX", TARGETS[0], degrees=True), duration=seconds
    )
    second = gimbalctl.Waypoint(
        gimbalctl.Quaternion.from_euler("ZYX", TARGETS[1], degrees=True), duration=seconds
    )
    there = g.plan([first])
    back = g.plan([second], start=there.joints[-1])
    return [there, back]


@contextlib.contextmanager
def recording(g: gimbalctl.Gimbal, path: Path, mode: str) -> Iterator[None]:
    """``mode`` "off": nobody subscribed; "on": ``Gimbal.record(path)`` (chunks closed and
    fsynced every 0.5 s); "nosync": a Recorder that writes every 0.5 s but leaves chunks open
    to 1 MB and never fsyncs (before crash safety); "held": a Recorder subscribed whose writer
    sleeps until the end (the loop's own publishing cost alone)."""
    if mode == "off":
        yield
    elif mode == "on":
        with g.record(path):
            yield
    else:
        info = GimbalInfo(g.geometry, g.config.servo_ids, g.config.control.rate_hz)
        recorder = (
            Recorder(path, info, flush_s=3600.0, max_queued=10**7)
            if mode == "held"
            else Recorder(path, info, sync=False)
        )
        unsubscribe = g.telemetry.subscribe(recorder)
        try:
            yield
        finally:
            unsubscribe()
            recorder.close()


def in_process_round(mode: str, path: Path, seconds: float) -> dict[str, float]:
    """Per-cycle costs (s) of one round of two moves in recording ``mode``."""
    with gimbalctl.open(ROOT / "config" / "sim.toml", clock=simulator.VirtualClock()) as g:
        g.simulator.recorder.enabled = False
        moves = plan_moves(g, seconds)
        cycles = sum(len(m.t) for m in moves)
        cpu0 = time.process_time()
        with recording(g, path, mode):  # the writer finishes inside: its CPU counts too
            thread0, wall0 = time.thread_time(), time.perf_counter()
            for move in moves:
                g.run(move)
            thread_cpu, wall = time.thread_time() - thread0, time.perf_counter() - wall0
        cpu = time.process_time() - cpu0
    return {"loop": thread_cpu / cycles, "process": cpu / cycles, "wall": wall / cycles}


def live_round(mode: str, path: Path, cycles: int) -> dict[str, float]:
    """Per-cycle costs (s) of ``cycles`` live cycles (``Gimbal.live(thread=False)``), the target
    switching between the two orientations every 100 cycles."""
    with gimbalctl.open(ROOT / "config" / "sim.toml", clock=simulator.VirtualClock()) as g:
        g.simulator.recorder.enabled = False
        cpu0 = time.process_time()
        with recording(g, path, mode), g.live(thread=False) as live:
            thread0, wall0 = time.thread_time(), time.perf_counter()
            for k in range(cycles):
                if k % 100 == 0:
                    live.set_target(TARGETS[(k // 100) % 2], degrees=True)
                live.step()
            thread_cpu, wall = time.thread_time() - thread0, time.perf_counter() - wall0
        cpu = time.process_time() - cpu0
    return {"loop": thread_cpu / cycles, "process": cpu / cycles, "wall": wall / cycles}


def pty_run(path: str, mode: str, out: Path, seconds: float) -> tuple[float, int, int, float]:
    """(process CPU/wall, late cycles, cycles, loop thread CPU/wall) of one planned move over
    the pty at 100 Hz (the process's CPU includes the recorder's writer thread)."""
    text = (ROOT / "config" / "sim.toml").read_text()
    text = text.replace("return_delay_us = 0 ", "return_delay_us = 500 ")
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    try:
        with gimbalctl.open(fh.name, port=path, clock=MonotonicClock()) as g:
            target = gimbalctl.Quaternion.from_euler("ZYX", TARGETS[0], degrees=True)
            traj = g.plan([gimbalctl.Waypoint(target, duration=seconds)])
            cpu0, wall0 = time.process_time(), time.monotonic()
            with recording(g, out, mode):
                loop0 = time.thread_time()
                report = g.cycle.play(g.cycle.planned(traj))
                loop = time.thread_time() - loop0
            wall = time.monotonic() - wall0
            ratio = (time.process_time() - cpu0) / wall
            return ratio, report.late_steps, report.steps, loop / wall
    finally:
        os.unlink(fh.name)


def spread(values: list[float], scale: float = 1e6) -> str:
    return (
        f"{statistics.median(values) * scale:7.2f} "
        f"({min(values) * scale:.2f}-{max(values) * scale:.2f})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7, help="in-process rounds per setting")
    parser.add_argument("--seconds", type=float, default=10.0, help="move length in-process, s")
    parser.add_argument("--pty-seconds", type=float, default=10.0, help="move length, pty, s")
    parser.add_argument("--pty-rounds", type=int, default=2, help="pty runs per setting")
    parser.add_argument("--only", choices=["in-process", "pty"], help="run one part only")
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp()) / "bench.mcap"
    print(f"CPU: {os.cpu_count()} cores; threads alive: {threading.active_count()}")

    if args.only != "pty":
        run_in_process(args, out)
    if args.only != "in-process":
        run_pty(args, out)


def run_in_process(args: argparse.Namespace, out: Path) -> None:
    cycles = 2 * int(args.seconds * 100) + 2
    planned = lambda mode: in_process_round(mode, out, args.seconds)  # noqa: E731
    live = lambda mode: live_round(mode, out, cycles)  # noqa: E731
    for label, one in (("planned moves", planned), ("live moves", live)):
        in_process_report(label, one, args.rounds, cycles, out)


def in_process_report(label: str, one, rounds: int, cycles: int, out: Path) -> None:
    results: dict[str, list[dict[str, float]]] = {"off": [], "held": [], "nosync": [], "on": []}
    for mode in results:  # warm-up (imports, caches)
        one(mode)
    for _ in range(rounds):
        for mode, rows in results.items():
            rows.append(one(mode))
    print(f"\n{label}, in-process, virtual clock: {rounds} rounds x {cycles} cycles per setting")
    print("  us per cycle, median (min-max)     loop thread CPU      process CPU          wall")
    for name, rows in results.items():
        print(
            f"  recording {name:6s}                "
            + "   ".join(spread([r[k] for r in rows]) for k in ("loop", "process", "wall"))
        )
    for mode in ("held", "nosync", "on"):
        for k in ("loop", "process", "wall"):
            pairs = zip(results[mode], results["off"], strict=True)
            ratios = [a[k] / b[k] for a, b in pairs]
            print(
                f"  {mode} / off, {k:8s}: median {statistics.median(ratios):.3f} "
                f"({min(ratios):.3f}-{max(ratios):.3f})"
            )
    print("  (held: subscribed, writer asleep until the end: the loop's own publishing cost)")


def run_pty(args: argparse.Namespace, out: Path) -> None:
    import cpu as cpu_bench  # tests/bench/cpu.py: the pty server

    print(
        f"\npty at 100 Hz, wire timing, RDT 500 µs: {args.pty_seconds:g} s move, "
        f"{args.pty_rounds} runs per setting, alternating"
    )
    rows: dict[str, list[tuple[float, int, int, float]]] = {
        "off": [],
        "held": [],
        "nosync": [],
        "on": [],
    }
    sizes: dict[str, list[int]] = {"nosync": [], "on": []}
    failures: list[str] = []
    for _ in range(args.pty_rounds):
        for name in rows:
            for _attempt in range(3):  # a loaded shared machine can starve the server
                proc, path = cpu_bench.serve_pty()
                try:
                    rows[name].append(pty_run(path, name, out, args.pty_seconds))
                    if name in sizes:
                        sizes[name].append(out.stat().st_size)
                    break
                except gimbalctl.GimbalError as exc:
                    failures.append(f"{name}: {exc}")
                finally:
                    proc.terminate()
                    proc.wait(timeout=10)
    for name in rows:
        ratios = [r[0] for r in rows[name]]
        if not ratios:
            print(f"  recording {name:4s}: no run finished (the machine is too loaded?)")
            continue
        print(
            f"  recording {name:6s}: CPU/wall {statistics.median(ratios):.4f} "
            f"({min(ratios):.4f}-{max(ratios):.4f}), loop thread alone "
            f"{statistics.median([r[3] for r in rows[name]]):.4f}, late cycles "
            f"{[r[1] for r in rows[name]]} of {rows[name][0][2]}"
        )
    for failure in failures:
        print(f"  (run repeated after a bus fault: {failure})")
    for name, got in sizes.items():
        if not got:
            continue
        per_minute = statistics.median(got) / (args.pty_seconds / 60.0)
        print(
            f"  file ({name}): {statistics.median(got) / 1e3:.1f} kB for {args.pty_seconds:g} s "
            f"= {per_minute / 1e6:.2f} MB per minute of recording at 100 Hz"
        )
    rec = gimbalctl.read_recording(out)
    print(f"  last file: {len(rec.t)} cycles, counts {rec.counts}")


if __name__ == "__main__":
    main()
