"""Benchmark and figures of live control (issue 10), each against a baseline or an independent
number measured in the same run.

1. retarget: a target changed at 20 random instants of a 4.2 s run on the in-process simulator
   (virtual clock); the worst |finite-difference| / limit of speed, acceleration and jerk, on
   the goals in rad (the samples the loop wrote; the simulator's ticks are checked to be
   exactly their rounding) and on the simulator's recorded ticks (where one tick of rounding
   per sample is part of the number), and the lowest speed ratio across each switch.
2. duration: rest-to-rest moves through the whole loop vs Ruckig's own offline duration for
   the same joint targets and limits (cycles to the target / ceil(duration / period)), and the
   time until ``wait()`` (within the position tolerance, at rest) on the simulator's clock.
3. latency: 1,000 ``set_target`` calls at random instants between cycles; call -> the first
   Sync Write of goals that carries it, on the simulator's clock (median, worst), and call ->
   the first changed goal tick starting from rest (jerk-limited: a slower start).
4. cost: 100 Hz over the pty set-up of ``tests/bench/cpu.py`` (``python -m simulator --pty``,
   wire timing, Return Delay Time 500 µs): the bare SDK loop of cpu.py, then in interleaved
   rounds on one server with one config (RDT 500 µs, 16 ms latency budget): a planned move's
   ``ControlCycle.play`` (the baseline; ``Gimbal.run`` minus its Torque Enable read,
   ``Controller.run`` before issue 20; the planned cycle now also runs the limit guard only for
   online samples and its settle phase Sync Writes the held goal each cycle) and the threaded
   live loop holding, or tracking a target
   that a producer thread changes every cycle (joint angles; yaw, pitch, roll with IK at each
   call). CPU/wall of the whole process, and host CPU per cycle.
5. dead-man: rate input stops -> at rest, vs timeout + the jerk-limited braking time.
6. flood: ``producer | gimbalctl track`` over the pty simulator, one JSON line per ms for
   ``--flood-seconds``: track's resident memory after 1 s vs at the end, its CPU/wall, and
   that every line was taken and the last one is where the gimbal ends up (latest wins).

Run: ``python tests/bench/live.py [--only N ...] [--seconds S] [--rounds R] [--flood-seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from ruckig import InputParameter, Ruckig, Trajectory

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.append(str(ROOT / "tests" / "bench"))  # for cpu.py; after the simulator package

import gimbalctl  # noqa: E402
import simulator  # noqa: E402
from gimbalctl.clock import MonotonicClock  # noqa: E402

SIM = ROOT / "config" / "sim.toml"
TICKS_PER_RAD = 4096 / (2 * math.pi)


class Samples:
    """A telemetry observer keeping the live cycles and events."""

    def __init__(self) -> None:
        self.cycles: list = []
        self.events: list = []

    def on_cycle(self, sample) -> None:
        self.cycles.append(sample)

    def on_health(self, t, health) -> None:
        pass

    def on_event(self, event) -> None:
        self.events.append(event)


def virtual_gimbal():
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
    rec = Samples()
    g.telemetry.subscribe(rec)
    return g, rec


def ratios(goals: np.ndarray, dt: float, geometry) -> list[float]:
    limits = (geometry.max_speeds, geometry.max_accels, geometry.jerk_limits)
    return [
        float(np.max(np.abs(np.diff(goals, n, axis=0)) / dt**n / lim))
        for n, lim in zip((1, 2, 3), limits, strict=True)
    ]


def retarget(seed: int = 10) -> None:
    g, rec = virtual_gimbal()
    rng = np.random.default_rng(seed)
    switches = set(rng.choice(np.arange(5, 400), size=20, replace=False).tolist())
    start = len(g.simulator.recorder.goals)
    with g.live(thread=False) as live:
        for k in range(420):
            if k in switches:
                live.set_target(rng.uniform([-150, -80, -120], [150, 80, 120]), degrees=True)
            live.step()
        live.wait(5.0)
    dt = 1 / g.config.control.rate_hz
    goals = np.array([c.goal for c in rec.cycles])
    records = list(g.simulator.recorder.goals)[start:]
    ticks = np.array([[r.position for r in records[k : k + 3]] for k in range(0, len(records), 3)])
    exact = np.array_equal(ticks[: len(goals)], np.rint(2048 + goals * TICKS_PER_RAD))
    rad = ratios(goals, dt, g.geometry)
    tick = ratios(ticks / TICKS_PER_RAD, dt, g.geometry)
    v = np.linalg.norm(np.diff(goals, axis=0) / dt, axis=1)
    index = {round(c.t, 9): i for i, c in enumerate(rec.cycles)}
    keep = []
    for e in rec.events:
        if e.kind == "retarget":
            i = index[round(e.t, 9)]
            if 2 <= i < len(v) and v[i - 2] > 0.5:
                keep.append(v[i - 1] / v[i - 2])
    g.close()
    print("1. retarget at 20 random instants (seed 10), 420 cycles at 100 Hz")
    print(f"   simulator ticks == rint(goals in rad): {exact}")
    print("   worst |FD| / limit     speed   accel    jerk")
    print(f"   goals (rad)          {rad[0]:6.3f}  {rad[1]:6.3f}  {rad[2]:6.3f}")
    print(
        f"   simulator ticks      {tick[0]:6.3f}  {tick[1]:6.3f}  {tick[2]:6.3f}"
        "   (one tick of rounding per sample: ±0.088° over 10 ms steps)"
    )
    print(f"   speed after / before a switch (moving ones, {len(keep)}): min {min(keep):.3f}")


def duration(moves: int = 20, seed: int = 3) -> None:
    g, rec = virtual_gimbal()
    geometry, dt = g.geometry, 1 / g.config.control.rate_hz
    rng = np.random.default_rng(seed)
    cyc_ratio, wait_ratio, costs = [], [], []
    with g.live(thread=False) as live:
        for _ in range(moves):
            start = np.array(live.state().goal)
            target = np.radians(rng.uniform([-160, -90, -140], [160, 90, 140]))
            inp = InputParameter(3)
            inp.current_position, inp.target_position = start.tolist(), target.tolist()
            inp.max_velocity = geometry.max_speeds.tolist()
            inp.max_acceleration = geometry.max_accels.tolist()
            inp.max_jerk = geometry.jerk_limits.tolist()
            traj = Trajectory(3)
            Ruckig(3).calculate(inp, traj)
            first = len(rec.cycles)
            t0 = g.clock.now()
            live.set_joint_target(target)
            cpu0 = time.process_time()
            assert live.wait(10.0)
            costs.append((time.process_time() - cpu0) / (len(rec.cycles) - first))
            goals = np.array([c.goal for c in rec.cycles[first:]])
            reached = int(np.flatnonzero(np.all(np.abs(goals - target) < 1e-12, axis=1))[0]) + 1
            cyc_ratio.append(reached / math.ceil(traj.duration / dt - 1e-9))
            wait_ratio.append((g.clock.now() - t0) / traj.duration)
    g.close()
    print(f"2. duration: {moves} random rest-to-rest moves vs Ruckig's offline duration")
    print(
        f"   cycles to the target / ceil(duration / period): min {min(cyc_ratio):.4f}  "
        f"max {max(cyc_ratio):.4f}"
    )
    print(
        f"   wait() True (tolerance {math.degrees(g.config.control.position_tolerance):.1f}°,"
        f" at rest) / duration: median {statistics.median(wait_ratio):.3f}  "
        f"max {max(wait_ratio):.3f}"
    )
    print(
        f"   host CPU per cycle on the in-process simulator: median "
        f"{statistics.median(costs) * 1e6:.0f} µs"
    )


def latency(calls: int = 1000, seed: int = 4) -> None:
    g, _ = virtual_gimbal()
    rec = g.simulator.recorder
    rng = np.random.default_rng(seed)
    period = 1 / g.config.control.rate_hz
    lags = []
    with g.live(thread=False) as live:
        live.step()
        for _ in range(calls):
            g.clock.sleep(rng.uniform(0, period))  # somewhere between two cycles
            called = g.clock.now()
            live.set_target(rng.uniform([-60, -30, -30], [60, 30, 30]), degrees=True)
            before = len(rec.goals)
            live.step()
            lags.append(rec.goals[before].t - called)
        live.wait(5.0)
        held = [r.position for r in list(rec.goals)[-3:]]
        n = len(rec.goals)
        start = g.clock.now()
        live.set_joint_target(np.add(live.state().goal, [0.3, 0.0, 0.0]))
        changed: list = []
        while not changed:
            live.step()
            changed = [r for r in list(rec.goals)[n:] if r.position != held[r.servo_id - 1]]
        tick_lag = changed[0].t - start
    g.close()
    lags_ms = np.array(lags) * 1e3
    print(
        f"3. latency: {calls} set_target calls at random instants, call -> the Sync Write "
        "carrying it (simulator clock)"
    )
    print(
        f"   median {np.median(lags_ms):.2f} ms  worst {lags_ms.max():.2f} ms  "
        f"(period {period * 1e3:.0f} ms)"
    )
    print(
        f"   from rest, call -> first changed goal tick: {tick_lag * 1e3:.1f} ms "
        "(jerk-limited start: half a tick needs (3 tick / J)^(1/3))"
    )


def cost(seconds: float, rounds: int = 3) -> None:
    import cpu  # tests/bench/cpu.py: the same pty set-up and its bare-SDK baseline

    t = np.linspace(0, 2 * np.pi, 500)
    goals = np.rint(2048 + 200 * np.stack([np.sin(t), np.cos(t), np.sin(2 * t)], 1)).astype(int)
    loops = {
        "planned": planned,
        "live idle": lambda path, seconds, _: live_tracking(path, seconds, None, kind="none"),
        "live joint": lambda path, seconds, _: live_tracking(path, seconds, None, kind="joint"),
        "live ypr": live_tracking,
    }
    results: dict[str, list] = {name: [] for name in ["bare SDK", *loops]}
    proc, path = cpu.serve_pty()
    try:
        results["bare SDK"].append(cpu.bare_sdk(path, seconds, goals))
    except RuntimeError as exc:  # a reply timeout on a loaded machine
        results["bare SDK"].append((math.nan, -1, f"failed: {exc}"))
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    proc, path = cpu.serve_pty()  # one server for the interleaved rounds (RDT set by config)
    try:
        for _ in range(rounds):
            for name, loop in loops.items():
                try:
                    results[name].append(loop(path, seconds, goals))
                except gimbalctl.GimbalError as exc:  # a reply timeout on a loaded machine
                    results[name].append((math.nan, -1, f"failed: {exc}"))
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    print(
        f"4. cost: 100 Hz, {seconds:g} s per run over a pty (tests/bench/cpu.py set-up, wire "
        f"timing, RDT 500 µs), {rounds} interleaved rounds: median [min, max] CPU/wall"
    )
    base = statistics.median(r[0] for r in results["planned"])
    for name, runs in results.items():
        values = [r[0] for r in runs]
        mid = statistics.median(values)
        per = "/".join(r[2] for r in runs if len(r) > 2 and r[2][:1].isdigit())
        failed = " ".join(r[2] for r in runs if len(r) > 2 and not r[2][:1].isdigit())
        print(
            f"   {name:10s} {mid:6.3f} [{min(values):.3f}, {max(values):.3f}]  "
            f"x{mid / base:4.2f} planned   late {sum(r[1] for r in runs):3d}   "
            + (f"µs CPU/cycle {per}" if per else "")
            + failed
        )


def host_config(path: Path) -> None:
    """config/sim.toml with Return Delay Time 500 µs (as cpu.py's planned loop) and a 34 ms reply
    budget instead of 1 ms (as the e2e tests: the machine is shared and loaded)."""
    text = SIM.read_text().replace("return_delay_us = 0 ", "return_delay_us = 500 ")
    path.write_text(text.replace("latency_timer_ms = 1 ", "latency_timer_ms = 16 "))


def planned(path: str, seconds: float, _goals: object) -> tuple[float, int, str]:
    """cpu.py's planned loop (a planned move of ``seconds``) on the same config as the live
    runs below: the baseline of the same run."""
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "host.toml"
        host_config(config)
        with gimbalctl.open(config, port=path, clock=MonotonicClock()) as g:
            target = gimbalctl.Quaternion.from_euler("ZYX", np.radians([40.0, -15.0, 10.0]))
            traj = g.plan([gimbalctl.Waypoint(target, duration=seconds)])
            cpu0, wall0 = time.process_time(), time.monotonic()
            report = g.cycle.play(g.cycle.planned(traj))  # Gimbal.run minus the torque read
            cpu1, wall1 = time.process_time(), time.monotonic()
    per = (cpu1 - cpu0) / report.steps * 1e6
    return (cpu1 - cpu0) / (wall1 - wall0), report.late_steps, f"{per:.0f}"


def live_tracking(
    path: str, seconds: float, _goals: object, kind: str = "ypr"
) -> tuple[float, int, str]:
    """The threaded live loop on the pty, its target changed every 10 ms by a producer thread:
    a (yaw, pitch, roll) orientation (``kind="ypr"``: IK at each call), the same angles as
    joint targets (``"joint"``), or no target at all (``"none"``: holding)."""
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "host.toml"
        host_config(config)
        # no telemetry observer: the loop's own cost
        with gimbalctl.open(config, port=path, clock=MonotonicClock()) as g, g.live() as live:
            stop = threading.Event()

            def produce() -> None:
                k = 0
                while not stop.is_set():
                    a = 2 * math.pi * k / 400
                    ypr = (40 * math.sin(a), 20 * math.sin(2 * a), 10 * math.cos(a))
                    if kind == "joint":
                        live.set_joint_target(np.radians(ypr))
                    elif kind == "ypr":
                        live.set_target(ypr, degrees=True)
                    k += 1
                    time.sleep(0.01)

            producer = threading.Thread(target=produce)
            cpu0, wall0, n0 = time.process_time(), time.monotonic(), live.cycles
            producer.start()
            time.sleep(seconds)
            cpu1, wall1, n1 = time.process_time(), time.monotonic(), live.cycles
            stop.set()
            producer.join()
            late = live.late_cycles
    cycles = n1 - n0
    per = (cpu1 - cpu0) / cycles * 1e6
    return (cpu1 - cpu0) / (wall1 - wall0), late, f"{per:.0f}"


def dead_man() -> None:
    g, _ = virtual_gimbal()
    geometry = g.geometry
    rows = []
    with g.live(thread=False) as live:
        for speed in (30.0, 90.0, 170.0):
            for _ in range(40):
                live.set_rate(
                    (0.0, 0.0, speed if len(rows) % 2 == 0 else -speed), frame="base", degrees=True
                )
                live.step()
            last = g.clock.now()
            while live.state().mode != "idle":
                live.step()
            stopped = live.state().t - last
            v, a, j = math.radians(speed), geometry.max_accels[0], geometry.jerk_limits[0]
            brake = v / a + a / j if v > a * a / j else 2 * math.sqrt(v / j)
            rows.append((speed, stopped, 0.2 + brake))
            live.wait(2.0)
    g.close()
    print("5. dead-man: last set_rate -> at rest (simulator clock) vs 0.2 s + braking time")
    for speed, stopped, bound in rows:
        print(
            f"   {speed:5.0f}°/s  {stopped * 1e3:6.1f} ms   bound {bound * 1e3:6.1f} ms "
            f"(+ one 10 ms cycle to notice)"
        )


def proc_stats(pid: int) -> tuple[int, float]:
    """(resident memory kB, CPU seconds user + system) of process ``pid``."""
    with open(f"/proc/{pid}/status") as fh:
        rss = next(int(line.split()[1]) for line in fh if line.startswith("VmRSS:"))
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return rss, (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def flood(seconds: float) -> None:
    """``producer | gimbalctl track`` over the pty simulator, the producer at 1 kHz."""
    import cpu

    server, path = cpu.serve_pty()
    text = SIM.read_text().replace("latency_timer_ms = 1 ", "latency_timer_ms = 16 ")
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    command = [sys.executable, "-m", "gimbalctl", "--config", fh.name, "--port", path]
    run = subprocess.Popen(
        [*command, "--json", "track"],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert b"following" in run.stderr.readline()
        rng = np.random.default_rng(2)
        marks: dict[str, tuple[int, float, float]] = {}
        posted, start = 0, time.monotonic()
        deadline = start
        last = np.zeros(3)
        while (elapsed := time.monotonic() - start) < seconds:
            last = np.round(rng.uniform([-90, -45, -45], [90, 45, 45]), 3)
            try:
                run.stdin.write(json.dumps({"ypr_deg": last.tolist()}).encode() + b"\n")
                run.stdin.flush()
            except BrokenPipeError:  # track exited (its error is printed below)
                break
            posted += 1
            if "early" not in marks and elapsed >= 1.0:
                marks["early"] = (*proc_stats(run.pid), elapsed)
            deadline += 0.001
            pause = deadline - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        if run.poll() is None:
            marks["late"] = (*proc_stats(run.pid), time.monotonic() - start)
        marks.setdefault("early", marks.get("late", (0, 0.0, 0.0)))
        marks.setdefault("late", marks["early"])
        ended = time.monotonic()
        out, err = run.communicate(timeout=60)  # closes stdin: the end of input
        code = run.returncode
        drained = time.monotonic() - ended
    finally:
        if run.poll() is None:
            run.kill()
        server.terminate()
        server.wait(10)
        os.unlink(fh.name)
    doc = json.loads(out) if code == 0 else {}
    if code:
        print(f"   track failed: {err.decode(errors='replace').strip().splitlines()[-1:]}")
    joints = [doc["status"]["joints_deg"][n] for n in ("yaw", "pitch", "roll")] if doc else []
    (rss0, cpu0, t0), (rss1, cpu1, t1) = marks["early"], marks["late"]
    print(
        f"6. flood: producer | gimbalctl track over a pty, {posted} lines in {seconds:g} s "
        f"({posted / seconds:.0f}/s)"
    )
    print(
        f"   track's RSS {rss0} kB after 1 s -> {rss1} kB at the end; its CPU/wall over the "
        f"flood {(cpu1 - cpu0) / (t1 - t0):.3f}"
    )
    print(
        f"   exit {code} {drained:.2f} s after the end of input; targets followed "
        f"{doc.get('targets')} of {posted}; final joints - last target "
        f"{np.round(np.subtract(joints, last), 3).tolist() if joints else '?'} deg"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per pty loop")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of 4")
    parser.add_argument("--flood-seconds", type=float, default=10.0)
    parser.add_argument("--only", type=int, nargs="*", help="run only these figures (1..6)")
    args = parser.parse_args()
    print(
        f"CPU: {os.cpu_count()} cores; python {sys.version.split()[0]}; load "
        f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    figures = {
        1: retarget,
        2: duration,
        3: latency,
        4: lambda: cost(args.seconds, args.rounds),
        5: dead_man,
        6: lambda: flood(args.flood_seconds),
    }
    for number, figure in figures.items():
        if not args.only or number in args.only:
            figure()


if __name__ == "__main__":
    main()
