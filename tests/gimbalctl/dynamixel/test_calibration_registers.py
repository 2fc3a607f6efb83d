"""What a calibration leaves in the servos' control tables (issue 26: these survived mutation):
torque off on entry, the Min/Max Position Limit registers written back on exit, the jog's
Profile Velocity, the bus's baud rate, the jog's room and timeouts.

Truth: the simulator's servos, read by address (the XM430-W350 control table of the e-Manual,
docs/dynamixel.md: Max Position Limit 48 and Min Position Limit 52, 4 bytes each; Torque
Enable 64, 1 byte; Profile Velocity 112, 4 bytes, unit 0.229 rev/min); servos at another baud
rate than the bus's hear nothing (as on a real bus).
"""

from __future__ import annotations

import math

import pytest

import gimbalctl
import simulator
from gimbalctl.dynamixel.bus import ServoSpec
from gimbalctl.dynamixel.calibration import Calibrator

XM = "XM430-W350"
MAX_LIMIT, MIN_LIMIT, TORQUE_ENABLE, PROFILE_VELOCITY = 48, 52, 64, 112
VELOCITY_UNIT = 0.229 * 2 * math.pi / 60  # rad/s per Profile Velocity unit (X series)


def rig(models, *, baudrate=1_000_000, **positions):
    sim = simulator.SimulatedBus(
        models, baudrate=baudrate, positions={int(k[1:]): v for k, v in positions.items()}
    )
    return sim, simulator.InProcessPort(sim)


def limits(sim, sid):
    servo = sim.servo(sid)
    return servo.read(MIN_LIMIT, 4), servo.read(MAX_LIMIT, 4)


def test_entering_switches_every_torque_off_and_exit_leaves_it_off():
    """Servos left with torque on (by a move before): the camera must turn by hand while the
    person sets it level. Catches torque switched on, or left as found, on entry."""
    sim, port = rig({1: XM, 2: XM}, s1=2000, s2=2100)
    for sid in (1, 2):
        sim.servo(sid).poke(TORQUE_ENABLE, 1, 1)
    specs = [ServoSpec(1, XM), ServoSpec(2, XM)]
    with Calibrator(port, specs, baudrate=1_000_000, latency_ms=1, clock=sim.clock):
        assert [sim.servo(i).read(TORQUE_ENABLE, 1) for i in (1, 2)] == [0, 0]
    assert [sim.servo(i).read(TORQUE_ENABLE, 1) for i in (1, 2)] == [0, 0]


def test_exit_writes_each_single_turn_servos_range_back_and_leaves_a_continuous_one():
    """Three servos: ID 2 (first on the bus) has no range given, ID 1 the range given at
    construction then replaced by ``set_limits``, ID 3 is continuous (Extended Position Mode,
    where the limits do not apply) with a range given. On exit ID 1 holds the last range,
    min and max each in its own register; IDs 2 and 3 keep the whole turn the entry opened.
    Catches the ranges not written, ``set_limits`` ignored, min and max swapped, the loop
    stopped at the first servo without a range, a continuous servo's limits written."""
    sim, port = rig({1: XM, 2: XM, 3: XM}, s1=2000, s2=2100, s3=2050)
    specs = [ServoSpec(2, XM), ServoSpec(1, XM), ServoSpec(3, XM, multi_turn=True)]
    given = {1: (1000, 3000), 3: (1500, 2500)}
    with Calibrator(
        port, specs, baudrate=1_000_000, latency_ms=1, clock=sim.clock, limits=given
    ) as cal:
        opened = {sid: limits(sim, sid) for sid in (1, 2, 3)}
        assert opened[1] == opened[2] == (0, 4095)  # the whole turn, while calibrating
        cal.set_limits({1: (1200, 2900)})
    assert limits(sim, 1) == (1200, 2900)
    assert limits(sim, 2) == (0, 4095)
    assert limits(sim, 3) == opened[3]


def test_the_range_given_at_construction_is_written_back_without_set_limits():
    """An interrupted calibration (set_limits never called) leaves the ranges it started
    with. Catches the constructor's ranges dropped."""
    sim, port = rig({1: XM}, s1=2000)
    with Calibrator(
        port,
        [ServoSpec(1, XM)],
        baudrate=1_000_000,
        latency_ms=1,
        clock=sim.clock,
        limits={1: (900, 3100)},
    ):
        assert limits(sim, 1) == (0, 4095)
    assert limits(sim, 1) == (900, 3100)


def test_a_servo_in_alarm_during_calibration_does_not_leave_the_ranges_open():
    """The module's promise: on exit no servo is left open at the whole turn. A servo that
    latched an overload while calibrating (its torque is off by itself) must not keep the
    other servos', nor its own, Min/Max Position Limit at the whole turn."""
    sim, port = rig({1: XM, 2: XM}, s1=2000, s2=2100)
    specs = [ServoSpec(1, XM), ServoSpec(2, XM)]
    given = {1: (1000, 3000), 2: (1500, 2500)}
    with (
        pytest.raises(gimbalctl.ServoError, match="servo ID 1"),
        Calibrator(port, specs, baudrate=1_000_000, latency_ms=1, clock=sim.clock, limits=given),
    ):
        sim.faults.overload(1)
    assert limits(sim, 2) == (1500, 2500)
    assert limits(sim, 1) == (1000, 3000)


def test_the_jog_turns_at_its_documented_profile_velocity():
    """JOG_SPEED_RAD_S = 0.5 rad/s (29 °/s) in the X series' unit (0.229 rev/min): Profile
    Velocity 21 while calibrating. Catches the jog at the servo's full speed (Profile
    Velocity 0 means no limit)."""
    sim, port = rig({1: XM}, s1=2000)
    with Calibrator(port, [ServoSpec(1, XM)], baudrate=1_000_000, latency_ms=1, clock=sim.clock):
        assert sim.servo(1).read(PROFILE_VELOCITY, 4) == round(0.5 / VELOCITY_UNIT) == 21


def test_servos_at_57600_bps_are_calibrated_at_57600_bps():
    """Catches the baud rate not handed to the bus (the bus's default, 1 Mbps: the servos
    would hear nothing)."""
    sim, port = rig({1: XM}, baudrate=57_600, s1=1234)
    with Calibrator(
        port, [ServoSpec(1, XM)], baudrate=57_600, latency_ms=1, clock=sim.clock
    ) as cal:
        assert cal.zero_ticks() == {1: 1234}


def test_a_jog_that_reaches_exactly_the_top_of_the_range_turns_up():
    """The range is inclusive (the e-Manual's Max Position Limit is a reachable goal): from
    4095 - 64 a 64-tick jog still goes up, from one tick higher it turns back."""
    sim, port = rig({1: XM}, s1=4095 - 64)
    with Calibrator(
        port, [ServoSpec(1, XM)], baudrate=1_000_000, latency_ms=1, clock=sim.clock
    ) as cal:
        assert cal.jog_ticks(1, 64) == 64
    sim, port = rig({1: XM}, s1=4095 - 63)
    with Calibrator(
        port, [ServoSpec(1, XM)], baudrate=1_000_000, latency_ms=1, clock=sim.clock
    ) as cal:
        assert cal.jog_ticks(1, 64) == -64


def test_a_jog_with_no_time_left_is_refused_at_once_without_waiting():
    """``timeout_s=0``: the servo is read once, it is not there yet, ServoError with no time
    spent on the clock but the read's and torque off. Catches a poll (a sleep) before the
    deadline is checked, or a default used for 0. (``now >= deadline`` and ``now > deadline``
    cannot be told apart here: every read takes bus time, so ``now`` has passed the
    deadline.)"""
    sim, port = rig({1: XM}, s1=2000)
    with Calibrator(
        port, [ServoSpec(1, XM)], baudrate=1_000_000, latency_ms=1, clock=sim.clock
    ) as cal:
        t0 = sim.clock.now()
        with pytest.raises(gimbalctl.ServoError, match="within 0 s"):
            cal.jog(1, 64, timeout_s=0.0)
        assert sim.clock.now() - t0 < 0.02  # (the bus's own transfer times only: no poll)
        assert sim.servo(1).read(TORQUE_ENABLE, 1) == 0


def test_jog_back_gives_up_after_its_default_five_seconds_torque_off():
    """A jog that arrived, then the servo held to 0.229 rev/min (Profile Velocity 1) on the
    way back: jog_back raises ServoError after 5 s on the clock (its documented default, as
    jog's), torque off. Catches another default timeout."""
    sim, port = rig({1: XM}, s1=2000)
    with Calibrator(
        port, [ServoSpec(1, XM)], baudrate=1_000_000, latency_ms=1, clock=sim.clock
    ) as cal:
        assert abs(cal.jog(1, 400) - 400) <= 3
        sim.servo(1).poke(PROFILE_VELOCITY, 4, 1)
        t0 = sim.clock.now()
        with pytest.raises(gimbalctl.ServoError, match="within 5 s"):
            cal.jog_back(1)
        assert 5.0 <= sim.clock.now() - t0 < 5.1
        assert sim.servo(1).read(TORQUE_ENABLE, 1) == 0
