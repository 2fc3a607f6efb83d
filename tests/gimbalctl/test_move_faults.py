"""Faults from the simulator surface as our exceptions with the servo ID, and stop the gimbal.

Faults are injected into the in-process simulator (its own fault API) at a chosen control
step through the controller's step callback; everything runs on the virtual clock.
"""

from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator

SIM = Path(__file__).resolve().parents[2] / "config" / "sim.toml"
IDS = (1, 2, 3)
TARGET = np.radians([60.0, -30.0, 20.0])


def open_sim(connect=True):
    return gimbalctl.open(SIM, clock=simulator.VirtualClock(), connect=connect)


def design_ticks(config, joints):
    """The tick formula (docs/conventions.md): zero_tick + direction · angle · 4096 / 2π
    (XM430-W350), rounded to the nearest tick, for joints (N, 3) rad: the truth for the
    goals, not ``servo_map.to_ticks``."""
    zero = np.array([j.zero_tick for j in config.joints])
    sign = np.array([j.direction for j in config.joints])
    return np.rint(zero + sign * np.asarray(joints) * 4096 / (2 * np.pi)).astype(np.int64)


def at_step(n, action):
    def on_step(step, t, ticks):
        if step == n:
            action()

    return on_step


def assert_held(g, ids=IDS, seconds=1.0):
    """Servos do not move on by themselves after the stop (virtual time passes)."""
    before = {i: g.simulator.servo(i).present_position for i in ids}
    g.clock.sleep(seconds)
    after = {i: g.simulator.servo(i).present_position for i in ids}
    assert after == before
    assert not any(g.simulator.servo(i).moving for i in ids)


def test_absent_servo_at_connect_names_it():
    g = open_sim(connect=False)
    g.simulator.faults.set_absent(2)
    with pytest.raises(
        gimbalctl.BusTimeoutError, match="servo ID 2: ping: no status packet"
    ) as info:
        g.connect()
    assert info.value.servo_id == 2


def test_wrong_model_number_at_connect_names_the_servo_and_both_models():
    g = open_sim(connect=False)
    g.simulator.servo(3).poke(0, 2, 1060)  # Model Number of an XL430-W250
    with pytest.raises(
        gimbalctl.ModelMismatchError, match=r"servo ID 3: .*1060 \(XL430-W250\)"
    ) as info:
        g.connect()
    assert info.value.servo_id == 3
    assert "XL430-W250" in str(info.value) and "XM430-W350" in str(info.value)


def test_dropped_and_corrupted_replies_are_retried_and_the_move_completes():
    with open_sim() as g:
        g.simulator.faults.drop_reply(nth=5)
        g.simulator.faults.corrupt_reply(nth=12)
        report = g.move_to(TARGET)
        assert not report.stopped
        assert report.bus["retries"] >= 2  # one for the lost reply, one for the corrupt one


def test_a_servo_that_goes_silent_mid_move_stops_the_gimbal_and_is_named():
    with open_sim() as g:
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", TARGET)])
        with pytest.raises(
            gimbalctl.BusTimeoutError, match="servo ID 2: read Present Position"
        ) as info:
            g.run(traj, on_step=at_step(20, lambda: g.simulator.faults.silence(2)), step_ticks=True)
        assert info.value.servo_id == 2
        assert any("at step" in note for note in info.value.__notes__)
        assert_held(g, ids=(1, 3))


def test_persistent_corruption_is_reported_after_bounded_retries():
    with open_sim() as g:
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", TARGET)])
        corrupt = lambda: g.simulator.faults.corrupt_reply(rate=1.0)  # noqa: E731
        with pytest.raises(gimbalctl.CorruptReplyError, match="incorrect status packet"):
            g.run(traj, on_step=at_step(10, corrupt), step_ticks=True)
        # bounded: the streaming read, then the stop's reads, each retried at most `retries`
        assert g.config.bus.retries <= g.bus.stats.retries <= 10 * (g.config.bus.retries + 1)
        g.simulator.faults.clear()
        assert_held(g)


def test_overheating_alarm_mid_move_stops_and_names_the_servo():
    with open_sim() as g:
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", TARGET)])
        with pytest.raises(gimbalctl.ServoAlarmError, match=r"servo ID 1: .*overheating") as info:
            overheat = at_step(15, lambda: g.simulator.faults.overheat(1))
            g.run(traj, on_step=overheat, step_ticks=True)
        assert info.value.servo_id == 1
        assert "overheat" in str(info.value).lower()
        assert_held(g)


def test_every_goal_sent_before_a_fault_was_a_planned_sample_or_a_hold():
    with open_sim() as g:
        start = len(g.simulator.recorder.goals)
        traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", TARGET)])
        planned = design_ticks(g.config, traj.joints)
        with pytest.raises(gimbalctl.GimbalError, match="servo ID 3: "):
            g.run(traj, on_step=at_step(30, lambda: g.simulator.faults.silence(3)), step_ticks=True)
        held = {i: g.simulator.servo(i).present_position for i in IDS}
        for record in list(g.simulator.recorder.goals)[start:]:
            column = planned[:, IDS.index(record.servo_id)]
            assert record.position in column or record.position == held[record.servo_id]


def test_a_stall_between_a_goal_write_and_its_read_does_not_leave_the_servos_tripped():
    """The host is descheduled 150 ms right after a cycle's Sync Write (a loaded machine): the
    servos' 100 ms Bus Watchdog trips and latches. The next packet re-arms it (clearing the
    trip), so the move still ends at its goal instead of the servos ignoring every later goal."""
    with open_sim() as g:
        watchdog_s = g.config.control.watchdog_s
        bus, calls = g.bus, [0]
        read = bus.read_position_list

        def stalled_read():
            calls[0] += 1
            if calls[0] == 20:
                g.clock.sleep(1.5 * watchdog_s)  # silent on the bus past the watchdog period
                assert all(g.simulator.servo(i).watchdog_tripped for i in IDS)
            return read()

        bus.read_position_list = stalled_read
        report = g.move_to(TARGET)
        assert calls[0] > 20 and report.bus["watchdog_rearms"] >= 1
        assert not any(g.simulator.servo(i).watchdog_tripped for i in IDS)
        expected = np.rint(TARGET * 4096 / (2 * np.pi)).astype(int) + 2048  # sim.toml zero, +1
        assert [g.simulator.servo(i).present_position for i in IDS] == expected.tolist()
