"""Simulator benchmark: the SDK cycle through the simulator versus a canned-reply stub, in one run.

Run from the repository root (about 15 s; do not run two benchmarks at once)::

    python tests/bench/simulator.py
    python tests/bench/simulator.py --rounds 40 --cycles 300

Workload: the control cycle's bus traffic on three XM430-W350 — ``GroupSyncWrite.txPacket()``
of Goal Position (4 bytes × 3) then ``GroupSyncRead.txRxPacket()`` (or ``.fastSyncRead()``) of
Present Position (4 bytes × 3), with the stock dynamixel-sdk. Goals change every cycle and never
repeat (extended position mode, a ramp), so every packet and every position is new: the
simulator's memo caches (repeated requests, a servo at rest) cannot help; this is its worst
case, not its typical one.

* *sim*: through :class:`simulator.InProcessPort` on a :class:`simulator.SimulatedBus`
  (virtual clock, wire timing, servos moving).
* *stub*: through the thinnest port that can satisfy the SDK: it ignores what is written and
  replays the status bytes the simulator produced for the same request (captured once), so the
  stub cycle is the SDK's own cost.

Every variant is checked first (the same positions come back), then timed in batches with GC
off; sim and stub alternate batch by batch for ``--rounds`` rounds. On a shared machine other
processes only ever add time, so the headline is the ratio of the best batches (as ``timeit``
advises); the median of the per-round ratios is printed beside it. Simulator cost per cycle =
sim − stub. Goal (issue 3): simulator cost ≤ SDK cost,
i.e. sim cycle ≤ 2 × stub cycle. Also reported: instruction packets handled per second by
``SimulatedBus.receive`` alone (a Sync Write and a Sync Read per cycle).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

# this script is itself called simulator.py: keep its folder off the path, put the checkout on
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parents[1]))
import dynamixel_sdk as sdk  # noqa: E402

import simulator  # noqa: E402

IDS = (1, 2, 3)
GOAL, PRESENT = 116, 132


class CannedPort:
    """A PortHandler look-alike that answers every Sync Read with the same captured bytes."""

    def __init__(self, replies: dict[int, bytes]) -> None:
        self.replies = replies  # instruction code -> status bytes
        self.is_open = True
        self.is_using = False
        self.baudrate = 1_000_000
        self.tx_time_per_byte = 0.01
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.rx = bytearray()
        self.now = 0.0

    def clearPort(self) -> None:
        self.rx.clear()

    def writePort(self, packet) -> int:
        reply = self.replies.get(packet[7])
        if reply:
            self.rx += reply
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out = bytes(self.rx[:length])
        del self.rx[:length]
        return out

    def getBytesAvailable(self) -> int:
        return len(self.rx)

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.now
        self.packet_timeout = self.tx_time_per_byte * packet_length + 34.0

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self.packet_start_time = self.now
        self.packet_timeout = msec

    def isPacketTimeout(self) -> bool:
        self.now += 1.0  # nothing ever waits here: every reply is already buffered
        return self.now - self.packet_start_time > self.packet_timeout

    def getCurrentTime(self) -> float:
        return self.now

    def getBaudRate(self) -> int:
        return self.baudrate


def make_sim() -> tuple[simulator.SimulatedBus, simulator.InProcessPort]:
    bus = simulator.SimulatedBus({i: "XM430-W350" for i in IDS}, baudrate=1_000_000)
    port = simulator.InProcessPort(bus)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    for i in IDS:
        ph.write1ByteTxRx(port, i, 9, 0)  # Return Delay Time 0, as gimbalctl configures it
        ph.write1ByteTxRx(port, i, 11, 4)  # extended position: goals may grow without bound
        ph.write4ByteTxRx(port, i, 112, 300)  # Profile Velocity: the servos really move
        ph.write1ByteTxRx(port, i, 64, 1)
    return bus, port


def make_cycle(port, fast: bool) -> tuple[Callable[[], list[int]], sdk.GroupSyncWrite]:
    ph = sdk.PacketHandler(2.0)
    gw = sdk.GroupSyncWrite(port, ph, GOAL, 4)
    gr = sdk.GroupSyncRead(port, ph, PRESENT, 4)
    for i in IDS:
        gw.addParam(i, [0, 8, 0, 0])
        gr.addParam(i)
    state = {"k": 0}

    def cycle() -> list[int]:
        k = state["k"] = state["k"] + 1
        goal = 2048 + 3 * k  # never the same goal or position twice: no cache can help
        data = list(goal.to_bytes(4, "little"))
        for i in IDS:
            gw.changeParam(i, data)
        gw.txPacket()
        result = gr.fastSyncRead() if fast else gr.txRxPacket()
        if result != sdk.COMM_SUCCESS:
            raise RuntimeError(f"cycle failed: {result}")
        return [gr.getData(i, PRESENT, 4) for i in IDS]

    return cycle, gw


def capture(bus: simulator.SimulatedBus, fast: bool) -> bytes:
    """The status bytes the simulator sends for one Sync Read (or Fast Sync Read) of 3."""
    inst = 0x8A if fast else 0x82
    from simulator.framing import instruction2  # the simulator's own builder, bench-side only

    pkt = instruction2(0xFE, inst, bytes([PRESENT, 0, 4, 0, *IDS]))
    return bus.exchange(pkt)


def timed(fn: Callable[[], object], n: int) -> float:
    """Seconds per call of ``fn`` over ``n`` calls, GC off."""
    gc.disable()
    try:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t0) / n
    finally:
        gc.enable()


def bench_receive(n: int) -> float:
    """Instruction packets per second through ``SimulatedBus.receive`` alone."""
    from simulator.framing import instruction2

    bus, _ = make_sim()
    bus.recorder.enabled = False
    sw = [instruction2(0xFE, 0x83, bytes([GOAL, 0, 4, 0]) + b"".join(
        bytes([i]) + (2048 + k).to_bytes(4, "little") for i in IDS)) for k in range(50)]
    sr = instruction2(0xFE, 0x82, bytes([PRESENT, 0, 4, 0, *IDS]))
    clock = bus.clock
    state = {"k": 0}

    def two() -> None:
        k = state["k"] = (state["k"] + 1) % 50
        t = clock.now()
        bus.receive(sw[k], t, t + 29e-5)
        clock.advance(1e-3)
        t = clock.now()
        bus.receive(sr, t, t + 17e-5)
        clock.advance(1e-3)

    per = min(timed(two, n // 10) for _ in range(10))
    return 2.0 / per


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--cycles", type=int, default=500, help="cycles per timed batch")
    args = ap.parse_args()
    print(f"python {sys.version.split()[0]}, dynamixel-sdk cycle: Sync Write + Sync Read x3")
    for fast in (False, True):
        bus, port = make_sim()
        bus.recorder.enabled = False
        sim_cycle, _ = make_cycle(port, fast)
        stub = CannedPort({0x8A if fast else 0x82: capture(bus, fast)})
        stub_cycle, _ = make_cycle(stub, fast)
        # check: both paths return the positions the simulated servos report
        positions = sim_cycle()
        expected = [bus.servo(i).present_position for i in IDS]  # a little later: still moving
        if any(abs(p - e) > 3 for p, e in zip(positions, expected, strict=True)):
            raise SystemExit(f"sim check failed: {positions} vs {expected}")
        canned = stub_cycle()
        if len(canned) != 3:
            raise SystemExit("stub check failed")
        sims, stubs, ratios = [], [], []
        for r in range(args.rounds):
            pair = [("sim", sim_cycle), ("stub", stub_cycle)]
            if r % 2:
                pair.reverse()
            got = {name: timed(fn, args.cycles) for name, fn in pair}
            sims.append(got["sim"])
            stubs.append(got["stub"])
            ratios.append(got["sim"] / got["stub"])
        sim_t, stub_t = min(sims), min(stubs)
        ratio = sim_t / stub_t
        label = "Fast Sync Read" if fast else "Sync Read"
        verdict = "meets" if ratio <= 2.0 else "MISSES"
        print(f"{label:>15}: sim {sim_t * 1e6:6.1f} us/cycle, stub (the SDK alone) "
              f"{stub_t * 1e6:6.1f} us/cycle (best batches); sim/stub = {ratio:4.2f} "
              f"(median of per-round ratios {statistics.median(ratios):4.2f}) -> simulator "
              f"cost = {ratio - 1.0:4.2f} x the SDK's ({verdict} the goal sim/stub <= 2.0)")
    rate = bench_receive(args.cycles * 2)
    print(f"SimulatedBus.receive alone: {rate:,.0f} instruction packets/s "
          "(Sync Write 29 B + Sync Read 17 B with 3 replies)")


if __name__ == "__main__":
    main()
