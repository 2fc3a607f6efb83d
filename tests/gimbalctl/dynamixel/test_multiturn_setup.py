"""Servo setup of a servo already in Extended Position Mode (a slip-ring joint's, set up
again), resting anywhere in its multi-turn range (issue 26).

Truth: docs/dynamixel.md §3.1 (the e-Manual): Operating Mode (EEPROM 11) 4 is Extended Position
Mode, Present Position a signed multi-turn count within ±1,048,575 ticks that a change of ID or
baud rate leaves alone (only a reboot or a change to mode 3 resets it into one turn); the
simulator's servos through the real dynamixel-sdk (found by ServoSetup at the factory 57,600
bps, then at the rate assigned).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator
from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.dynamixel.setup import ServoSetup

XM = "XM430-W350"
TURN = 4096
LIMIT = 1_048_575
OPERATING_MODE, TORQUE_ENABLE = 11, 64

REST = st.one_of(
    st.integers(-LIMIT, LIMIT),
    st.sampled_from([-LIMIT, LIMIT, -1, 0, TURN - 1, TURN, -TURN, -TURN - 1]),
    st.builds(lambda k, r: k * TURN + r, st.integers(-255, 255), st.sampled_from([0, 2048, 4095])),
).filter(lambda p: -LIMIT <= p <= LIMIT)


def fresh_bus():
    sim = simulator.SimulatedBus({200: XM}, baudrate=1_000_000)
    sim.detach(sim.servos[0])
    return sim


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(REST, st.sampled_from([1_000_000, 57_600]), st.integers(2, 252))
def test_setup_of_a_multi_turn_servo_keeps_its_mode_and_count_anywhere_in_the_range(
    rest, baudrate, new_id
):
    """find_one + assign on a servo in mode 4 resting at ``rest``: found as ID 1 at 57,600,
    then answers as ``new_id`` at ``baudrate``, still in mode 4 with its multi-turn Present
    Position (read signed, through a multi-turn spec) unchanged, torque off, its motor not
    moved. Catches Present Position read unsigned or as one turn in the collision check (a
    negative count refused), a setup that resets the Operating Mode, and one that moves it."""
    sim = fresh_bus()
    servo = sim.attach(XM, position=rest)
    servo.poke(OPERATING_MODE, 1, 4)
    setup = ServoSetup(lambda: simulator.InProcessPort(sim), latency_ms=1)
    found = setup.find_one(baudrates=(57_600, 1_000_000), protocols=(2.0,))
    assert (found.servo_id, found.baudrate) == (1, 57_600)
    now = setup.assign(found, new_id, baudrate)
    assert (now.servo_id, now.baudrate) == (new_id, baudrate)
    assert servo.item_value("Operating Mode") == 4
    assert servo.read(TORQUE_ENABLE, 1) == 0
    assert servo.motor_position == rest
    spec = ServoSpec(new_id, XM, multi_turn=True)
    port = simulator.InProcessPort(sim)
    with DynamixelBus(port, [spec], baudrate=baudrate, latency_ms=1) as bus:
        assert bus.read(new_id, "present_position") == rest
