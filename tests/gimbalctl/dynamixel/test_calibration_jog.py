"""A calibration jog goes back where it started, per servo, and nowhere without a jog.

Truth: the simulator's servos read by address (Present Position 132, Torque Enable 64 of the
XM430-W350 control table, docs/dynamixel.md)."""

from __future__ import annotations

import pytest

import gimbalctl
import simulator
from gimbalctl.dynamixel.bus import ServoSpec
from gimbalctl.dynamixel.calibration import Calibrator

XM = "XM430-W350"
PRESENT_POSITION, TORQUE_ENABLE = 132, 64


def calibrator(**positions):
    sim = simulator.SimulatedBus(
        {1: XM, 2: XM}, baudrate=1_000_000, positions={1: positions["s1"], 2: positions["s2"]}
    )
    specs = [ServoSpec(1, XM), ServoSpec(2, XM)]
    cal = Calibrator(
        simulator.InProcessPort(sim), specs, baudrate=1_000_000, latency_ms=1, clock=sim.clock
    )
    return sim, cal


def test_jog_back_without_a_jog_is_refused_and_moves_nothing():
    sim, cal = calibrator(s1=2000, s2=2100)
    with cal:
        with pytest.raises(gimbalctl.InputError, match="servo ID 1: jog_back without a jog"):
            cal.jog_back(1)
        assert sim.servo(1).read(PRESENT_POSITION, 4) == 2000  # not sent to tick 0
        assert sim.servo(1).read(TORQUE_ENABLE, 1) == 0


def test_each_servo_goes_back_to_its_own_start():
    sim, cal = calibrator(s1=2000, s2=2100)
    with cal:
        cal.jog(1, 40)
        cal.jog(2, -40)
        cal.jog_back(1)
        cal.jog_back(2)
        got = [sim.servo(i).read(PRESENT_POSITION, 4) for i in (1, 2)]
        assert abs(got[0] - 2000) <= 2 and abs(got[1] - 2100) <= 2, got
        with pytest.raises(gimbalctl.InputError, match="servo ID 2: jog_back without a jog"):
            cal.jog_back(2)  # once back, there is no jog to undo
