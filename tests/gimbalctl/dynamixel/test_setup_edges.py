"""Servo setup's edges and the whole of what it says (issue 26: these survived mutation):
Protocol 1.0 baud codes refused beyond 3 %, the ID range per protocol, ID 0, the rate a servo
keeps, FoundServo's JSON fields, and each failure's full message and servo ID.

Truth: the e-Manual's rules (docs/dynamixel.md: Protocol 2.0 IDs 0..252, 1.0 IDs 0..253; an
AX-12A's rate is 2,000,000 / (value + 1)), the simulator's servos through the real
dynamixel-sdk, and adapters that cannot carry a rate (as in test_setup.py).
"""

from __future__ import annotations

import pytest

import simulator
from gimbalctl.dynamixel.models import AX_12A
from gimbalctl.dynamixel.setup import baud_code
from gimbalctl.errors import BusError, InputError, ServoError

from .conftest import XM, empty_bus, setup_on


class MuteAt(simulator.InProcessPort):
    """Cannot receive at 1 Mbps: the servos hear it, their replies are lost."""

    def readPort(self, length):
        data = super().readPort(length)
        return b"" if self.baudrate == 1_000_000 else data


class Deaf(MuteAt):
    """Nothing gets through at 1 Mbps, either way."""

    def writePort(self, packet):
        if self.baudrate == 1_000_000:
            return len(packet)
        return super().writePort(packet)


@pytest.mark.parametrize("baudrate", [0, -57_600, 300_000, 7_000])
def test_a_protocol_1_rate_no_register_value_gives_within_3_percent_is_refused(baudrate):
    """0 and negative rates are refused as such (not a division error); 300,000 is 4.8 % from
    the nearest (2 M / 7 = 285,714) and 7,000 below the slowest (2 M / 255 = 7,843)."""
    with pytest.raises(InputError, match=rf"AX-12A cannot be set to {baudrate} bps"):
        baud_code(AX_12A, baudrate)


def test_found_servo_as_dict_has_every_field():
    sim = empty_bus()
    sim.attach(XM, 4, baudrate=115_200)
    found = setup_on(sim).find_one()
    assert found.as_dict() == {
        "id": 4,
        "model": "XM430-W350",
        "model_number": 1020,
        "firmware": 48,
        "baudrate": 115_200,
        "protocol": 2.0,
    }


def test_nobody_there_says_what_to_check():
    with pytest.raises(BusError, match=r"^no servo answers") as info:
        setup_on(empty_bus()).find_one(baudrates=(57_600,), protocols=(2.0,))
    assert str(info.value) == (
        "no servo answers at any baud rate or protocol: check power (the LED blinks once "
        "at power-on), the cable and the adapter"
    )


def test_two_servos_on_one_id_say_connect_only_one():
    sim = empty_bus()
    sim.attach(XM, 1, position=1000)
    sim.attach(XM, 1, position=3000)
    with pytest.raises(BusError, match=r"^replies from ID 1 at 57600 bps collide") as info:
        setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    assert str(info.value) == (
        "replies from ID 1 at 57600 bps collide: more than one servo has this ID; connect only one"
    )


def test_protocol_2_ids_end_at_252_and_id_0_is_one():
    """Catches the Protocol 1.0 range (..253) used for an X servo, and ID 0 refused."""
    sim = empty_bus()
    servo = sim.attach(XM)
    setup = setup_on(sim)
    found = setup.find_one(baudrates=(57_600,), protocols=(2.0,))
    with pytest.raises(InputError, match=r"servo ID must be an integer 0\.\.252, got 253"):
        setup.assign(found, 253, 57_600)
    now = setup.assign(found, 0, 57_600)
    assert (now.servo_id, now.baudrate, now.protocol) == (0, 57_600, 2.0)
    assert servo.id == 0


def test_an_id_change_alone_keeps_the_rate_and_says_so():
    sim = empty_bus()
    sim.attach(XM, baudrate=115_200)
    setup = setup_on(sim)
    now = setup.assign(setup.find_one(baudrates=(115_200,), protocols=(2.0,)), 6, 115_200)
    assert (now.servo_id, now.baudrate) == (6, 115_200)


def test_an_id_taken_at_the_new_rate_says_what_to_do():
    sim = empty_bus()
    sim.attach(XM)
    sim.attach(XM, 2, baudrate=1_000_000)
    setup = setup_on(sim)
    found = setup.find_one(baudrates=(57_600,), protocols=(2.0,))
    with pytest.raises(ServoError, match=r"ID 2 is already taken at 1000000 bps") as info:
        setup.assign(found, 2, 1_000_000)
    assert str(info.value).endswith(
        "ID 2 is already taken at 1000000 bps: disconnect that servo or choose another ID"
    )
    assert info.value.servo_id == 2


def test_an_id_write_that_does_not_verify_names_the_old_id():
    """The servo takes the new ID but its replies are lost from then on: ServoError naming
    the ID it had (where the person last saw it)."""

    class RepliesOfId5Lost(simulator.InProcessPort):
        def writePort(self, packet):
            self.to = bytes(packet)[4]  # the ID a Protocol 2.0 instruction is addressed to
            return super().writePort(packet)

        def readPort(self, length):
            data = super().readPort(length)
            return b"" if getattr(self, "to", None) == 5 else data

    sim = empty_bus()
    sim.attach(XM)
    found = setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    with pytest.raises(ServoError, match=r"the ID write did not verify: ID 1 -> 5") as info:
        setup_on(sim, RepliesOfId5Lost).assign(found, 5, 1_000_000)
    assert info.value.servo_id == 1
    assert str(info.value) == (  # and that the servo was not moved to another rate
        "servo ID 1: the ID write did not verify: ID 1 -> 5 at 57600 bps; run setup again (the "
        "servo was not moved to another baud rate)"
    )


def test_a_rolled_back_rate_change_says_what_to_check():
    sim = empty_bus()
    sim.attach(XM)
    found = setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    with pytest.raises(ServoError, match=r"rolled back: the servo is ID 2") as info:
        setup_on(sim, MuteAt).assign(found, 2, 1_000_000)
    assert str(info.value).endswith(
        "rolled back: the servo is ID 2 at 57600 bps (check that the adapter and cable can do "
        "that rate)"
    )
    assert info.value.servo_id == 2


def test_a_lost_servo_is_looked_for_by_its_id_only():
    """Nothing gets through at the new rate and another servo (ID 9) sits at 115,200 bps: the
    search after the failed rollback looks for ID 2 only, so it says where ID 2 must be, not
    that it is the other servo; the error names ID 2."""
    sim = empty_bus()
    sim.attach(XM)
    found = setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    sim.attach(XM, 9, baudrate=115_200)
    with pytest.raises(ServoError, match=r"servo ID 2: ID 2 answers at no baud rate") as info:
        setup_on(sim, Deaf).assign(found, 2, 1_000_000)
    assert info.value.servo_id == 2
