"""Benchmark: host CPU while streaming at 100 Hz over a pty, ours vs the bare dynamixel-sdk.

A separate ``python -m simulator --config config/sim.toml --pty`` process serves the three
servos with wire timing (1 Mbps) and the servos' default Return Delay Time (500 µs each), so
every Sync Read waits about 2 ms for its replies. Each loop runs for ``--seconds`` at 100 Hz,
paced on the monotonic clock (sleeping between cycles), and reports process CPU time / wall time.

- bare SDK: stock ``PortHandler`` + ``GroupSyncWrite`` + ``GroupSyncRead`` (it busy-waits on
  ``readPort`` for each reply).
- ours: ``DynamixelBus`` write_goals + read_positions each cycle and read_health at 5 Hz; it waits
  for replies in ``select`` on the port's file descriptor.
- planned: the planned loop, ``ControlCycle.play`` of a planned move (what ``Gimbal.run``
  runs after its Torque Enable read; ``Controller.run`` before issue 20's unified cycle)
  through ``gimbalctl.open`` on the same pty (config/sim.toml with the port overridden and
  ``return_delay_us = 500``), paced on the monotonic clock; CPU/wall over the run only
  (planning done before). The planned cycle now also runs the limit guard only for online
  samples (a planned move is checked whole before its first byte), and its settle phase Sync
  Writes the held goal each cycle (before: reads only).

Goal (issue 5): ours <= 0.05 CPU/wall (the bare loop measures ≈ 0.23 here).
Run: ``python tests/bench/cpu.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import os
import selectors
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler
from dynamixel_sdk import port_handler as sdk_port_handler

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gimbalctl.dynamixel.bus import DynamixelBus  # noqa: E402

IDS = (1, 2, 3)
RATE_HZ = 100.0


def serve_pty() -> tuple[subprocess.Popen, str]:
    """Start the simulator on a pty in its own process; its device path."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(ROOT / "config" / "sim.toml"), "--pty"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(10.0):
        proc.kill()
        raise SystemExit("simulator did not start")
    return proc, proc.stdout.readline().strip()


def paced(seconds: float, step) -> tuple[float, int]:
    """Run ``step(k)`` at RATE_HZ for ``seconds``; (CPU/wall, late cycles)."""
    period = 1.0 / RATE_HZ
    n = int(seconds * RATE_HZ)
    late = 0
    cpu0, wall0 = time.process_time(), time.monotonic()
    deadline = wall0
    for k in range(n):
        step(k)
        deadline += period
        pause = deadline - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        else:
            late += 1
    return (time.process_time() - cpu0) / (time.monotonic() - wall0), late


def bare_sdk(path: str, seconds: float, goals: np.ndarray) -> tuple[float, int]:
    sdk_port_handler.LATENCY_TIMER = 16
    port, ph = PortHandler(path), PacketHandler(2.0)
    port.openPort()
    try:
        writer = GroupSyncWrite(port, ph, 116, 4)
        reader = GroupSyncRead(port, ph, 132, 4)
        for sid in IDS:
            ph.write1ByteTxRx(port, sid, 64, 1)
            writer.addParam(sid, [0, 0, 0, 0])
            reader.addParam(sid)
        rows = goals.tolist()

        def step(k: int) -> None:
            row = rows[k % len(rows)]
            for i, sid in enumerate(IDS):
                writer.changeParam(sid, list(struct.pack("<i", row[i])))
            writer.txPacket()
            if reader.txRxPacket() != 0:
                raise RuntimeError("bare SDK Sync Read failed")
            for sid in IDS:
                reader.getData(sid, 132, 4)

        return paced(seconds, step)
    finally:
        port.closePort()


def ours(path: str, seconds: float, goals: np.ndarray) -> tuple[float, int]:
    bus = DynamixelBus(
        path, [(i, "XM430-W350") for i in IDS], latency_ms=16, return_delay_us=None, watchdog_ms=100
    )
    with bus:
        every = int(RATE_HZ / 5)

        def step(k: int) -> None:
            bus.write_goals(goals[k % len(goals)])
            bus.read_positions()
            if k % every == 0:
                bus.read_health()

        with bus.streaming():
            return paced(seconds, step)


def planned(path: str, seconds: float, goals: np.ndarray) -> tuple[float, int]:
    import tempfile

    import gimbalctl
    from gimbalctl.clock import MonotonicClock
    from gimbalctl.planning.planner import Waypoint
    from gimbalctl.rotation.quaternion import Quaternion

    text = (ROOT / "config" / "sim.toml").read_text()
    text = text.replace("return_delay_us = 0 ", "return_delay_us = 500 ")
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    try:
        with gimbalctl.open(fh.name, port=path, clock=MonotonicClock()) as g:
            target = Quaternion.from_euler("ZYX", np.radians([40.0, -15.0, 10.0]))
            traj = g.plan([Waypoint(target, duration=seconds)])
            cpu0, wall0 = time.process_time(), time.monotonic()
            report = g.cycle.play(g.cycle.planned(traj))  # Gimbal.run minus the torque read
            ratio = (time.process_time() - cpu0) / (time.monotonic() - wall0)
            return ratio, report.late_steps
    finally:
        os.unlink(fh.name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per loop")
    args = parser.parse_args()
    t = np.linspace(0, 2 * np.pi, 500)
    goals = np.rint(2048 + 200 * np.stack([np.sin(t), np.cos(t), np.sin(2 * t)], 1)).astype(int)
    results = {}
    for name, loop in (("bare SDK", bare_sdk), ("ours", ours), ("planned", planned)):
        proc, path = serve_pty()  # a fresh server: default Return Delay Time (500 µs)
        try:
            results[name] = loop(path, args.seconds, goals)
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    print(f"100 Hz for {args.seconds:g} s each over a pty, wire timing, RDT 500 µs")
    for name, (ratio, late) in results.items():
        print(f"  {name:10s} CPU/wall {ratio:6.3f}   late cycles {late}")
    if "return_delay_us = 0 " not in (ROOT / "config" / "sim.toml").read_text():
        print("  (planned: config/sim.toml changed; its Return Delay Time may not be 500 µs)")
    print(f"  ours / bare SDK: {results['ours'][0] / results['bare SDK'][0]:.2f}")


if __name__ == "__main__":
    main()
