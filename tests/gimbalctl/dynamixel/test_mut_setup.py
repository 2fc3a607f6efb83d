"""Servo setup's messages, refusals and edges (issue 26: these survived mutation of
``dynamixel/setup.py``): an ID taken at the servo's own rate, an ID change of a servo in
alarm, a servo of a model gimbalctl does not know, a rate the port refuses, a scan of given
IDs, the Protocol 1.0 baud formula's ends, the texts that tell a person what to do.

Truth: the e-Manual (docs/dynamixel.md): Protocol 1.0's Baud Rate register, 2,000,000 /
(value + 1) bps for values 0..254 (AX-12A); the X series' table (0 = 9,600 … 7 = 4.5 M); a
servo with a latched hardware error answers with the Alert bit; the Model Number at address
0 (2 bytes). The simulator's servos through the real dynamixel-sdk.
"""

from __future__ import annotations

import pytest

import simulator
from gimbalctl.dynamixel.models import AX_12A, XM430_W350
from gimbalctl.dynamixel.setup import ServoSetup, baud_code
from gimbalctl.errors import BusError, InputError, ServoError

from .conftest import XM, empty_bus, setup_on

MODEL_NUMBER = 0  # address of the Model Number, 2 bytes (X series control table)


class Refuses57600(simulator.InProcessPort):
    """A port (an adapter) that cannot be set to 57,600 bps."""

    def setBaudRate(self, baudrate):
        return False if baudrate == 57_600 else super().setBaudRate(baudrate)


def test_the_protocol_1_formula_ends_at_values_0_and_254():
    """2,000,000 / (value + 1): 2 Mbps is value 0, 2,000,000 / 255 = 7,843 bps is 254 (the
    register's top), and 7,812 bps (value 255, 2,000,000 / 256) is refused."""
    assert baud_code(AX_12A, 2_000_000) == 0
    assert baud_code(AX_12A, 7_843) == 254
    with pytest.raises(InputError, match=r"^AX-12A cannot be set to 7812 bps$"):
        baud_code(AX_12A, 7_812)


def test_an_x_series_rate_not_in_its_table_lists_the_rates_it_has():
    """The refusal lists the e-Manual table's rates, comma-separated."""
    with pytest.raises(InputError, match=r"cannot be set to 250000 bps") as info:
        baud_code(XM430_W350, 250_000)
    assert str(info.value) == (
        "XM430-W350 cannot be set to 250000 bps; one of 9600, 57600, 115200, 1000000, "
        "2000000, 3000000, 4000000, 4500000"
    )


def test_an_id_taken_at_the_servos_own_rate_says_what_to_do_and_names_it():
    """Two servos at 57,600 bps (IDs 1 and 2), the one on ID 1 asked to take ID 2 at the
    same rate: refused, naming ID 2 (the one in the way) in the documented words; nothing
    changed."""
    sim = empty_bus()
    first = sim.attach(XM, 1)
    sim.attach(XM, 2)
    setup = setup_on(sim)
    found = next(f for f in setup.scan([57_600], (2.0,)) if f.servo_id == 1)
    with pytest.raises(ServoError, match=r"is already taken at 57600 bps") as info:
        setup.assign(found, 2, 57_600)
    assert str(info.value) == (
        "servo ID 2: ID 2 is already taken at 57600 bps: disconnect that servo or choose another ID"
    )
    assert info.value.servo_id == 2 and first.id == 1


def test_an_id_change_alone_of_a_servo_in_alarm_is_made_and_verified():
    """A servo that latched an overload keeps answering (with the Alert bit): its ID can be
    changed at its rate, and the result names it at the new ID."""
    sim = empty_bus()
    servo = sim.attach(XM, 4, baudrate=57_600)
    sim.faults.overload(4)
    setup = setup_on(sim)
    now = setup.assign(setup.find_one([57_600], (2.0,)), 8, 57_600)
    assert (now.servo_id, now.baudrate, servo.id) == (8, 57_600, 8)


class Deaf(simulator.InProcessPort):
    """Nothing gets through at 1 Mbps, either way."""

    def writePort(self, packet):
        return len(packet) if self.baudrate == 1_000_000 else super().writePort(packet)

    def readPort(self, length):
        data = super().readPort(length)
        return b"" if self.baudrate == 1_000_000 else data


def test_a_servo_lost_after_a_rate_change_says_what_to_try():
    sim = empty_bus()
    sim.attach(XM)
    found = setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    with pytest.raises(ServoError, match=r"answers at no baud rate") as info:
        setup_on(sim, Deaf).assign(found, 2, 1_000_000)
    assert str(info.value).endswith(
        "it runs most likely at 1000000 bps, which this adapter or cable does not carry: try a "
        "shorter cable or another adapter, then run setup again (it scans every rate)"
    )


def test_a_tcp_link_refuses_a_rate_change_and_says_where_to_set_servos_up():
    """A ``tcp://`` port carries the far end's rate: a servo moved to another rate could not
    be reached, so assign refuses, before any byte, and says how to set servos up."""
    sim = empty_bus()
    sim.attach(XM)
    found = setup_on(sim).find_one(baudrates=(57_600,), protocols=(2.0,))
    tcp = ServoSetup("tcp://127.0.0.1:9", line_rate=57_600)
    with pytest.raises(InputError, match=r"carries no baud rate of its own") as info:
        tcp.assign(found, 2, 1_000_000)
    assert str(info.value) == (
        "tcp://127.0.0.1:9 carries no baud rate of its own (a TCP link runs at the far end's "
        "57600 bps): a servo moved to 1000000 bps could not be reached; set servos up over a "
        "pty (`gimbalctl sim --pty`) or a serial adapter"
    )


def unknown_model_servo(sim, servo_id):
    servo = sim.attach(XM, servo_id)
    servo.poke(MODEL_NUMBER, 2, 4242)  # a Model Number no supported model has
    return servo


def test_a_servo_of_an_unknown_model_is_found_and_refused_by_its_id():
    """find_one of a servo whose Model Number gimbalctl does not know: ServoError naming the
    servo (its ID, "unknown (4242)") and that the model is not supported; assign of such a
    found servo refuses it the same way, before any write."""
    sim = empty_bus()
    unknown_model_servo(sim, 7)
    setup = setup_on(sim)
    with pytest.raises(ServoError, match=r"model not supported by gimbalctl") as info:
        setup.find_one([57_600], (2.0,))
    assert info.value.servo_id == 7
    assert str(info.value) == (
        "servo ID 7: ID 7 unknown (4242) (firmware 48) at 57600 bps, Protocol 2.0: model not "
        "supported by gimbalctl"
    )
    (found,) = setup.scan([57_600], (2.0,))
    with pytest.raises(ServoError, match=r": unknown model$") as info:
        setup.assign(found, 3, 57_600)
    assert info.value.servo_id == 7
    assert str(info.value) == (
        "servo ID 7: ID 7 unknown (4242) (firmware 48) at 57600 bps, Protocol 2.0: unknown model"
    )


def test_two_servos_found_are_listed_one_per_entry():
    sim = empty_bus()
    sim.attach(XM, 3)
    sim.attach(XM, 5, baudrate=115_200)
    with pytest.raises(BusError, match=r"servos answer .*: connect only one$") as info:
        setup_on(sim).find_one([57_600, 115_200], (2.0,))
    assert str(info.value) == (
        "2 servos answer (ID 3 XM430-W350 (firmware 48) at 57600 bps, Protocol 2.0; ID 5 "
        "XM430-W350 (firmware 48) at 115200 bps, Protocol 2.0): connect only one"
    )


def test_a_rate_the_port_refuses_is_skipped_and_the_scan_goes_on():
    """An adapter that cannot do 57,600 bps: that rate is skipped, the next ones are scanned
    (the servo at 1 Mbps is found)."""
    sim = empty_bus()
    sim.attach(XM, 6, baudrate=1_000_000)
    found = setup_on(sim, Refuses57600).scan([57_600, 115_200, 1_000_000], (2.0,))
    assert [(f.servo_id, f.baudrate) for f in found] == [(6, 1_000_000)]


def test_a_scan_of_given_ids_reports_only_those():
    """A Protocol 2.0 scan of IDs [5] with servos on IDs 1 and 5: only ID 5 (the factory-ID
    check belongs to the broadcast scan)."""
    sim = empty_bus()
    sim.attach(XM, 1)
    sim.attach(XM, 5)
    found = setup_on(sim).scan([57_600], (2.0,), ids=[5])
    assert [f.servo_id for f in found] == [5]


def test_after_a_rate_change_the_servo_is_where_assign_says_with_its_protocol():
    sim = empty_bus()
    sim.attach(XM, 3)
    setup = setup_on(sim)
    now = setup.assign(setup.find_one([57_600], (2.0,)), 4, 1_000_000)
    assert (now.servo_id, now.baudrate, now.protocol) == (4, 1_000_000, 2.0)
    assert now.describe() == "ID 4 XM430-W350 (firmware 48) at 1000000 bps, Protocol 2.0"


def test_protocol_1_ids_end_at_253():
    """docs/dynamixel.md: Protocol 1.0 IDs are 0-253 (254 is the broadcast ID): an AX-12A
    can be given 253, not 254."""
    sim = simulator.SimulatedBus({200: "AX-12A"}, baudrate=1_000_000, protocol=1.0)
    sim.detach(sim.servos[0])
    sim.attach("AX-12A", 5, baudrate=1_000_000)
    setup = setup_on(sim)
    found = setup.find_one([1_000_000], (1.0,))
    with pytest.raises(InputError, match=r"^servo ID must be an integer 0\.\.253, got 254$"):
        setup.assign(found, 254, 1_000_000)
    now = setup.assign(found, 253, 1_000_000)
    assert (now.servo_id, now.protocol) == (253, 1.0)
