"""Motion against the e-Manual's profile formulas (docs/dynamixel.md §3.2), on the virtual
clock, through the stock SDK where the issue's example asks for it."""

from __future__ import annotations

import math

import dynamixel_sdk as sdk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from simulator import profile as prof

TORQUE, GOAL, PRESENT, MOVING, MOVING_STATUS = 64, 116, 132, 122, 123
PROF_ACC, PROF_VEL = 108, 112


def t3_emanual(dpos: float, v: int, a: int) -> float:
    """Travel time, ms, from the e-Manual: t1 = 64V/A, t2 = 64Δ/V, t3 = t1 + t2; triangular
    (Δ <= V²/A) t3 = 128·sqrt(Δ/A); rectangular (A = 0) t3 = 64Δ/V."""
    if a == 0:
        return 64.0 * dpos / v
    if dpos >= v * v / a:
        return 64.0 * v / a + 64.0 * dpos / v
    return 128.0 * math.sqrt(dpos / a)


def start_move(bus, port, ph, servo_id, delta, v, a, drive_mode=0):
    ph.write1ByteTxRx(port, servo_id, 10, drive_mode)
    ph.write1ByteTxRx(port, servo_id, TORQUE, 1)
    ph.write4ByteTxRx(port, servo_id, PROF_VEL, v)
    ph.write4ByteTxRx(port, servo_id, PROF_ACC, a)
    start = bus.servo(servo_id).present_position
    assert ph.write4ByteTxRx(port, servo_id, GOAL, start + delta) == (sdk.COMM_SUCCESS, 0)
    return start + delta, bus.recorder.goals_for(servo_id)[-1].t


def test_issue_example_1024_ticks_v100_a50_arrives_at_783_ms(bus, port, ph):
    goal, t_goal = start_move(bus, port, ph, 1, 1024, 100, 50)
    t3 = t3_emanual(1024, 100, 50) / 1000.0
    assert round(t3 * 1000) == 783
    bus.clock.advance_to(t_goal + t3 - 0.020)
    pos, _, _ = ph.read4ByteTxRx(port, 1, PRESENT)
    assert goal - pos > 1  # not there 20 ms early
    status, _, _ = ph.read1ByteTxRx(port, 1, MOVING_STATUS)
    assert status & 0x30 == 0x30 and status & 0x02  # trapezoidal profile in progress
    bus.clock.advance_to(t_goal + t3)
    pos, _, _ = ph.read4ByteTxRx(port, 1, PRESENT)
    assert abs(pos - goal) <= 1
    bus.clock.advance(0.002)
    assert ph.read1ByteTxRx(port, 1, MOVING) == (0, sdk.COMM_SUCCESS, 0)
    status, _, _ = ph.read1ByteTxRx(port, 1, MOVING_STATUS)
    assert status & 0x01  # in position
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == goal


@settings(max_examples=60, deadline=None)
@given(delta=st.integers(1, 200_000), v=st.integers(1, 1023), a=st.integers(0, 32767))
def test_profile_duration_matches_emanual_formulas(delta, v, a):
    p = prof.plan_velocity_based(0.0, 0.0, 0.0, float(delta), v * prof.VELOCITY_UNIT,
                                 a * prof.ACCEL_UNIT)
    assert p.duration == pytest.approx(t3_emanual(delta, v, a), rel=1e-9, abs=1e-9)
    assert p.at(p.duration)[0] == delta
    expected = 0x10 if a == 0 else (0x30 if delta >= v * v / a else 0x20)
    assert p.kind == expected


@settings(max_examples=30, deadline=None)
@given(delta=st.integers(-5000, 5000), v0=st.floats(-8.0, 8.0), v=st.integers(1, 500),
       a=st.integers(1, 5000))
def test_replanned_profile_is_continuous_and_integrates_its_velocity(delta, v0, v, a):
    """A new goal mid-move starts from the present velocity; position = ∫ velocity (SciPy)."""
    p = prof.plan_velocity_based(0.0, 100.0, v0, 100.0 + delta, v * prof.VELOCITY_UNIT,
                                 a * prof.ACCEL_UNIT)
    assert p.at(0.0)[1] == pytest.approx(v0, abs=1e-12)
    end = p.duration
    for t in (0.25 * end, 0.5 * end, 0.9 * end):
        integral, _ = quad(lambda s: p.at(s)[1], 0.0, t, points=_knots(p), limit=200)
        assert p.at(t)[0] - 100.0 == pytest.approx(integral, abs=1e-6 * (1 + abs(delta)))
    assert p.at(end) == (100.0 + delta, 0.0, True)
    vmax = max(v * prof.VELOCITY_UNIT, abs(v0))
    assert all(abs(p.at(end * k / 50)[1]) <= vmax + 1e-9 for k in range(51))


def _knots(p):
    t, out = 0.0, []
    for dur, _, _ in p.segments:
        t += dur
        out.append(t)
    return out[:-1] or None


def test_new_goal_mid_move_replans_from_present_velocity(bus, port, ph):
    goal, t_goal = start_move(bus, port, ph, 1, 2000, 200, 20)
    bus.clock.advance_to(t_goal + 0.4)
    servo = bus.servo(1)
    v_before = servo.present_velocity
    assert v_before > 0
    back = servo.present_position - 500  # behind it: must brake, stop, come back
    assert ph.write4ByteTxRx(port, 1, GOAL, back) == (sdk.COMM_SUCCESS, 0)
    assert abs(bus.servo(1).present_velocity - v_before) <= 1
    bus.clock.advance(5.0)
    assert bus.servo(1).present_position == back
    assert goal != back


def test_rectangular_profile_when_acceleration_is_zero(bus, port, ph):
    goal, t_goal = start_move(bus, port, ph, 2, 640, 64, 0)
    assert ph.read1ByteTxRx(port, 2, MOVING_STATUS)[0] & 0x30 == 0x10
    bus.clock.advance_to(t_goal + 0.320)  # 64·640/64 ms = 640 ms total: half-way
    assert bus.servo(2).present_position == pytest.approx(goal - 320, abs=1)
    bus.clock.advance_to(t_goal + 0.641)
    assert bus.servo(2).present_position == goal


def test_triangular_profile(bus, port, ph):
    _goal, _t = start_move(bus, port, ph, 3, 100, 500, 100)
    assert ph.read1ByteTxRx(port, 3, MOVING_STATUS)[0] & 0x30 == 0x20


def test_profile_velocity_is_capped_by_velocity_limit(bus, port, ph):
    ph.write4ByteTxRx(port, 1, 44, 50)  # Velocity Limit
    goal, t_goal = start_move(bus, port, ph, 1, 1024, 100, 0)
    bus.clock.advance_to(t_goal + t3_emanual(1024, 50, 0) / 1000 - 0.01)
    assert bus.servo(1).present_position < goal
    bus.clock.advance(0.011)
    assert bus.servo(1).present_position == goal


def test_step_when_profile_velocity_is_zero(bus, port, ph):
    goal, t_goal = start_move(bus, port, ph, 1, 1000, 0, 0)
    servo = bus.servo(1)
    assert servo.item_value("Position Trajectory") == goal  # the trajectory steps
    assert servo.item_value("Moving Status") & 0x30 == 0  # no profile
    limit = servo.item_value("Velocity Limit")
    bus.clock.advance_to(t_goal + 64.0 * 1000 / limit / 1000 + 0.001)
    assert bus.servo(1).present_position == goal


def test_time_based_profile(bus, port, ph):
    goal, t_goal = start_move(bus, port, ph, 1, 800, 1000, 200, drive_mode=0x04)
    bus.clock.advance_to(t_goal + 0.5)  # half of t3: half-way by symmetry
    assert bus.servo(1).present_position == pytest.approx(goal - 400, abs=1)
    bus.clock.advance_to(t_goal + 0.970)  # 30 ms before t3: 0.5·(1/200)·30² ≈ 2 ticks to go
    assert bus.servo(1).present_position == goal - 2
    bus.clock.advance_to(t_goal + 1.0)
    assert bus.servo(1).present_position == goal
    # the peak velocity: ΔPos / (t3 - t1) = 1 tick/ms = 64 units of 0.229 rev/min
    assert prof.plan_time_based(0, 0, 0, 800, 1000, 200).at(500)[1] == pytest.approx(1.0)


def test_drive_mode_reverse_and_homing_offset(bus, port, ph):
    servo = bus.servo(2)
    start = servo.present_position
    ph.write4ByteTxRx(port, 2, 20, 100)  # Homing Offset
    assert bus.servo(2).present_position == start + 100
    ph.write1ByteTxRx(port, 2, 10, 1)  # reverse
    reversed_start = bus.servo(2).present_position
    assert reversed_start == -start + 100
    ph.write1ByteTxRx(port, 2, 11, 4)  # extended position: no limits in the way
    ph.write1ByteTxRx(port, 2, TORQUE, 1)
    ph.write4ByteTxRx(port, 2, GOAL, (reversed_start + 300) & 0xFFFFFFFF)
    bus.clock.advance(3.0)
    assert bus.servo(2).present_position == reversed_start + 300
    assert bus.servo(2).motor_position == pytest.approx(start - 300)  # turned the other way


def test_present_position_reset_into_one_turn_when_torque_is_enabled(make_bus, open_port, ph):
    bus = make_bus({1: "XM430-W350"}, positions={1: 2 * 4096 + 77})
    port = open_port(bus)
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == 2 * 4096 + 77
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == 77


def test_velocity_mode(bus, port, ph):
    ph.write1ByteTxRx(port, 1, 11, 1)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    start = bus.servo(1).present_position
    assert ph.write4ByteTxRx(port, 1, 104, 128) == (sdk.COMM_SUCCESS, 0)  # 2 ticks/ms
    bus.clock.advance(0.5)
    assert bus.servo(1).present_position == pytest.approx(start + 1000, abs=2)
    assert bus.servo(1).present_velocity == 128
    assert ph.write4ByteTxRx(port, 1, 104, 5000) == (sdk.COMM_SUCCESS, 4)  # > Velocity Limit


def test_operating_mode_change_resets_profiles(bus, port, ph):
    ph.write4ByteTxRx(port, 1, PROF_VEL, 100)
    ph.write4ByteTxRx(port, 1, PROF_ACC, 10)
    ph.write1ByteTxRx(port, 1, 11, 4)
    assert ph.read4ByteTxRx(port, 1, PROF_VEL)[0] == 0
    assert ph.read4ByteTxRx(port, 1, PROF_ACC)[0] == 0


def test_realtime_tick_counts_ms_and_wraps(bus):
    bus.clock.advance(1.234)
    assert bus.servo(1).item_value("Realtime Tick") == 1234
    bus.clock.advance(32.768)
    assert bus.servo(1).item_value("Realtime Tick") == 1234


def test_large_homing_offset_is_ignored_in_position_mode(bus, port, ph):
    start = bus.servo(1).present_position
    ph.write4ByteTxRx(port, 1, 20, 5000)  # beyond ±1024: ignored in Position Control Mode
    assert bus.servo(1).present_position == start
    ph.write1ByteTxRx(port, 1, 11, 4)  # extended position: it counts
    assert bus.servo(1).present_position == start + 5000


def test_streaming_goals_at_100_hz_through_the_gimbal_config(ph):
    """The controller's pattern: Sync Write goals + Fast Sync Read positions every 10 ms."""
    import simulator

    bus = simulator.SimulatedBus.from_toml("config/sim.toml")
    port = simulator.InProcessPort(bus)
    port.openPort()
    for i in (1, 2, 3):
        ph.write4ByteTxRx(port, i, PROF_VEL, 0)  # step response: follow each goal
        ph.write1ByteTxRx(port, i, TORQUE, 1)
    gw = sdk.GroupSyncWrite(port, ph, GOAL, 4)
    gr = sdk.GroupSyncRead(port, ph, PRESENT, 4)
    for i in (1, 2, 3):
        gw.addParam(i, list((2048).to_bytes(4, "little")))
        gr.addParam(i)
    t0 = bus.clock.now()
    for k in range(200):
        target = 2048 + round(300 * math.sin(k / 40))
        for i in (1, 2, 3):
            gw.changeParam(i, list((target + i).to_bytes(4, "little")))
        assert gw.txPacket() == sdk.COMM_SUCCESS
        assert gr.fastSyncRead() == sdk.COMM_SUCCESS
        bus.clock.advance_to(t0 + (k + 1) * 0.010)
    assert len(bus.recorder.goals) == 600
    bus.clock.advance(0.5)
    assert gr.fastSyncRead() == sdk.COMM_SUCCESS
    assert [gr.getData(i, PRESENT, 4) for i in (1, 2, 3)] == [target + i for i in (1, 2, 3)]
