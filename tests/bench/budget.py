"""Benchmark: the bus budget (gimbalctl.dynamixel.budget) against late cycles on the simulator.

1. table: the computed limit (``max_rate_hz``, health at 5 Hz) at 57,600 / 1,000,000 /
   4,000,000 bps for 3 servos, Protocol 2.0, Fast Sync Read, Return Delay Time 0, with no
   latency timer (the simulator, a pty, TCP), 1 ms and 16 ms; beside it the wire-only figure
   (no host allowance) and the cycle time.
2. host time: per transaction, a Sync Write + Fast Sync Read of 3 servos (and the health
   reads) through ``DynamixelBus`` over ``python -m simulator --pty`` with wire timing off
   (host CPU of the SDK, the driver and the simulator process, and the pty), then on:
   what the budget's ``HOST_S`` must cover.
3. late cycles: planned moves (``gimbalctl.open(config).run(traj)``, the loop on main) over
   ``python -m simulator --pty`` with wire timing (a separate process, wall clock, no latency
   timer: the pty is not a USB adapter), config/sim.toml at the baud rate with ``rate_hz`` at
   50 %, 80 % and 90 % of the computed limit, and at 80 % of the wire-only figure (no host
   allowance; set on the loaded config, whose check refuses it), each point ``--repeats``
   times. A cycle is late when it starts more than one period after it was due
   (``MoveReport.late_steps``).
   Goal (issue 20): under 1 % late at 80 %.

The pty simulator sends a reply after the reply's wire time and Return Delay Time but takes the
instruction as already on the wire when it reads it (a pty moves bytes at once), so its cycle
is shorter than the budget's by the instruction bytes; the budget is the hardware's figure.

Run: ``python tests/bench/budget.py [--seconds S] [--repeats N] [--bauds B ...]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gimbalctl  # noqa: E402
from gimbalctl.clock import MonotonicClock  # noqa: E402
from gimbalctl.dynamixel import budget  # noqa: E402
from gimbalctl.dynamixel.bus import DynamixelBus  # noqa: E402
from gimbalctl.formats.config import GimbalConfig, bus_timing, load_config  # noqa: E402
from gimbalctl.planning.planner import Waypoint  # noqa: E402
from gimbalctl.rotation.quaternion import Quaternion  # noqa: E402

SIM = ROOT / "config" / "sim.toml"
BAUDS = (57_600, 1_000_000, 4_000_000)
FRACTIONS = (0.5, 0.8, 0.9)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def table() -> None:
    print("1. computed limit, 3 servos, Protocol 2.0, Fast Sync Read, RDT 0, health at 5 Hz")
    print(f"   {'latency timer':14s}" + "".join(f"{b:>24,}" for b in BAUDS) + "  bps")
    for latency_ms in (0.0, 1.0, 16.0):
        cells = []
        for baud in BAUDS:
            bus = budget.BusTiming(baud, 3, latency_s=latency_ms / 1000)
            wire = budget.BusTiming(baud, 3, latency_s=latency_ms / 1000, host_s=0.0)
            cells.append(
                f"{budget.max_rate_hz(bus):7.0f} Hz ({budget.cycle_time_s(bus) * 1e3:5.2f} ms;"
                f" {budget.max_rate_hz(wire):5.0f})"
            )
        name = f"{latency_ms:g} ms" if latency_ms else "none (sim/pty)"
        print(f"   {name:14s}" + "".join(f"{c:>24s}" for c in cells))
    print("   (limit (cycle time; wire only, without the host allowance HOST_S "
          f"= {budget.HOST_S * 1e6:.0f} µs per transaction))")


def serve(config: Path, *extra: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(config), "--pty", *extra],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.stdout is not None
    path = proc.stdout.readline().strip()
    if not path:
        proc.kill()
        raise SystemExit("simulator did not start")
    return proc, path


def stop(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    proc.wait(timeout=10)


def host_time(cycles: int) -> None:
    print(f"2. host time over the pty, DynamixelBus, 3 servos at 1 Mbps, {cycles} cycles x 3")
    for label, extra in (("wire timing off", ("--no-wire-timing",)), ("wire timing on", ())):
        proc, path = serve(SIM, *extra)
        try:
            specs = [(i, "XM430-W350") for i in (1, 2, 3)]
            bus = DynamixelBus(path, specs, latency_ms=1, return_delay_us=0)
            with bus:
                rows = []
                for _ in range(3):
                    write, read, health = [], [], []
                    for _ in range(cycles):
                        t0 = time.perf_counter()
                        bus.write_goals([2048, 2048, 2048])
                        t1 = time.perf_counter()
                        bus.read_positions()
                        write.append(t1 - t0)
                        read.append(time.perf_counter() - t1)
                    for _ in range(cycles // 20):
                        t0 = time.perf_counter()
                        bus.read_health()
                        health.append(time.perf_counter() - t0)
                    rows.append(
                        "Sync Write {:.0f} / Fast Sync Read {:.0f} (p99 {:.0f}) / health {:.0f} µs"
                        .format(*(1e6 * statistics.median(x) for x in (write, read)),
                                1e6 * float(np.percentile(read, 99)),
                                1e6 * statistics.median(health))
                    )
            print(f"   {label:16s} fast={bus.fast}: " + "\n   {:16s}          ".format("").join(
                rows))
        finally:
            stop(proc)


def config_at(baud: int, directory: Path) -> Path:
    path = directory / f"sim_{baud}.toml"
    path.write_text(SIM.read_text().replace("baudrate = 1000000 ", f"baudrate = {baud} "))
    return path


def late_cycles(bauds: list[int], seconds: float, repeats: int) -> None:
    print(f"3. late cycles, planned moves of {seconds:g} s over the pty simulator (wire timing)")
    with tempfile.TemporaryDirectory() as tmp:
        for baud in bauds:
            served = config_at(baud, Path(tmp))
            proc, path = serve(served)
            try:
                cfg = load_config(served, port=path)
                timing = bus_timing(cfg.bus, cfg.control, cfg.joints)
                limit = budget.max_rate_hz(timing, cfg.control.status_rate_hz)
                wire = budget.max_rate_hz(replace(timing, host_s=0.0), cfg.control.status_rate_hz)
                print(f"   {budget.describe(timing)}: limit {limit:.0f} Hz "
                      f"(wire only {wire:.0f} Hz)")
                points = [(f"{f:4.0%}", f * limit) for f in FRACTIONS]
                points.append(("80 % of wire only", 0.8 * wire))
                for label, rate in points:
                    # the config's own check would refuse the wire-only point: set the rate
                    # on the loaded config
                    at = replace(cfg, control=replace(cfg.control, rate_hz=rate))
                    cells = []
                    for _ in range(repeats):
                        try:
                            late, steps, cpu = one_move(at, seconds)
                        except gimbalctl.GimbalError as exc:  # e.g. a starved simulator
                            cells.append(f"fault: {type(exc).__name__}")
                            continue
                        cells.append(f"{100 * late / steps:5.2f} % ({late}/{steps}, "
                                     f"CPU/wall {cpu:.2f})")
                    print(f"   {label} = {rate:5.0f} Hz: " + "; ".join(cells))
            finally:
                stop(proc)


def one_move(config: GimbalConfig, seconds: float) -> tuple[int, int, float]:
    target = Quaternion.from_euler("ZYX", np.radians([40.0, -15.0, 10.0]))
    back = Quaternion.from_euler("ZYX", np.radians([0.0, 0.0, 0.0]))
    with gimbalctl.open(config, clock=MonotonicClock()) as g:
        half = seconds / 2
        traj = g.plan([Waypoint(target, duration=half), Waypoint(back, duration=half)])
        cpu0, wall0 = time.process_time(), time.monotonic()
        report = g.run(traj)
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
    return report.late_steps, report.steps, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="seconds per move")
    parser.add_argument("--repeats", type=int, default=3, help="moves per point")
    parser.add_argument("--bauds", type=int, nargs="+", default=[1_000_000, 4_000_000])
    parser.add_argument("--host-cycles", type=int, default=3000)
    args = parser.parse_args()
    print(f"CPU {cpu_model()} x {os.cpu_count()}, Python {platform.python_version()}, "
          f"load average {load()} at start")
    table()
    host_time(args.host_cycles)
    late_cycles(args.bauds, args.seconds, args.repeats)
    print(f"load average {load()} at the end")


if __name__ == "__main__":
    main()
