"""Factory-fresh mode (``[simulator] factory = true``, ``--factory``; issue 22): the config's
servos come out of the box one at a time as ID 1 at 57,600 bps with torque off and EEPROM
defaults, and each answers only at its own baud rate and protocol. Driven by the stock SDK."""

import tomllib

import dynamixel_sdk as sdk
import pytest

import simulator

BAUD_RATE, TORQUE_ENABLE, RETURN_DELAY = 8, 64, 9  # XM430-W350 control table (e-Manual)


@pytest.fixture
def box():
    doc = tomllib.loads(simulator_config())
    return simulator.SimulatedBus.from_mapping(doc)


def simulator_config() -> str:
    joints = "".join(
        f'[[joint]]\nid = {i}\nmodel = "XM430-W350"\nzero_tick = {2000 + i}\n' for i in (1, 2, 3)
    )
    return f"[bus]\nbaudrate = 1000000\nprotocol = 2.0\n{joints}[simulator]\nfactory = true\n"


def port_at(bus, baud):
    port = simulator.InProcessPort(bus)
    assert port.openPort() and port.setBaudRate(baud)
    return port


def test_one_fresh_servo_at_the_factory_rate_and_nowhere_else(box):
    ph = sdk.PacketHandler(2.0)
    assert [(s.id, s.baudrate) for s in box.servos] == [(1, 57_600)]
    found, result = ph.broadcastPing(port_at(box, 57_600))
    assert result == sdk.COMM_SUCCESS and list(found) == [1] and found[1][0] == 1020
    for baud in (1_000_000, 115_200, 9_600):  # silence at every other rate
        assert ph.ping(port_at(box, baud), 1)[1] == sdk.COMM_RX_TIMEOUT
    assert sdk.PacketHandler(1.0).ping(port_at(box, 57_600), 1)[1] == sdk.COMM_RX_TIMEOUT
    port = port_at(box, 57_600)
    assert ph.read1ByteTxRx(port, 1, TORQUE_ENABLE)[:2] == (0, sdk.COMM_SUCCESS)
    assert ph.read1ByteTxRx(port, 1, RETURN_DELAY)[:2] == (250, sdk.COMM_SUCCESS)  # default
    assert ph.read1ByteTxRx(port, 1, BAUD_RATE)[:2] == (1, sdk.COMM_SUCCESS)  # 57,600


def test_the_next_servo_goes_in_when_the_host_looks_for_one(box):
    ph = sdk.PacketHandler(2.0)
    slow = port_at(box, 57_600)
    ph.broadcastPing(slow)  # the fresh one is still there: nothing more is plugged in
    assert len(box.servos) == 1
    assert ph.write1ByteTxRx(slow, 1, 7, 2)[0] == sdk.COMM_SUCCESS  # ID 2, still 57,600 bps
    ph.write1ByteTxOnly(slow, 2, BAUD_RATE, 3)  # -> 1 Mbps (its reply is at the new rate)
    assert len(box.servos) == 1  # unicast traffic plugs nothing in (setup's checks are unicast)
    found, _ = ph.broadcastPing(port_at(box, 57_600))  # the next setup step looks for one
    assert list(found) == [1] and len(box.servos) == 2  # the second servo, fresh
    assert ph.ping(port_at(box, 1_000_000), 2)[1] == sdk.COMM_SUCCESS  # the first, moved
    assert box.servos[1].present_position == 2002  # where its joint's servo was
    ph.broadcastPing(port_at(box, 57_600))
    assert len(box.servos) == 2  # the second is still fresh: the third stays in the box


def test_a_servo_set_up_at_the_factory_rate_counts_as_set_up(box):
    ph = sdk.PacketHandler(2.0)
    slow = port_at(box, 57_600)
    assert ph.write1ByteTxRx(slow, 1, 7, 5)[0] == sdk.COMM_SUCCESS  # ID 5, rate kept
    found, _ = ph.broadcastPing(slow)
    assert sorted(found) == [1, 5] and len(box.servos) == 2


def test_factory_mode_needs_protocol_2():
    doc = tomllib.loads(simulator_config().replace("protocol = 2.0", "protocol = 1.0")
                        .replace("XM430-W350", "AX-12A"))
    with pytest.raises(simulator.SimulatorConfigError, match=r"simulator\.factory"):
        simulator.SimulatedBus.from_mapping(doc)
