"""Soak: many control cycles on the in-process simulator's virtual clock, with injected faults.

Faults: ~1 % corrupted replies, ~1 % dropped replies, replies delayed past the timeout, a
servo that goes silent for 50 packets, one overheating alarm. Pass means: no unhandled
exception; every goal the simulator received is a sample of a plan or a stop command (the
servo's present position, written by the stop) and inside the servo's tick limits; no goal
step is faster than the joint's speed limit allows; every injected fault is counted by the
controller; after recoverable faults moves complete; after unrecoverable ones the servos
hold and the error names the servo (when one servo is at fault).

pytest runs a short variant; the long one is a script:

    python tests/soak/test_soak.py --cycles 100000 [--seed N]
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import gimbalctl
import simulator
from gimbalctl.errors import BusTimeoutError, GimbalError, PlanError, ServoAlarmError

SIM = Path(__file__).resolve().parents[2] / "config" / "sim.toml"
IDS = (1, 2, 3)


@dataclass
class SoakResult:
    """Counters of one soak run."""

    cycles: int = 0
    moves_completed: int = 0
    moves_aborted: int = 0
    refused_plans: int = 0
    faulted_replies: int = 0
    goals_checked: int = 0
    unsafe_goals: int = 0
    too_fast_steps: int = 0
    errors: Counter = field(default_factory=Counter)
    unnamed_single_servo_faults: int = 0
    not_held_after_fault: int = 0
    injected: dict = field(default_factory=dict)
    detected: Counter = field(default_factory=Counter)  # the driver's counters, summed
    recoveries: int = 0
    wall_s: float = 0.0
    virtual_s: float = 0.0


class _GoalAudit:
    """Checks every goal the simulator recorded against the plans and stops it may come from."""

    def __init__(self, g: gimbalctl.Gimbal, result: SoakResult) -> None:
        self.g, self.result = g, result
        self.max_step = (
            g.geometry.max_speeds / g.config.control.rate_hz * 4096 / (2 * np.pi) + 1.0
        )
        self.last: dict[int, int] = {}
        joints = g.config.joints  # the joint range through the tick formula
        ends = [[j.zero_tick + j.direction * a * 4096 / (2 * np.pi) for a in (j.min_angle,
                 j.max_angle)] for j in joints]
        self.lo = np.ceil(np.min(ends, axis=1) - 1e-9).astype(np.int64)
        self.hi = np.floor(np.max(ends, axis=1) + 1e-9).astype(np.int64)

    def check(self, planned: np.ndarray, holds: dict[int, set[int]]) -> None:
        recorder, lo, hi = self.g.simulator.recorder, self.lo, self.hi
        allowed = {
            sid: set(planned[:, k].tolist()) | holds.get(sid, set()) for k, sid in enumerate(IDS)
        }
        for record in recorder.goals:
            k = IDS.index(record.servo_id)
            self.result.goals_checked += 1
            ok = record.position in allowed[record.servo_id] and lo[k] <= record.position <= hi[k]
            self.result.unsafe_goals += not ok
            previous = self.last.get(record.servo_id)
            if previous is not None and abs(record.position - previous) > self.max_step[k]:
                self.result.too_fast_steps += 1
            self.last[record.servo_id] = record.position
        recorder.clear()


def design_ticks(config: gimbalctl.GimbalConfig, joints: np.ndarray) -> np.ndarray:
    """The tick formula (docs/conventions.md): zero_tick + direction · angle · 4096 / 2π
    (XM430-W350), rounded to the nearest tick, for joints (N, 3) rad: the truth for the
    goals, not ``servo_map.to_ticks``."""
    zero = np.array([j.zero_tick for j in config.joints])
    sign = np.array([j.direction for j in config.joints])
    return np.rint(zero + sign * np.asarray(joints) * 4096 / (2 * np.pi)).astype(np.int64)


def _random_target(rng: np.random.Generator) -> gimbalctl.Quaternion:
    ypr = rng.uniform([-160.0, -85.0, -60.0], [160.0, 85.0, 60.0])
    return gimbalctl.Quaternion.from_euler("ZYX", ypr, degrees=True)


def _recover(g: gimbalctl.Gimbal, exc: GimbalError, result: SoakResult) -> None:
    """What a robot script would do: after an alarm, cool the servo and reboot it (Shutdown
    clears only by reboot); then reconnect (clears a tripped Bus Watchdog), retrying a while."""
    if isinstance(exc, ServoAlarmError) and exc.servo_id is not None:
        g.simulator.servo(exc.servo_id).temperature = 35.0
        g.bus.reboot(exc.servo_id)
    for _ in range(50):
        if g._bus is not None:
            result.detected.update(vars(g.bus.stats))  # every failed attempt, moves or not
        g.close()
        try:
            g.connect()
        except GimbalError:
            g.clock.sleep(0.1)
            continue
        result.recoveries += 1
        return
    raise AssertionError(f"could not reconnect after {exc}")


def _holds_after_stop(g: gimbalctl.Gimbal) -> dict[int, set[int]]:
    """What a stop may have written: each servo's present position (it held there)."""
    return {sid: {g.simulator.servo(sid).present_position} for sid in IDS}


def _check_held(g: gimbalctl.Gimbal, result: SoakResult) -> None:
    before = [g.simulator.servo(i).present_position for i in IDS]
    g.clock.sleep(0.2)
    after = [g.simulator.servo(i).present_position for i in IDS]
    result.not_held_after_fault += before != after


def run_soak(cycles: int, seed: int = 1, record: Path | None = None) -> SoakResult:
    """Run moves between random orientations until ``cycles`` control steps have streamed
    (recorded into the MCAP file ``record`` when given)."""
    result = SoakResult()
    wall = time.perf_counter()
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
    recording = g.record(record) if record else contextlib.nullcontext()
    recording.__enter__()
    g.simulator.recorder.clear()
    faults = g.simulator.faults
    rules = {
        "corrupt": faults.corrupt_reply(rate=0.01),
        "drop": faults.drop_reply(rate=0.01),
        "delay": faults.delay_reply(0.006, rate=0.002),  # 6 ms: past the 4.1 ms timeout
    }
    # Two rules can fire on the same reply (dropped *and* corrupted): count the replies that
    # left the simulator faulted, which is what the driver can detect.
    on_reply = faults.on_reply

    def counting_on_reply(servo_id: int, pkt: bytes) -> tuple[bytes | None, float]:
        sent, delay = on_reply(servo_id, pkt)
        result.faulted_replies += sent != pkt or delay > 0
        return sent, delay

    faults.on_reply = counting_on_reply
    silent_at, overheat_at = cycles // 3, (2 * cycles) // 3
    audit = _GoalAudit(g, result)
    rng = np.random.default_rng(seed)

    def on_step(step: int, t: float, ticks: np.ndarray) -> None:
        result.cycles += 1
        if result.cycles == silent_at:
            faults.silence(2, packets=50)
            result.injected["silent_servo_packets"] = 50
        if result.cycles == overheat_at:
            faults.overheat(1)
            result.injected["overheat"] = 1

    while result.cycles < cycles:
        try:
            traj = g.plan([_random_target(rng)])
        except PlanError:  # e.g. the shortest arc leaves the yaw range: refused, nothing sent
            result.refused_plans += 1
            continue
        except GimbalError as exc:  # reading the start pose failed: nothing was sent
            result.errors[type(exc).__name__] += 1
            _recover(g, exc, result)
            continue
        planned = design_ticks(g.config, traj.joints)
        try:
            g.run(traj, on_step=on_step, step_ticks=True)
            result.moves_completed += 1
            audit.check(planned, {})
        except GimbalError as exc:
            result.moves_aborted += 1
            result.errors[type(exc).__name__] += 1
            single = isinstance(exc, BusTimeoutError | ServoAlarmError)
            result.unnamed_single_servo_faults += single and getattr(exc, "servo_id", None) is None
            _check_held(g, result)
            audit.check(planned, _holds_after_stop(g))
            _recover(g, exc, result)
    result.detected.update(vars(g.bus.stats))
    for name, rule in rules.items():
        result.injected[name] = rule.fired
    recording.__exit__(None, None, None)
    result.wall_s = time.perf_counter() - wall
    result.virtual_s = g.clock.now()
    g.close()
    return result


def _assert_passes(result: SoakResult, cycles: int) -> None:
    assert result.cycles >= cycles
    assert result.unsafe_goals == 0
    assert result.too_fast_steps == 0
    assert result.unnamed_single_servo_faults == 0
    assert result.not_held_after_fault == 0
    assert result.goals_checked >= 3 * cycles
    assert result.moves_completed > result.moves_aborted
    assert result.errors["ServoAlarmError"] == 1
    # Every fault is seen by the driver: a lost or late reply as a timeout, a corrupted one as
    # corrupt (or, when the flipped byte is the length, as a timeout); the silent servo adds
    # timeouts of its own.
    assert result.detected["timeouts"] + result.detected["corrupt"] >= result.faulted_replies
    assert result.faulted_replies >= max(result.injected[k] for k in ("drop", "delay", "corrupt"))


def test_short_soak_with_injected_faults():
    cycles = 6000
    result = run_soak(cycles, seed=7)
    assert result.injected["corrupt"] > 0 and result.injected["drop"] > 0
    _assert_passes(result, cycles)


def main() -> None:
    parser = argparse.ArgumentParser(description="gimbalctl soak on the simulated bus")
    parser.add_argument("--cycles", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--record", type=Path, metavar="FILE.mcap", help="record the soak")
    args = parser.parse_args()
    logging.disable(logging.ERROR)  # the driver logs each stop; the summary below counts them
    result = run_soak(args.cycles, args.seed, args.record)
    print(f"cycles run           {result.cycles}")
    print(
        f"moves                {result.moves_completed} completed, {result.moves_aborted} aborted, "
        f"{result.refused_plans} refused before sending"
    )
    print(f"faults injected      {result.injected}")
    print(f"faulted replies      {result.faulted_replies} (some carry two faults)")
    print(f"faults detected      {dict(result.detected)}")
    print(f"errors raised        {dict(result.errors)}")
    print(
        f"goals checked        {result.goals_checked}, unsafe {result.unsafe_goals}, "
        f"too fast {result.too_fast_steps}"
    )
    print(
        f"held after faults    {result.moves_aborted - result.not_held_after_fault}"
        f"/{result.moves_aborted}"
    )
    print(
        f"virtual time         {result.virtual_s:.1f} s in {result.wall_s:.1f} s wall "
        f"({result.cycles / result.wall_s:,.0f} cycles/s)"
    )
    _assert_passes(result, args.cycles)
    if args.record:
        _report_recording(args.record, result)
    print("PASS")


def _report_recording(path: Path, result: SoakResult) -> None:
    """Read the soak's recording back: one cycle per streamed step, one fault per abort."""
    rec = gimbalctl.read_recording(path)
    summary = gimbalctl.summarise_recording(rec)
    faults = sum(e["kind"] == "fault" for e in rec.events)
    minutes = (rec.t[-1] - rec.t[0]) / 60.0
    size = path.stat().st_size
    print(
        f"recording            {size / 1e6:.1f} MB for {minutes:.1f} min of loop time = "
        f"{size / 1e6 / minutes:.2f} MB/min; {len(rec.t)} cycles, {faults} faults, "
        f"{summary['dropped']} dropped, {summary['late_cycles']} late"
    )
    assert len(rec.t) == result.cycles and faults == result.moves_aborted
    assert summary["dropped"] == 0


if __name__ == "__main__":
    main()
