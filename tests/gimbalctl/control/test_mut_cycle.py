"""The control cycle's bookkeeping around its sources (issue 26: these survived mutation of
``control/cycle.py``): the target generation, the camera-cap event's text, a refused join's
report, the hold after a move starting from rest, and a planned move played from its first
sample.

Truth: docs/live.md and docs/control.md (a retarget counts one generation; a camera rate
above the cap is scaled to it and says so; a planned move that cannot be joined is ended
with its error and the motion goes on; the hold after a move starts at rest at the final
pose; outside live control a move starts at rest where it begins), the simulator's accepted
goals by docs/conventions.md's tick formula, the virtual clock.
"""

from __future__ import annotations

import logging
import math
import re
import threading

import numpy as np
import pytest

import gimbalctl
from gimbalctl.control import sources
from gimbalctl.errors import LimitError

from .conftest import with_joint_limits

Q = gimbalctl.Quaternion
TICKS_PER_RAD = 4096 / (2 * math.pi)
SYNC_WRITE = 0x83  # Protocol 2.0 instruction (docs/dynamixel.md §2.4)


def test_the_generation_counts_each_target_once_and_nothing_else(gimbal):
    """docs/live.md: ``generation`` counts the targets accepted. Three targets: 1, 2, 3 after
    each; a rate and a stop leave it. Catches a generation counted down or by two."""
    with gimbal.live(thread=False) as live:
        assert live.generation == 0
        for n, yaw in enumerate((10.0, 20.0, 30.0), start=1):
            live.set_target((yaw, 0.0, 0.0), degrees=True)
            assert live.generation == n
        live.set_rate((0.0, 0.0, 10.0), frame="base", degrees=True)
        live.stop()
        assert live.generation == 3


def test_a_camera_rate_above_the_cap_says_it_was_scaled_to_the_cap(gimbal, recorder):
    """config/sim.toml caps the camera at 120 °/s: a rate of 200 °/s is followed at the cap,
    with a "limit" event "camera rate 200.0 deg/s scaled to the cap 120.0 deg/s"."""
    with gimbal.live(thread=False) as live:
        live.set_rate((0.0, 0.0, 200.0), frame="base", degrees=True)
        live.step()
    limit = [e for e in recorder.events if e.kind == "limit"]
    assert [e.text for e in limit] == ["camera rate 200.0 deg/s scaled to the cap 120.0 deg/s"]


def test_a_planned_move_that_cannot_be_joined_ends_with_its_error_and_the_rate_goes_on(
    gimbal, monkeypatch
):
    """A plan posted while a rate turns the gimbal, whose join is refused (LimitError, as
    :func:`~gimbalctl.control.join.join_path` raises when no join keeps the limits): the move
    is done, stopped, its error kept and its report's ``fault`` that error's text; the rate
    goes on, the loop has no fault. Catches a report that loses the refusal's text."""
    refusal = LimitError("cannot join the planned move from the present motion: (test)")

    def refuse(*args, **kwargs):
        raise refusal

    with gimbal.live(thread=False) as live:
        for _ in range(10):
            live.set_rate((0.0, 0.0, 30.0), frame="base", degrees=True)
            live.step()
        move = gimbal.cycle.planned(gimbal.plan([Q.from_euler("ZYX", [40, 0, 0], degrees=True)]))
        monkeypatch.setattr(sources, "join_path", refuse)
        gimbal.cycle.post("planned", move)
        live.step()
        state = live.state()
    assert move.done and move.error is refusal
    assert move.report.stopped and move.report.fault == str(refusal)
    assert state.fault is None and state.mode == "rate" and state.moving


def test_the_hold_after_a_move_starts_from_rest_under_a_low_jerk_limit(open_config):
    """Jerk limits of 3600 °/s³ (62.8 rad/s³: 0.63 rad/s² a period at 100 Hz): a move played
    to its end, then 20 cycles of the hold and a new target, with no fault: the hold's jerk
    is checked from rest (docs/control.md), as it is. Catches the hold started from another
    acceleration (the guard then refuses its first cycle)."""
    g = open_config(with_joint_limits(max_jerk_deg_s3=3600.0))
    with g.live(thread=False) as live:
        move = g.cycle.planned(g.plan([Q.from_euler("ZYX", [30, 10, -10], degrees=True)]))
        g.cycle.post("planned", move)
        while not move.done:
            live.step()
        assert move.error is None and not move.report.stopped
        for _ in range(20):
            live.step()
        live.set_target((0.0, 0.0, 0.0), degrees=True)
        assert live.wait(10.0)
        assert live.state().fault is None


def test_a_move_outside_live_control_starts_at_rest_at_its_first_sample(open_config):
    """Accelerations of 10⁵ °/s² and jerks of 10⁸ °/s³: a plan's second sample is ticks from
    its first. Outside live control the move starts at rest where it begins: it is played as
    it is (not joined), its first goal on the bus is its first sample's ticks. Catches the
    session started at another sample (the move is then joined from there)."""
    g = open_config(with_joint_limits(max_accel_deg_s2=1e5, max_jerk_deg_s3=1e8))
    traj = g.plan([Q.from_euler("ZYX", [60, 20, -20], degrees=True)])
    first = np.round(2048 + traj.joints[0] * TICKS_PER_RAD)
    second = np.round(2048 + traj.joints[1] * TICKS_PER_RAD)
    assert np.max(np.abs(second - first)) > 1  # a case to tell
    g.simulator.recorder.goals.clear()
    report = g.run(traj)
    assert not report.joined and not report.stopped and report.fault is None
    goals = [r for r in g.simulator.recorder.goals if r.instruction == SYNC_WRITE]
    assert [r.position for r in goals[:3]] == first.astype(int).tolist()


def test_a_second_ctrl_c_while_braking_holds_in_place_and_says_so(gimbal, caplog):
    """``play``: Ctrl-C brakes to rest; a second Ctrl-C stops at once. The first at step 40 of
    a move, the second two cycles into the braking: the servos are told to hold, the warning
    says the braking was cut short by Ctrl-C (a KeyboardInterrupt has no text of its own),
    and the first interrupt is re-raised."""
    traj = gimbal.plan([Q.from_euler("ZYX", [150, 0, 0], degrees=True)])

    class SecondCtrlC:
        braking = 0

        def on_event(self, event):
            if event.kind == "stop":
                self.braking = 1

        def on_cycle(self, sample):
            if self.braking:
                self.braking += 1
                if self.braking == 3:
                    raise KeyboardInterrupt

        def on_health(self, t, health):
            pass

    second = SecondCtrlC()
    gimbal.telemetry.subscribe(second)

    def interrupt(step, t, ticks):
        if step == 40:
            raise KeyboardInterrupt

    with (
        caplog.at_level(logging.WARNING, logger="gimbalctl"),
        pytest.raises(KeyboardInterrupt, match=r"^$"),
    ):
        gimbal.run(traj, on_step=interrupt)
    assert second.braking == 3
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert "braking after Ctrl-C cut short (Ctrl-C); holding in place" in warnings


def test_late_cycles_are_warned_about_with_their_share_at_the_end_of_the_session(gimbal, caplog):
    """Ten cycles of a session each started 50 ms after it was due (the clock jumped): at
    the end of the session one warning counts them and their share of the session's cycles
    (live control's close adds its own), "10 of N control cycles (P %) started more than one
    period late: the host or the bus cannot keep 100 Hz", P = 100 x 10 / N to 0.1."""
    with caplog.at_level(logging.WARNING, logger="gimbalctl"), gimbal.live(thread=False) as live:
        for _ in range(10):
            gimbal.clock.sleep(0.05)
            live.step()
    (warning,) = [r.getMessage() for r in caplog.records if "late" in r.getMessage()]
    n = int(re.match(r"10 of (\d+) control cycles", warning).group(1))
    assert n >= 10
    assert warning == (
        f"10 of {n} control cycles ({100 * 10 / n:.1f} %) started more than one period late: "
        "the host or the bus cannot keep 100 Hz"
    )


def test_a_planned_moves_cycles_inside_live_control_are_published_as_the_moves(gimbal, recorder):
    """docs/recording.md: inside live control its cycles are published with source "live",
    a planned move's with "move". A target, then a planned move, then a target: "live",
    "move" for every sample of the plan, "live" again."""
    traj = gimbal.plan([Q.from_euler("ZYX", [20, 0, 0], degrees=True)], start=[0.0, 0.0, 0.0])
    with gimbal.live(thread=False) as live:
        live.step()
        before = len(recorder.cycles)
        move = gimbal.cycle.planned(traj)
        gimbal.cycle.post("planned", move)
        while not move.done:
            live.step()
        during = len(recorder.cycles)
        live.set_target((0.0, 0.0, 0.0), degrees=True)
        live.step()
    sources = [c.source for c in recorder.cycles]
    assert set(sources[:before]) == {"live"}
    assert set(sources[before:during]) == {"move"} and during - before >= len(traj.t)
    assert set(sources[during:]) == {"live"}


def test_a_move_that_ended_is_no_longer_the_cycles_and_its_end_is_stamped(gimbal, recorder):
    """After a planned move ended at its goal the cycle has no move (a later fault is not
    reported as during it), and its ``move_end`` event is stamped with the clock's time of
    that cycle, like every event."""
    report = gimbal.run(gimbal.plan([Q.from_euler("ZYX", [15, 5, 0], degrees=True)]))
    assert not report.stopped and gimbal.cycle.move is None
    (end,) = [e for e in recorder.events if e.kind == "move_end"]
    assert isinstance(end.t, float)
    assert min(abs(c.t - end.t) for c in recorder.cycles) < 0.011  # (its cycle's time)


def test_a_limit_event_is_stamped_with_the_cycles_time(gimbal, recorder):
    """A rate into the yaw range's end: the "limit" event carries the clock time of its
    cycle."""
    with gimbal.live(thread=False) as live:
        for _ in range(400):
            live.set_rate((0.0, 0.0, 90.0), frame="base", degrees=True)
            live.step()
            if "limit" in recorder.kinds():
                break
    (limit, *_) = [e for e in recorder.events if e.kind == "limit"]
    assert isinstance(limit.t, float)
    assert min(abs(c.t - limit.t) for c in recorder.cycles) < 0.011  # (its cycle's time)


def test_the_cycles_thread_ends_with_live_control(gimbal):
    """live(thread=True) runs the cycles in a thread named "gimbalctl-cycle"; leaving the
    block ends it (joined, not left running)."""

    def cycle_threads():
        return [t for t in threading.enumerate() if t.name == "gimbalctl-cycle" and t.is_alive()]

    with gimbal.live(thread=True):
        assert len(cycle_threads()) == 1
    assert cycle_threads() == []
