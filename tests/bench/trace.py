"""Record 70 seeded SDK sessions against the in-process simulator, for refactoring checks.

Each session is a random mix of stock ``dynamixel-sdk`` calls (Ping, Read, Write, Sync Write,
Sync Read, Fast Sync Read, Bulk Read/Write, Reg Write / Action, Reboot, Factory Reset) on a
Protocol 2.0 or 1.0 bus, some with injected faults. Every byte written and read, with the
virtual time, and every servo's final control table go into one text trace; its SHA-256 is
printed. Run it before and after a change that must not change behaviour, and compare::

    python tests/bench/trace.py --out before.txt    # on the old tree
    python tests/bench/trace.py --out after.txt     # on the new tree
    cmp before.txt after.txt

``--gimbal`` adds one session through the public gimbalctl API (planner, control cycle,
driver).

It uses only the simulator's public API and the SDK, so it survives moves inside either.
"""

from __future__ import annotations

import argparse
import hashlib
import random
import sys
from pathlib import Path
from typing import Any

# tests/bench/simulator.py would shadow the package: keep this folder off the path
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parents[1]))
import dynamixel_sdk as sdk  # noqa: E402

import simulator  # noqa: E402

SESSIONS = 70


class TracingPort(simulator.InProcessPort):
    """An InProcessPort that logs every write and read with the bus's virtual time."""

    def __init__(self, bus: simulator.SimulatedBus, log: list[str]) -> None:
        super().__init__(bus)
        self._log = log
        self._bus = bus

    def writePort(self, packet: Any) -> int:
        self._log.append(f"{self._bus.clock.now():.9f} W {bytes(packet).hex()}")
        return super().writePort(packet)

    def readPort(self, length: int) -> bytes:
        data = super().readPort(length)
        if data:
            self._log.append(f"{self._bus.clock.now():.9f} R {bytes(data).hex()}")
        return data


def _p2_step(rng: random.Random, ph: Any, port: Any, ids: list[int], log: list[str]) -> None:
    op = rng.randrange(11)
    sid = rng.choice([*ids, 99, 254])
    if op == 0:
        log.append(f"ping {ph.ping(port, sid)}")
    elif op == 1:
        addr, size = rng.choice([(132, 4), (146, 1), (144, 2), (70, 1), (64, 1), (11, 1)])
        fn = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
        log.append(f"read {addr} {fn(port, sid, addr)}")
    elif op == 2:
        addr, size, value = rng.choice([(64, 1, rng.randrange(2)), (116, 4, rng.randrange(4096)),
                                        (112, 4, rng.randrange(300)), (98, 1, 10),
                                        (11, 1, 3), (9, 1, rng.randrange(255))])
        fn = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
        log.append(f"write {addr} {fn(port, sid, addr, value)}")
    elif op == 3:
        gsw = sdk.GroupSyncWrite(port, ph, 116, 4)
        for i in ids:
            gsw.addParam(i, list(rng.randrange(4096).to_bytes(4, "little")))
        log.append(f"syncwrite {gsw.txPacket()}")
    elif op in (4, 5):
        gsr = sdk.GroupSyncRead(port, ph, 132, 4)
        for i in ids:
            gsr.addParam(i)
        res = gsr.fastSyncRead() if op == 5 else gsr.txRxPacket()
        vals = [gsr.getData(i, 132, 4) if gsr.isAvailable(i, 132, 4) else None for i in ids]
        log.append(f"syncread{op} {res} {vals}")
    elif op == 6:
        gbr = sdk.GroupBulkRead(port, ph)
        for i in ids:
            gbr.addParam(i, 132, 4)
        res = gbr.txRxPacket()
        vals = [gbr.getData(i, 132, 4) if gbr.isAvailable(i, 132, 4) else None for i in ids]
        log.append(f"bulkread {res} {vals}")
    elif op == 7:
        gbw = sdk.GroupBulkWrite(port, ph)
        for i in ids:
            gbw.addParam(i, 64, 1, [1])
        log.append(f"bulkwrite {gbw.txPacket()}")
    elif op == 8:
        log.append(f"regwrite {ph.regWriteTxRx(port, sid, 116, 4, [0, 8, 0, 0])}")
        log.append(f"action {ph.action(port, 254)}")
    elif op == 9:
        log.append(f"reboot {ph.reboot(port, sid)}")
    else:
        log.append(f"factory {ph.factoryReset(port, sid, 0x02)}")


def _p1_step(rng: random.Random, ph: Any, port: Any, ids: list[int], log: list[str]) -> None:
    op = rng.randrange(5)
    sid = rng.choice([*ids, 99, 254])
    if op == 0:
        log.append(f"ping {ph.ping(port, sid)}")
    elif op == 1:
        log.append(f"read {ph.read2ByteTxRx(port, sid, 36)}")
    elif op == 2:
        log.append(f"write {ph.write1ByteTxRx(port, sid, 24, rng.randrange(2))}")
    elif op == 3:
        gsw = sdk.GroupSyncWrite(port, ph, 30, 2)
        for i in ids:
            gsw.addParam(i, list(rng.randrange(1024).to_bytes(2, "little")))
        log.append(f"syncwrite {gsw.txPacket()}")
    else:
        log.append(f"write2 {ph.write2ByteTxRx(port, sid, 30, rng.randrange(1024))}")


def session(seed: int) -> list[str]:
    """One seeded session's log lines."""
    rng = random.Random(seed)
    log: list[str] = [f"# session {seed}"]
    protocol1 = seed % 7 == 6
    ids = [1, 2, 3]
    model = "AX-12A" if protocol1 else rng.choice(["XM430-W350", "XL430-W250"])
    bus = simulator.SimulatedBus({i: model for i in ids}, protocol=1.0 if protocol1 else 2.0,
                                 seed=seed)
    if seed % 5 == 1:
        bus.faults.drop_reply(rate=0.1)
    if seed % 5 == 2:
        bus.faults.corrupt_reply(rate=0.1)
    if seed % 5 == 3:
        bus.faults.set_absent(2)
    port = TracingPort(bus, log)
    port.openPort()
    port.setBaudRate(bus.baudrate)
    ph = sdk.PacketHandler(1.0 if protocol1 else 2.0)
    step = _p1_step if protocol1 else _p2_step
    for _ in range(60):
        try:
            step(rng, ph, port, ids, log)
        except (IndexError, KeyError, TypeError) as exc:  # the SDK's own bugs on bad replies
            log.append(f"sdk raised {type(exc).__name__}")
        bus.clock.advance(rng.choice([0.0, 0.001, 0.01, 0.2]))
    for servo in bus.servos:
        log.append(f"servo {servo.id} t={servo.t:.9f} pos={servo.present_position} "
                   f"mem={bytes(servo.mem).hex()}")
    return log


def gimbal_session() -> list[str]:
    """The public gimbalctl API on the built-in simulator: a tour, a look-at, faults, status."""
    import gimbalctl  # only here: the SDK sessions above must not depend on gimbalctl

    root = _HERE.parents[1]
    log: list[str] = ["# gimbal session"]
    clock = simulator.VirtualClock()
    with gimbalctl.open(root / "config" / "sim.toml", clock=clock) as g:
        sim = g.simulator
        tour = [gimbalctl.Waypoint(gimbalctl.Quaternion.from_euler("ZYX", a, degrees=True))
                for a in ([30, 10, 0], [-40, -20, 5], [0, 60, -10], [90, 0, 0])]
        for smooth in (False, True):
            report = g.follow(tour, smooth=smooth)
            log.append(f"follow {report}")
        log.append(f"look_at {g.look_at([1.0, 1.0, -0.5])}")
        log.append(f"status {g.status().as_dict()}")
        sim.faults.drop_reply(nth=3)
        try:
            g.move_to(gimbalctl.Quaternion.from_euler("ZYX", [10, 5, 0], degrees=True))
        except gimbalctl.GimbalError as exc:
            log.append(f"fault {type(exc).__name__}: {exc}")
        log.append(f"home {g.home()}")
        log.append(f"status {g.status().as_dict()}")
        for rec in sim.recorder.instructions:
            log.append(f"{rec.t:.9f} {rec.servo_id} {rec.instruction} {rec.params.hex()} {rec.ok}")
    return log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", help="write the trace here")
    parser.add_argument("--gimbal", action="store_true",
                        help="add a session through the public gimbalctl API")
    args = parser.parse_args()
    lines = [line for seed in range(SESSIONS) for line in session(seed)]
    if args.gimbal:
        lines += gimbal_session()
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    print(f"{SESSIONS} sessions, {text.count(chr(10))} lines, "
          f"sha256 {hashlib.sha256(text.encode()).hexdigest()}")


if __name__ == "__main__":
    main()
