"""What ``report`` says about a run agrees with the command that ran it: late cycles as the
control cycle counts them (on a virtual clock whose pacing sleeps overshoot where the test
says), a normal stop as an event and not a fault, every time in seconds since the first cycle,
and crowded retarget marks merged into bands a reader can see."""

import sys

import numpy as np
import pytest

import gimbalctl
import simulator
from gimbalctl.cli.plotting import Marks

PERIOD = 0.01  # config/sim.toml: 100 Hz


class LateClock(simulator.VirtualClock):
    """A virtual clock on which the control cycle's ``k``-th pacing sleep lasts
    ``overshoot[k]`` control periods longer than asked."""

    __slots__ = ("calls", "overshoot")

    def __init__(self, overshoot):
        super().__init__()
        self.overshoot, self.calls = dict(overshoot), 0

    def sleep(self, seconds):
        if sys._getframe(1).f_code.co_name == "_pace":
            self.calls += 1
            seconds += self.overshoot.get(self.calls, 0.0) * PERIOD
        super().sleep(seconds)


SCENARIOS = {  # name: (pacing sleeps that overshoot, cycles whose work overruns, late)
    # the case of issue 24 ("1 late" from demo, "0 late" from report): a cycle 0.9 of a period
    # late (on time), whose work then takes 1.2 periods: the next starts 1.1 periods after it
    # was due, but only 1.4 periods after the one before started (the old report's rule: > 2)
    "late by the schedule, not by the interval": ({40: 0.9}, {40: 1.2}, 1),
    "a stall of three periods": ({60: 3.0}, {}, 1),
    "a sleep overshooting by 1.1 periods": ({50: 1.1}, {}, 1),
    "a drift of 0.9 periods every cycle": ({k: 0.9 for k in range(20, 80)}, {}, 0),
    # after a late cycle the schedule starts from it: the second overrun in a row is 0.5 late
    "work of 1.5 periods twice in a row, then 2.5": ({}, {30: 1.5, 31: 1.5, 90: 2.5}, 2),
}


@pytest.mark.parametrize("name", SCENARIOS)
def test_late_cycles_in_the_report_are_those_the_move_reported(tmp_path, name):
    overshoot, work, expected = SCENARIOS[name]
    path = tmp_path / "late.mcap"
    clock = LateClock(overshoot)

    def on_step(step, t, joints):  # runs inside the cycle: its work takes this long
        clock.sleep(work.get(step, 0.0) * PERIOD)

    with gimbalctl.open(gimbalctl.find_config("sim"), clock=clock) as g:
        target = gimbalctl.Quaternion.from_euler("ZYX", [40, 10, 0], degrees=True)
        traj = g.plan([gimbalctl.Waypoint(target, duration=2.0)])
        with g.record(path):
            report = g.run(traj, on_step=on_step)
    assert report.late_steps == expected  # what the command prints, by construction
    rec = gimbalctl.read_recording(path)
    assert gimbalctl.summarise_recording(rec)["late_cycles"] == report.late_steps
    if name.startswith("late by the schedule"):  # the rule the report used to have misses it
        assert (np.diff(rec.t) <= 2 * PERIOD + 1e-9).all()


def test_late_cycles_of_a_live_session_are_the_cycles_count(tmp_path):
    path = tmp_path / "live.mcap"
    clock = LateClock({50: 1.5, 120: 0.95, 121: 1.05, 200: 4.0})
    with gimbalctl.open(gimbalctl.find_config("sim"), clock=clock) as g:
        before = g.cycle.late_cycles
        with g.record(path), g.live(thread=False) as live:
            live.set_target((30.0, -10.0, 0.0), degrees=True)
            for _ in range(250):
                live.step()
        late = g.cycle.late_cycles - before
    assert late >= 3
    assert gimbalctl.summarise_recording(gimbalctl.read_recording(path))["late_cycles"] == late


def test_a_stop_is_an_event_and_times_count_from_the_first_cycle(sim, tmp_path, capsys):
    from gimbalctl.cli import main

    path = tmp_path / "live.mcap"
    sim.clock.sleep(1000.0)  # a loop clock far from zero, as after an hour of uptime
    with sim.record(path), sim.live(thread=False) as live:
        live.set_target((20.0, 0.0, 0.0), degrees=True)
        for _ in range(100):
            live.step()
        live.stop()
        for _ in range(60):
            live.step()
    rec = gimbalctl.read_recording(path)
    summary = gimbalctl.summarise_recording(rec)
    stops = [e for e in rec.events if e["kind"] == "stop"]
    assert stops and summary["faults"] == {"count": 0, "listed": []}
    assert summary["stops"]["count"] == len(stops)
    assert summary["t0_s"] == pytest.approx(rec.t[0]) and rec.t[0] > 1000.0
    assert summary["duration_s"] == pytest.approx(rec.t[-1] - rec.t[0], abs=1e-4)
    first_stop = summary["stops"]["listed"][0]["t_s"]
    assert first_stop == pytest.approx(stops[0]["t"] - rec.t[0], abs=1e-4)
    assert 0.0 <= first_stop <= summary["duration_s"]
    assert main(["report", str(path)]) == 0
    out = capsys.readouterr().out
    assert "faults       none" in out and f"t = {first_stop:8.3f} s  stop: " in out


def test_a_fault_is_a_fault_and_is_on_the_disk_at_once(sim, tmp_path):
    from gimbalctl.recording import GimbalInfo, Recorder
    from gimbalctl.telemetry import CycleSample, Event

    info = GimbalInfo(sim.geometry, sim.config.servo_ids, 100.0)
    path = tmp_path / "fault.mcap"
    recorder = Recorder(path, info, flush_s=3600.0)  # no periodic wake: only the fault's
    for i in range(30):
        recorder.on_cycle(CycleSample(i * 0.01, np.zeros(3), np.full(3, 2048), None, "move"))
    recorder.on_event(Event(0.3, "fault", "servo ID 1: overheating", {"servo_id": 1}))
    deadline = 50.0
    import time

    start = time.monotonic()
    while recorder.flushes < 1 and time.monotonic() - start < deadline:
        time.sleep(0.01)
    assert recorder.flushes >= 1
    copy = tmp_path / "as-a-crash-leaves-it.mcap"
    copy.write_bytes(path.read_bytes())  # the file as a kill -9 now would leave it
    rec = gimbalctl.read_recording(copy)
    recorder.close()
    assert len(rec.t) == 30 and not rec.complete
    assert [e["kind"] for e in rec.events] == ["fault"]
    summary = gimbalctl.summarise_recording(rec)
    assert summary["faults"]["count"] == 1 and summary["faults"]["listed"][0]["t_s"] == 0.3


def test_crowded_marks_merge_into_bands_and_lone_ones_stay_lines():
    marks = Marks()
    for k in range(264):  # track at 50 Hz for 5.28 s: a retarget every 20 ms
        marks.add(1.0 + 0.02 * k)
    marks.add(9.0)  # one lone waypoint later
    bands = marks.merged(span=10.0)
    assert bands == [[1.0, pytest.approx(1.0 + 0.02 * 263)], [9.0, 9.0]]
    many = Marks()
    for k in range(100_000):  # an hour-long session's worth: memory stays bounded
        many.add(0.037 * k + (k % 7) * 1e-3)
    assert len(many.bands) <= 4096
    assert many.merged(span=3700.0)[0][0] == 0.0
