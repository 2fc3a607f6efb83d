"""Torque off is the safe action: it reaches every servo even when one of them is in alarm.

Truth: the simulator's servos read by address (Torque Enable, address 64 of the XM430-W350
control table, docs/dynamixel.md). A servo that latched an overload switches its own torque off
and flags the alarm in every status packet it sends (the e-Manual's Alert bit); the driver
reports that alarm, but only after the other servos have been told too.
"""

from __future__ import annotations

import pytest

import gimbalctl

TORQUE_ENABLE = 64


@pytest.mark.parametrize("alarmed", [1, 2, 3])
def test_torque_off_reaches_every_servo_when_one_is_in_alarm(sim, make_bus, alarmed):
    bus = make_bus()
    bus.connect(torque=True)
    assert [sim.servo(i).read(TORQUE_ENABLE, 1) for i in (1, 2, 3)] == [1, 1, 1]
    sim.faults.overload(alarmed)
    with pytest.raises(gimbalctl.ServoError, match=f"servo ID {alarmed}"):
        bus.torque(False)
    assert [sim.servo(i).read(TORQUE_ENABLE, 1) for i in (1, 2, 3)] == [0, 0, 0]


def test_torque_off_of_healthy_servos_raises_nothing(sim, make_bus):
    bus = make_bus()
    bus.connect(torque=True)
    bus.torque(False)
    assert [sim.servo(i).read(TORQUE_ENABLE, 1) for i in (1, 2, 3)] == [0, 0, 0]
