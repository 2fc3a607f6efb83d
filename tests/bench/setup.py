"""Figures of the bring-up steps (issue 15) on the in-process simulator, each on the
simulator's virtual bus time (which follows the SDK's timeout formula and the wire timing) and
the host CPU, for the 1 ms and the factory 16 ms USB latency timer.

1. ``ServoSetup.find_one`` of one factory-fresh servo (every rate on Protocol 2.0; median of
   ``--runs``), then ``assign`` (ID 2, 57,600 -> 1,000,000 bps).
2. ``doctor``'s Sync Read round trip on the simulated default gimbal before the first connect
   (factory Return Delay Time 500 us) and after connect (RDT written to 0), with the highest
   control rate each allows.

Run: ``python tests/bench/setup.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # the simulator package, not tests/bench/simulator.py
sys.path.remove(str(Path(__file__).resolve().parent))

import gimbalctl  # noqa: E402
import simulator  # noqa: E402
from gimbalctl.dynamixel.setup import ServoSetup  # noqa: E402


def setup_times(latency_ms: int, runs: int) -> None:
    virt, host, assign = [], [], []
    for _ in range(runs):
        sim = simulator.SimulatedBus({200: "XM430-W350"}, baudrate=1_000_000)
        sim.detach(sim.servos[0])
        sim.attach("XM430-W350")  # factory-fresh: ID 1 at 57,600 bps
        steps = ServoSetup(lambda sim=sim: simulator.InProcessPort(sim), latency_ms=latency_ms)
        c0, v0 = time.process_time(), sim.clock.now()
        found = steps.find_one()
        host.append(time.process_time() - c0)
        virt.append(sim.clock.now() - v0)
        v0 = sim.clock.now()
        steps.assign(found, 2, 1_000_000)
        assign.append(sim.clock.now() - v0)
    print(
        f"latency {latency_ms:2d} ms: find_one bus time {statistics.median(virt):.2f} s "
        f"(host CPU {min(host) * 1e3:.0f}-{max(host) * 1e3:.0f} ms); "
        f"assign bus time {statistics.median(assign):.3f} s"
    )


def doctor_round_trip() -> None:
    g = gimbalctl.open("sim", connect=False, clock=simulator.VirtualClock())
    before = [c.detail for c in g.doctor().checks if c.name.startswith("Sync")]
    g.connect()
    g.close()
    after = [c.detail for c in g.doctor().checks if c.name.startswith("Sync")]
    print(f"doctor before connect: {before}\ndoctor after connect:  {after}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"CPU: {os.cpu_count()} cores; load {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    for latency in (1, 16):
        setup_times(latency, args.runs)
    doctor_round_trip()


if __name__ == "__main__":
    main()
