"""The control cycle's own rules, on the simulator's virtual clock: one pacing rule and its late
count, the warning of a late session, the limit guard of online samples and the camera cap's
speed shares.

Truth: the virtual clock's times, the configured limits, numbers by hand, and SciPy for the
camera's angular velocity.
"""

import logging
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import gimbalctl
from gimbalctl.control.guard import LimitGuard
from gimbalctl.control.motion import SHARE_FLOOR, SHARE_HORIZON_S, Commanded, speed_shares


def stall_reads(gimbal, stalls):
    """Make the cycle's read of present positions sleep ``stalls[k]`` s on the clock at its
    k-th call (0 for calls past the list)."""
    real, calls = gimbal.bus.read_position_list, []

    def read():
        k = len(calls)
        calls.append(gimbal.clock.now())
        if k < len(stalls) and stalls[k]:
            gimbal.clock.sleep(stalls[k])
        return real()

    gimbal.bus.read_position_list = read
    return calls


def test_a_late_cycle_is_counted_and_the_schedule_restarts_without_a_burst(gimbal, recorder):
    period = 1 / gimbal.config.control.rate_hz
    with gimbal.live(thread=False) as live:
        live.set_target((40.0, 0.0, 0.0), degrees=True)
        stall_reads(gimbal, [0, 0, 0, 3.5 * period])  # the 4th cycle's read takes 3.5 periods
        for _ in range(10):
            live.step()
        assert live.late_cycles == 1 and live.state().late_cycles == 1
    t = np.array([c.t for c in recorder.cycles[:10]])
    gaps = np.diff(t) / period
    # cycles 0-3 on schedule; the 5th starts late (after the stall), then one period apart
    assert gaps[:3] == pytest.approx([1, 1, 1])
    assert gaps[3] == pytest.approx(3.5, abs=0.1)  # the stall plus the cycle's own bus time
    assert gaps[4:] == pytest.approx(np.ones(len(gaps) - 4))  # no burst of catch-up cycles


def test_a_cycle_less_than_a_period_late_keeps_the_schedule(gimbal, recorder):
    period = 1 / gimbal.config.control.rate_hz
    with gimbal.live(thread=False) as live:
        stall_reads(gimbal, [0, 1.5 * period])  # the 3rd cycle starts half a period late
        for _ in range(5):
            live.step()
        assert live.late_cycles == 0
    t = np.array([c.t for c in recorder.cycles[:5]])
    # the 3rd cycle starts as soon as the 2nd ends; the 4th is due on the old grid again
    assert (t - t[0]) / period == pytest.approx([0, 1, 2.5, 3, 4], abs=0.1)
    assert (t[3:] - t[0]) / period == pytest.approx([3, 4], abs=1e-9)


def test_a_session_with_more_than_one_percent_late_cycles_says_so(gimbal, caplog):
    period = 1 / gimbal.config.control.rate_hz
    caplog.set_level(logging.WARNING, logger="gimbalctl.control.cycle")
    with gimbal.live(thread=False) as live:
        stall_reads(gimbal, [0] * 10 + [2.5 * period] * 2)  # 2 late of ~110 cycles: 1.8 %
        for _ in range(100):
            live.step()
    warned = [r.getMessage() for r in caplog.records if "late" in r.getMessage()]
    assert len(warned) == 1 and "of" in warned[0] and "100 Hz" in warned[0]
    caplog.clear()
    with gimbal.live(thread=False) as live:
        stall_reads(gimbal, [0] * 10 + [2.5 * period])  # 1 late of > 100: at most 1 %
        for _ in range(120):
            live.step()
    assert not [r for r in caplog.records if "late" in r.getMessage()]


def test_status_reports_the_cycles_and_the_late_ones(gimbal):
    period = 1 / gimbal.config.control.rate_hz
    with gimbal.live(thread=False) as live:
        stall_reads(gimbal, [0, 2.5 * period])
        for _ in range(6):
            live.step()
    doc = gimbal.status().as_dict()
    assert doc["late_cycles"] == 1 and doc["cycles"] >= 6


# -- the limit guard ---------------------------------------------------------------------------


def state(position, velocity, acceleration=(0.0, 0.0, 0.0)):
    return Commanded(list(position), list(velocity), list(acceleration))


def test_the_guard_names_the_joint_and_limit_of_a_breach(gimbal):
    geometry = gimbal.geometry
    guard = LimitGuard(geometry, 0.01, None)
    vmax, amax = geometry.max_speeds, geometry.max_accels
    guard.check(*state([0, 0, 0], vmax * [1, 1, 1]), "target")  # at the limits: fine
    with pytest.raises(gimbalctl.LimitError, match=r"rate: commanded speed 181\.0 deg/s") as info:
        guard.check(*state([0, 0, 0], [0, vmax[1] * 181 / 180, 0]), "rate")
    assert info.value.joint == "pitch"
    with pytest.raises(gimbalctl.LimitError, match="acceleration") as info:
        guard.check(*state([0, 0, 0], [0, 0, 0], [0, 0, -amax[2] * 1.01]), "target")
    assert info.value.joint == "roll"


def test_the_guard_checks_the_change_of_acceleration_per_period(gimbal):
    geometry = gimbal.geometry
    period = 0.01
    guard = LimitGuard(geometry, period, None)
    step = geometry.jerk_limits[0] * period  # the most acceleration may change in a period
    guard.reset([0.0, 0.0, 0.0])
    guard.check(*state([0, 0, 0], [0, 0, 0], [step, 0, 0]), "target")
    with pytest.raises(gimbalctl.LimitError, match="jerk") as info:
        guard.check(*state([0, 0, 0], [0, 0, 0], [step + 1.01 * step, 0, 0]), "target")
    assert info.value.joint == "yaw"
    guard.reset(None)  # a new source without a known acceleration: no jerk check next
    guard.check(*state([0, 0, 0], [0, 0, 0], [5 * step, 0, 0]), "target")


def test_the_guard_checks_the_true_camera_speed_against_the_cap(gimbal):
    geometry = gimbal.geometry
    cap = math.radians(120.0)
    guard = LimitGuard(geometry, 0.01, cap)
    joints = [0.3, -0.4, 0.2]
    # yaw and pitch rates whose sum is above the cap but whose camera speed is below it
    rates = np.array([0.6, 0.6, 0.0]) * cap
    omega = camera_rate(joints, rates)
    assert rates.sum() > cap > np.linalg.norm(omega)
    guard.check(*state(joints, rates), "target")
    faster = rates * 1.02 * cap / np.linalg.norm(omega)
    with pytest.raises(gimbalctl.LimitError, match=r"camera would turn at 122\.4 deg/s"):
        guard.check(*state(joints, faster), "rate")


def camera_rate(joints, rates, dt=1e-6):
    """World angular velocity (rad/s) of ZYX joints moving at ``rates``, by SciPy finite
    difference: independent of the project's Jacobian."""
    q0 = Rotation.from_euler("ZYX", joints)
    q1 = Rotation.from_euler("ZYX", np.array(joints) + np.array(rates) * dt)
    return (q1 * q0.inv()).as_rotvec() / dt


# -- the camera cap's speed shares ------------------------------------------------------------

floats = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    cap=st.floats(0.1, 5.0),
    velocity=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    acceleration=st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3),
    position=st.lists(floats, min_size=3, max_size=3),
    target=st.lists(floats, min_size=3, max_size=3),
)
@example(  # a subnormal distance: spare / distance overflowed, every share was the top speed
    cap=1.0, velocity=[0.0] * 3, acceleration=[0.0] * 3, position=[0.0] * 3,
    target=[0.0, 0.0, 2.225073858507203e-309],
)
def test_speed_shares_never_add_up_to_more_than_the_cap_the_joints_can_keep(
    cap, velocity, acceleration, position, target
):
    speeds, jerks = [3.0, 3.0, 3.0], [100.0, 100.0, 100.0]
    shares = speed_shares(cap, speeds, jerks, velocity, acceleration, position, target)
    reached = [
        max(abs(v), abs(v + a * abs(a) / (2 * j)))
        for v, a, j in zip(velocity, acceleration, jerks, strict=True)
    ]
    floors = [
        max(SHARE_FLOOR * cap, abs(t - p) / SHARE_HORIZON_S)
        for t, p in zip(target, position, strict=True)
    ]
    assert all(0 < s <= m for s, m in zip(shares, speeds, strict=True))
    if sum(reached) + sum(floors) <= cap:  # the joints can keep under the cap: they do
        assert sum(shares) <= cap * (1 + 1e-12)
    else:  # no joint goes faster than it does anyway, or than its floor
        assert sum(shares) <= sum(max(f, r) for f, r in zip(floors, reached, strict=True)) + 1e-12
    # no joint is asked to go slower than the speed it reaches anyway (no brake, no jolt)
    assert all(s >= min(r, m) for s, r, m in zip(shares, reached, speeds, strict=True))


def test_a_single_axis_target_gets_the_whole_cap():
    cap = 2.0
    shares = speed_shares(cap, [3.0] * 3, [50.0] * 3, [0.0] * 3, [0.0] * 3, [0, 0, 0], [1, 0, 0])
    assert shares[0] == pytest.approx(cap, rel=1e-5) and max(shares[1:]) < 1e-5
    shares = speed_shares(cap, [1.5] * 3, [50.0] * 3, [0.0] * 3, [0.0] * 3, [0, 0, 0], [1, 0, 0])
    assert shares[0] == 1.5  # the joint's own limit is lower than the cap


def test_a_planned_move_replaced_before_it_started_ends_at_once(gimbal):
    """Latest wins in the command slot: a planned move that a newer command replaced before
    any cycle took it ends (replaced), so a caller waiting for it never hangs."""
    with gimbal.live(thread=False) as live:
        cycle = gimbal.cycle
        move = cycle.planned(gimbal.plan([gimbalctl.Quaternion.from_euler("ZYX", [0.4, 0, 0])]))
        cycle.post("planned", move)
        live.set_target((-10.0, 0.0, 0.0), degrees=True)
        assert move.done and move.report.stopped and move.report.replaced_by == "target"
        assert move.report.steps == 0
        assert live.wait(3.0) and gimbal.joints()[0] == pytest.approx(math.radians(-10), abs=1e-3)


def test_a_planned_move_s_late_cycles_are_in_its_move_end_event(gimbal, recorder):
    """Two stalled reads during a planned move: the report and the ``move_end`` event (what a
    recording keeps) both count 2 late cycles. Catches an event published before the count."""
    period = 1 / gimbal.config.control.rate_hz
    stall_reads(gimbal, [0, 0, 0, 3.5 * period, 0, 0, 2.5 * period])
    report = gimbal.move_to((20.0, 0.0, 0.0), degrees=True)
    end = [e for e in recorder.events if e.kind == "move_end"][-1]
    assert report.late_steps == 2
    assert end.data["late_steps"] == 2
