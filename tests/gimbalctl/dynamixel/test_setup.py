"""Servo setup against factory-fresh simulated servos (ID 1 at 57,600 bps, plugged in one at a
time), through the real dynamixel-sdk: what the simulator emulates (hot-plugging, colliding
replies, baud-rate and ID changes taking effect as on a real servo, EEPROM locked by torque),
then :class:`ServoSetup`'s scan, assignment, verification and rollback with injected faults."""

from __future__ import annotations

import pytest
from dynamixel_sdk import PacketHandler
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS

import simulator
from gimbalctl.dynamixel.models import AX_12A, XM430_W350
from gimbalctl.dynamixel.setup import FoundServo, ServoSetup, baud_code
from gimbalctl.errors import BusError, InputError, ServoError

XM = "XM430-W350"
ACCESS_ERROR = 7


def empty_bus(protocol: float = 2.0) -> simulator.SimulatedBus:
    """A bus with nothing plugged in (a bus is built with one servo, which is unplugged)."""
    model = XM if protocol == 2.0 else "AX-12A"
    sim = simulator.SimulatedBus({200: model}, baudrate=1_000_000, protocol=protocol)
    sim.detach(sim.servos[0])
    return sim


def sdk_port(sim, baudrate):
    port = simulator.InProcessPort(sim)
    assert port.openPort() and port.setBaudRate(baudrate)
    return port


def setup_on(sim, port_class=simulator.InProcessPort) -> ServoSetup:
    return ServoSetup(lambda: port_class(sim), latency_ms=1)


# --- the simulator: what a real bus of fresh servos does ----------------------------------------


def test_a_fresh_servo_answers_as_id_1_at_57600_only():
    sim = empty_bus()
    sim.attach(XM)
    ph = PacketHandler(2.0)
    assert ph.ping(sdk_port(sim, 57_600), 1) == (1020, COMM_SUCCESS, 0)
    assert ph.ping(sdk_port(sim, 1_000_000), 1)[1] == COMM_RX_TIMEOUT


def test_two_servos_on_one_id_garble_each_others_replies():
    sim = empty_bus()
    sim.attach(XM, position=1000)
    sim.attach(XM, position=3000)
    ph = PacketHandler(2.0)
    port = sdk_port(sim, 57_600)
    # their Ping replies are the same bytes (same model and firmware): they look like one
    assert ph.ping(port, 1)[1] == COMM_SUCCESS
    # their positions differ: the overlapping replies fail the CRC
    assert ph.read4ByteTxRx(port, 1, 132)[1] == COMM_RX_CORRUPT
    # and both execute what is sent to ID 1
    assert ph.write1ByteTxRx(port, 1, 65, 1)[1] == COMM_SUCCESS
    assert [s.item_value("LED") for s in sim.servos] == [1, 1]


def test_broadcast_ping_replies_of_servos_sharing_an_id_collide():
    sim = empty_bus()
    sim.attach(XM)
    twin = sim.attach(XM)
    sim.attach(XM, 2)
    ph = PacketHandler(2.0)
    port = sdk_port(sim, 57_600)
    # the same bytes at the same moment: they look like one servo
    assert ph.broadcastPing(port) == ({1: [1020, 48], 2: [1020, 48]}, COMM_SUCCESS)
    twin.poke(6, 1, 44)  # another firmware: the merged reply fails its CRC
    assert ph.broadcastPing(port) == ({2: [1020, 48]}, COMM_SUCCESS)


def test_baud_rate_and_id_changes_take_effect_after_the_status_and_need_torque_off():
    sim = empty_bus()
    servo = sim.attach(XM)
    ph = PacketHandler(2.0)
    slow = sdk_port(sim, 57_600)
    assert ph.write1ByteTxRx(slow, 1, 64, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(slow, 1, 7, 2) == (COMM_SUCCESS, ACCESS_ERROR)  # EEPROM locked
    assert ph.write1ByteTxRx(slow, 1, 64, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(slow, 1, 7, 2) == (COMM_SUCCESS, 0)  # answered as ID 1
    assert ph.ping(slow, 1)[1] == COMM_RX_TIMEOUT
    assert ph.write1ByteTxRx(slow, 2, 8, 3) == (COMM_SUCCESS, 0)  # answered at 57,600
    assert ph.ping(slow, 2)[1] == COMM_RX_TIMEOUT
    assert ph.ping(sdk_port(sim, 1_000_000), 2)[1] == COMM_SUCCESS
    assert (servo.id, servo.baudrate) == (2, 1_000_000)


# --- ServoSetup ---------------------------------------------------------------------------------


def test_baud_codes_follow_the_emanual_tables():
    assert [baud_code(XM430_W350, b) for b in (9_600, 57_600, 1_000_000, 4_000_000)] == [0, 1, 3, 6]
    assert baud_code(AX_12A, 1_000_000) == 1  # 2 M / (1 + 1)
    assert baud_code(AX_12A, 57_600) == 34  # 2 M / 35 = 57,143: within 3 %
    with pytest.raises(InputError, match=r"XM430-W350 cannot be set to 250000 bps"):
        baud_code(XM430_W350, 250_000)


def test_find_one_finds_a_fresh_servo_wherever_it_is():
    sim = empty_bus()
    sim.attach(XM, 7, baudrate=115_200)
    found = setup_on(sim).find_one()
    assert (found.servo_id, found.baudrate, found.protocol) == (7, 115_200, 2.0)
    assert found.describe() == "ID 7 XM430-W350 (firmware 48) at 115200 bps, Protocol 2.0"


def test_find_one_finds_a_protocol_1_servo():
    sim = empty_bus(protocol=1.0)
    sim.attach("AX-12A", 5, baudrate=1_000_000)
    found = setup_on(sim).find_one(protocols=(2.0, 1.0))
    assert (found.servo_id, found.baudrate, found.protocol) == (5, 1_000_000, 1.0)
    assert found.info.model_name == "AX-12A"


def test_find_one_refuses_none_two_and_two_on_one_id():
    sim = empty_bus()
    with pytest.raises(BusError, match=r"no servo answers at any baud rate"):
        setup_on(sim).find_one()
    sim.attach(XM, 1)
    other = sim.attach(XM, 3, baudrate=1_000_000)
    with pytest.raises(BusError, match=r"2 servos answer .*ID 3 XM430-W350.*connect only one"):
        setup_on(sim).find_one()
    sim.detach(other)
    sim.attach(XM, 1, position=100)
    with pytest.raises(BusError, match=r"replies from ID 1 at 57600 bps collide"):
        setup_on(sim).find_one()
    sim.servos[-1].poke(6, 1, 44)  # and their Ping replies differ too
    with pytest.raises(BusError, match=r"garbled replies at 57600 bps, Protocol 2.0 \(two servos"):
        setup_on(sim).find_one()


def test_assign_sets_id_and_baud_with_torque_off_first():
    sim = empty_bus()
    servo = sim.attach(XM)
    servo.poke(64, 1, 1)  # torque on: EEPROM locked
    setup = setup_on(sim)
    now = setup.assign(setup.find_one(), 2, 1_000_000)
    assert (now.servo_id, now.baudrate) == (2, 1_000_000)
    assert (servo.id, servo.baudrate, servo.torque_enabled) == (2, 1_000_000, False)


def test_assign_refuses_an_id_that_is_taken_and_writes_nothing():
    sim = empty_bus()
    fresh = sim.attach(XM)
    sim.attach(XM, 2)
    setup = setup_on(sim)
    found = FoundServo(57_600, 2.0, setup.scan(ids=[1])[0].info)
    with pytest.raises(ServoError, match=r"ID 2 is already taken at 57600 bps"):
        setup.assign(found, 2, 1_000_000)
    assert (fresh.id, fresh.baudrate) == (1, 57_600)


class MuteAt(simulator.InProcessPort):
    """An adapter (or cable) that cannot receive at ``mute_baud``: servos hear what it sends,
    their replies are lost."""

    mute_baud = 1_000_000

    def readPort(self, length):  # the SDK's name
        data = super().readPort(length)
        return b"" if self.baudrate == self.mute_baud else data


class Deaf(MuteAt):
    """Nothing gets through at ``mute_baud``, either way."""

    def writePort(self, packet):  # the SDK's name
        if self.baudrate == self.mute_baud:
            return len(packet)
        return super().writePort(packet)


def test_a_baud_change_that_does_not_verify_is_rolled_back():
    sim = empty_bus()
    servo = sim.attach(XM)
    found = setup_on(sim).find_one()
    with pytest.raises(ServoError, match=r"rolled back: the servo is ID 2 at 57600 bps"):
        setup_on(sim, MuteAt).assign(found, 2, 1_000_000)
    assert (servo.id, servo.baudrate) == (2, 57_600)
    again = setup_on(sim).find_one()  # and where the message says
    assert (again.servo_id, again.baudrate) == (2, 57_600)


def test_a_rollback_that_cannot_get_through_says_where_the_servo_must_be():
    sim = empty_bus()
    servo = sim.attach(XM)
    found = setup_on(sim).find_one()
    with pytest.raises(
        ServoError,
        match=r"ID 2 answers at no baud rate .* most likely at "
        r"1000000 bps",
    ):
        setup_on(sim, Deaf).assign(found, 2, 1_000_000)
    assert (servo.id, servo.baudrate) == (2, 1_000_000)
    assert setup_on(sim).find_one().baudrate == 1_000_000  # true: a good adapter finds it


def test_a_lost_status_reply_of_the_baud_write_is_verified_not_trusted():
    sim = empty_bus()
    servo = sim.attach(XM)

    rules = []

    class LoseBaudStatus(simulator.InProcessPort):
        def writePort(self, packet):
            data = bytes(packet)
            if data[:3] == b"\xff\xff\xfd" and data[7:9] == b"\x03\x08":  # WRITE to Baud Rate
                rules.append(self.bus.faults.drop_reply(nth=1))
            return super().writePort(packet)

    now = setup_on(sim, LoseBaudStatus).assign(setup_on(sim).find_one(), 3, 2_000_000)
    assert rules[0].fired == 1  # the status of the baud write was lost (the retry, sent at
    # 57,600 bps to a servo already at 2 Mbps, went unheard)
    assert (now.servo_id, now.baudrate) == (3, 2_000_000)
    assert (servo.id, servo.baudrate) == (3, 2_000_000)


def test_no_rate_change_over_a_tcp_link():
    """A TCP link runs at the far end's rate (issue 22): moving a servo to another rate would
    strand it, so assign refuses before any byte goes out (nothing listens on the port)."""
    from gimbalctl.dynamixel.models import get_model
    from gimbalctl.dynamixel.servos import ServoInfo
    from gimbalctl.dynamixel.setup import FoundServo, ServoSetup
    from gimbalctl.errors import InputError

    model = get_model("XM430-W350")
    found = FoundServo(1_000_000, 2.0, ServoInfo(1, model.model_number, model, 48))
    setup = ServoSetup("socket://127.0.0.1:9", line_rate=1_000_000)
    assert setup.fixed_rate == 1_000_000
    with pytest.raises(InputError, match="carries no baud rate of its own"):
        setup.assign(found, 2, 57_600)
    assert ServoSetup("/dev/ttyUSB0", line_rate=1_000_000).fixed_rate is None
