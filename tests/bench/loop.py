"""Benchmark: our full control step vs a bare dynamixel-sdk Sync Write + Sync Read loop.

Both loops drive the same three simulated XM430-W350 (config/sim.toml) on the simulator's
in-process port, whose virtual clock makes bus time free, so what is timed is host CPU per cycle.

- bare SDK: ``GroupSyncWrite.changeParam`` x3 + ``txPacket``, ``GroupSyncRead.txRxPacket`` +
  ``isAvailable``/``getData`` x3 (the idiom of the ROBOTIS examples; no sign conversion).
- ours: one control step as the control cycle runs it: look up the step's goal ticks in the
  precomputed trajectory array, ``DynamixelBus.write_goals`` (limit-checked Sync Write built by
  gimbalctl.dynamixel.packets), ``DynamixelBus.read_positions`` (Fast Sync Read, CRC, per-servo
  error byte and ID checks, sign conversion, int64 array), then the following-error check.
- also: ours with plain Sync Read (``fast_sync_read=False``), to separate the two gains.
- and the real thing: the planned loop, ``ControlCycle.play`` of a planned move (what
  ``Gimbal.run`` runs after its Torque Enable read; ``g.cycle.play(g.cycle.planned(traj))``,
  ``gimbalctl.open("config/sim.toml")`` on a virtual clock, ``Gimbal.plan`` done beforehand;
  before the unified cycle of issue 20 this was ``Controller.run``), per trajectory sample:
  pacing, Sync Write, Fast Sync Read, tracking error, 5 Hz health reads, and the settle phase;
  the planned cycle now also runs the limit guard only for online samples (a planned
  move is checked whole before its first byte) and its settle phase Sync Writes the held
  goal each cycle (before: reads only).

Prints cycles/s per loop and the ratios, medians over interleaved rounds. Then the same bare
SDK cycle and our write_goals + read_positions on a canned port (fixed replies, no simulator),
which isolates each side's own host CPU per cycle.
Goal (issue 5): ours >= 1.0x the bare loop.  Run: ``python tests/bench/loop.py [--cycles N]``.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import struct
import sys
import time
from pathlib import Path

import numpy as np
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PacketHandler
from dynamixel_sdk import port_handler as sdk_port_handler

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import simulator  # noqa: E402
from gimbalctl.dynamixel.bus import DynamixelBus  # noqa: E402

IDS = (1, 2, 3)
GOAL, PRESENT = 116, 132


def trajectory(n: int) -> np.ndarray:
    """A smooth (n, 3) goal-tick array around mid-range, like a planned move."""
    t = np.linspace(0.0, 2 * np.pi, n)
    return np.rint(2048 + 300 * np.stack([np.sin(t), np.cos(t), np.sin(2 * t)], axis=1)).astype(
        np.int64
    )


def fresh_port() -> simulator.InProcessPort:
    sim = simulator.SimulatedBus.from_toml(ROOT / "config" / "sim.toml")
    sim.recorder.enabled = False
    port = simulator.InProcessPort(sim)
    port.setBaudRate(1_000_000)
    return port


def bare_sdk_loop(goals: np.ndarray) -> float:
    """Seconds for len(goals) bare SDK cycles."""
    sdk_port_handler.LATENCY_TIMER = 1
    port = fresh_port()
    ph = PacketHandler(2.0)
    for sid in IDS:
        ph.write1ByteTxRx(port, sid, 64, 1)
    writer = GroupSyncWrite(port, ph, GOAL, 4)
    reader = GroupSyncRead(port, ph, PRESENT, 4)
    for sid in IDS:
        writer.addParam(sid, [0, 0, 0, 0])
        reader.addParam(sid)
    rows = goals.tolist()
    out = [0, 0, 0]
    t0 = time.perf_counter()
    for row in rows:
        for k, sid in enumerate(IDS):
            writer.changeParam(sid, list(struct.pack("<i", row[k])))
        writer.txPacket()
        if reader.txRxPacket() != 0:
            raise RuntimeError("bare SDK Sync Read failed")
        for k, sid in enumerate(IDS):
            if not reader.isAvailable(sid, PRESENT, 4):
                raise RuntimeError(f"no data for {sid}")
            out[k] = reader.getData(sid, PRESENT, 4)
    return time.perf_counter() - t0


def our_loop(goals: np.ndarray, *, fast: bool) -> float:
    """Seconds for len(goals) full control steps through DynamixelBus."""
    bus = DynamixelBus(
        fresh_port(),
        [(i, "XM430-W350") for i in IDS],
        latency_ms=1,
        return_delay_us=0,
        fast_sync_read=fast,
    )
    bus.connect()
    tolerance = 200  # ticks of following error before the control cycle would stop
    late = 0
    t0 = time.perf_counter()
    for k in range(len(goals)):
        goal = goals[k]
        bus.write_goals(goal)
        present = bus.read_positions()
        if np.abs(present - goal).max() > tolerance:
            late += 1
    elapsed = time.perf_counter() - t0
    bus.close()
    return elapsed


class CannedPort:
    """Answers (Fast) Sync Read of Present Position for IDs 1-3 with fixed replies at once."""

    def __init__(self) -> None:
        from gimbalctl.dynamixel import packets as packets

        self.is_open, self.is_using, self.port_name = True, False, "canned"
        self.baudrate, self.tx_time_per_byte = 1_000_000, 0.01
        self.packet_start_time = self.packet_timeout = 0.0
        values = (2048, 2100, 1900)
        self.plain = b"".join(
            packets.instruction_packet(i, 0x55, b"\x00" + struct.pack("<i", v))
            for i, v in zip(IDS, values, strict=True)
        )
        fast = bytearray(packets.HEADER + bytes((0xFE, 25, 0, 0x55)))
        for i, v in zip(IDS, values, strict=True):
            fast += bytes((0, i)) + struct.pack("<i", v)
            crc = packets.crc16(fast)
            fast += bytes((crc & 0xFF, crc >> 8))
        self.fast, self.rx = bytes(fast), b""

    def clearPort(self) -> None:
        self.rx = b""

    def writePort(self, packet) -> int:
        packet = bytes(packet)
        self.rx = {0x8A: self.fast, 0x82: self.plain}.get(packet[7], self.rx)
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out, self.rx = self.rx[:length], self.rx[length:]
        return out

    def getBytesAvailable(self) -> int:
        return len(self.rx)

    def getCurrentTime(self) -> float:
        return time.monotonic() * 1000.0

    def setPacketTimeout(self, packet_length: int) -> None:
        self.setPacketTimeoutMillis(100.0)

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self.packet_start_time, self.packet_timeout = self.getCurrentTime(), msec

    def getTimeSinceStart(self) -> float:
        return self.getCurrentTime() - self.packet_start_time

    def isPacketTimeout(self) -> bool:
        return self.getTimeSinceStart() > self.packet_timeout

    def closePort(self) -> None:
        self.is_open = False


def canned_sdk(goals: np.ndarray) -> float:
    port, ph = CannedPort(), PacketHandler(2.0)
    writer, reader = GroupSyncWrite(port, ph, GOAL, 4), GroupSyncRead(port, ph, PRESENT, 4)
    for sid in IDS:
        writer.addParam(sid, [0, 0, 0, 0])
        reader.addParam(sid)
    rows = goals.tolist()
    t0 = time.perf_counter()
    for row in rows:
        for k, sid in enumerate(IDS):
            writer.changeParam(sid, list(struct.pack("<i", row[k])))
        writer.txPacket()
        if reader.txRxPacket() != 0:
            raise RuntimeError("canned Sync Read failed")
        for sid in IDS:
            if reader.isAvailable(sid, PRESENT, 4):
                reader.getData(sid, PRESENT, 4)
    return time.perf_counter() - t0


def canned_ours(goals: np.ndarray) -> float:
    bus = DynamixelBus(
        CannedPort(), [(i, "XM430-W350") for i in IDS], latency_ms=1, fast_sync_read=True
    )
    bus.open()  # no connect(): a canned port answers only the streaming read
    t0 = time.perf_counter()
    for k in range(len(goals)):
        bus.write_goals(goals[k])
        bus.read_positions()
    return time.perf_counter() - t0


def planned_loop(seconds_of_motion: float) -> tuple[float, int]:
    """(seconds, samples) of one ``ControlCycle.play`` of a planned move on the simulator."""
    import gimbalctl
    from gimbalctl.planning.planner import Waypoint
    from gimbalctl.rotation.quaternion import Quaternion

    with gimbalctl.open(ROOT / "config" / "sim.toml", clock=simulator.VirtualClock()) as g:
        g.simulator.recorder.enabled = False
        target = Quaternion.from_euler("ZYX", np.radians([30.0, -10.0, 5.0]))
        traj = g.plan([Waypoint(target, duration=seconds_of_motion)])
        t0 = time.perf_counter()
        g.cycle.play(g.cycle.planned(traj))  # Gimbal.run without its Torque Enable read
        return time.perf_counter() - t0, len(traj.t)


PLANNED = "planned loop: ControlCycle.play of a move"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3000, help="cycles per round")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds")
    args = parser.parse_args()
    goals = trajectory(args.cycles)

    def planned_scaled() -> float:
        elapsed, samples = planned_loop(args.cycles / 100.0)
        return elapsed * args.cycles / samples

    loops = {
        "bare SDK (GroupSyncWrite + GroupSyncRead)": lambda: bare_sdk_loop(goals),
        "ours, full step, Fast Sync Read": lambda: our_loop(goals, fast=True),
        "ours, full step, Sync Read": lambda: our_loop(goals, fast=False),
        PLANNED: planned_scaled,
    }
    try:
        planned_scaled()  # also the warm-up of the control cycle's imports
    except ImportError as exc:  # the cycle is another module's; keep the driver numbers
        print(f"(planned loop not measured: {exc})")
        del loops[PLANNED]
    times: dict[str, list[float]] = {name: [] for name in loops}
    for run in loops.values():  # warm-up
        run()
    for _ in range(args.rounds):  # interleaved, so load changes hit every loop alike
        for name, run in loops.items():
            gc.collect()
            times[name].append(run())
    base = statistics.median(times[next(iter(loops))])
    print(f"{args.cycles} cycles x {args.rounds} rounds, medians, in-process simulator")
    for name, ts in times.items():
        med = statistics.median(ts)
        rate = args.cycles / med
        print(
            f"  {name:44s} {1e6 * med / args.cycles:7.1f} us/cycle  {rate:8.0f} cycles/s  "
            f"ratio {base / med:4.2f}x"
        )

    canned = {"bare SDK, canned port": canned_sdk, "ours, canned port": canned_ours}
    ctimes = {
        name: statistics.median(f(goals) for _ in range(args.rounds)) for name, f in canned.items()
    }
    cbase = ctimes["bare SDK, canned port"]
    print("host CPU only (canned replies, no simulator):")
    for name, med in ctimes.items():
        print(f"  {name:44s} {1e6 * med / args.cycles:7.1f} us/cycle  ratio {cbase / med:4.2f}x")


if __name__ == "__main__":
    main()
