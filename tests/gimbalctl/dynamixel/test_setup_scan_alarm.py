"""Servo setup's scan progress, the factory-ID check of a broadcast scan, the top of the ID
range, and servos that latched a hardware error (issue 26: these survived mutation).

Truth: the e-Manual (docs/dynamixel.md): Protocol 2.0 IDs 0..252; a servo with a latched
hardware error still executes instructions and answers, with the Alert bit in its status;
two servos on one ID answer at the same moment and, when their replies differ, garble them.
The simulator's servos through the real dynamixel-sdk.
"""

from __future__ import annotations

import pytest

import simulator
from gimbalctl.dynamixel.setup import ServoSetup
from gimbalctl.errors import CorruptReplyError

XM = "XM430-W350"
FIRMWARE = 6  # Firmware Version, 1 byte (X series control table)


def empty_bus():
    sim = simulator.SimulatedBus({200: XM}, baudrate=1_000_000)
    sim.detach(sim.servos[0])
    return sim


def setup_on(sim):
    return ServoSetup(lambda: simulator.InProcessPort(sim), latency_ms=1)


def test_scan_reports_progress_before_each_step_and_once_at_the_end():
    """``progress(done, total, protocol, baudrate)`` before each (protocol, rate) step and
    once at the end with done == total (the docstring's contract, which the CLI's progress
    line follows); find_one passes it on. Catches an argument dropped or another step's."""
    sim = empty_bus()
    sim.attach(XM, 3, baudrate=1_000_000)
    calls = []
    found = setup_on(sim).scan([57_600, 1_000_000], (2.0,), progress=lambda *a: calls.append(a))
    assert [f.servo_id for f in found] == [3]
    assert calls == [(0, 2, 2.0, 57_600), (1, 2, 2.0, 1_000_000), (2, 2, 2.0, 1_000_000)]
    calls.clear()
    assert setup_on(sim).find_one([1_000_000], (2.0,), progress=lambda *a: calls.append(a))
    assert calls == [(0, 1, 2.0, 1_000_000), (1, 1, 2.0, 1_000_000)]


def test_a_broadcast_scan_catches_two_fresh_servos_whose_replies_garble():
    """Two fresh servos on the factory ID 1 with different firmware garble their broadcast
    replies (the broadcast then lists only ID 2): the scan pings ID 1 alone and says the
    replies are garbled, naming the rate, rather than missing two servos. Catches the
    factory-ID Ping skipped on Protocol 2.0."""
    sim = empty_bus()
    sim.attach(XM)
    twin = sim.attach(XM)
    twin.poke(FIRMWARE, 1, 44)
    sim.attach(XM, 2)
    with pytest.raises(CorruptReplyError, match=r"garbled replies at 57600 bps, Protocol 2.0"):
        setup_on(sim).scan([57_600], (2.0,))


def test_a_servo_can_be_given_the_highest_protocol_2_id():
    sim = empty_bus()
    servo = sim.attach(XM)
    setup = setup_on(sim)
    now = setup.assign(setup.find_one([57_600], (2.0,)), 252, 57_600)
    assert (now.servo_id, servo.id) == (252, 252)


def test_a_servo_in_alarm_is_found_and_set_up():
    """A servo that latched an overload (Hardware Error Status, torque off by itself) is
    still found, and its ID and baud rate are set and verified: setup is how such a servo
    is reached. Catches a Ping, Read or Write of setup that refuses the Alert bit."""
    sim = empty_bus()
    servo = sim.attach(XM, 4, baudrate=57_600)
    sim.faults.overload(4)
    setup = setup_on(sim)
    found = setup.find_one([57_600, 1_000_000], (2.0,))
    assert (found.servo_id, found.baudrate) == (4, 57_600)
    now = setup.assign(found, 9, 1_000_000)
    assert (now.servo_id, now.baudrate) == (9, 1_000_000)
    assert (servo.id, servo.baudrate) == (9, 1_000_000)
