"""Protocol 1.0 (AX-12A) with the stock SDK's Protocol1PacketHandler as the client."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

import simulator

OK, TIMEOUT = sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT
TORQUE, GOAL, SPEED, PRESENT, MOVING = 24, 30, 32, 36, 46


@pytest.fixture
def ax():
    bus = simulator.SimulatedBus({1: "AX-12A", 2: "AX-12A"}, protocol=1.0,
                                 positions={1: 512, 2: 512})
    port = simulator.InProcessPort(bus)
    assert port.openPort()
    return bus, port, sdk.PacketHandler(1.0)


def test_ping_reads_the_model_number(ax):
    _bus, port, ph = ax
    assert ph.ping(port, 1) == (12, OK, 0)
    assert ph.ping(port, 3)[1] == TIMEOUT


def test_protocol_2_packets_get_no_answer(ax):
    _bus, port, _ = ax
    assert sdk.PacketHandler(2.0).ping(port, 1)[1] == TIMEOUT


def test_read_write_and_motion_at_moving_speed(ax):
    bus, port, ph = ax
    assert ph.write1ByteTxRx(port, 1, 25, 1) == (OK, 0)
    assert ph.read1ByteTxRx(port, 1, 25) == (1, OK, 0)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write2ByteTxRx(port, 1, SPEED, 100)  # 100 × 0.111 rev/min
    assert ph.write2ByteTxRx(port, 1, GOAL, 712) == (OK, 0)
    t_goal = bus.recorder.goals_for(1)[-1].t
    # 200 ticks at 100 × 0.111 rev/min × 1228.8 ticks/rev ÷ 60000 ms/min
    duration = 200 / (100 * 0.111 * 1228.8 / 60000) / 1000
    bus.clock.advance_to(t_goal + duration / 2)
    assert ph.read2ByteTxRx(port, 1, PRESENT)[0] == pytest.approx(612, abs=1)
    assert ph.read1ByteTxRx(port, 1, MOVING)[0] == 1
    speed = ph.read2ByteTxRx(port, 1, 38)[0]
    assert speed == 100  # 0..1023: CCW, towards higher positions (bit 10 would mean CW)
    bus.clock.advance_to(t_goal + duration + 0.001)
    assert ph.read2ByteTxRx(port, 1, PRESENT) == (712, OK, 0)
    assert ph.read1ByteTxRx(port, 1, MOVING)[0] == 0


def test_sync_write(ax):
    bus, port, ph = ax
    gw = sdk.GroupSyncWrite(port, ph, GOAL, 2)
    gw.addParam(1, [0x00, 0x01])
    gw.addParam(2, [0x00, 0x02])
    assert gw.txPacket() == OK
    assert [bus.servo(i).item_value("Goal Position") for i in (1, 2)] == [256, 512]


def test_angle_limit_error(ax):
    _bus, port, ph = ax
    ph.write2ByteTxRx(port, 1, 6, 100)
    ph.write2ByteTxRx(port, 1, 8, 900)
    assert ph.write2ByteTxRx(port, 1, GOAL, 950) == (OK, 0x02)
    assert ph.write2ByteTxRx(port, 1, GOAL, 1024) == (OK, 0x08)  # out of range
    assert ph.write2ByteTxRx(port, 1, GOAL, 800) == (OK, 0)


def test_eeprom_lock(ax):
    _bus, port, ph = ax
    assert ph.write1ByteTxRx(port, 2, 5, 0) == (OK, 0)  # EEPROM writable with torque on, too
    ph.write1ByteTxRx(port, 2, 47, 1)  # Lock
    assert ph.write1ByteTxRx(port, 2, 5, 10) == (OK, 0x08)
    assert ph.read1ByteTxRx(port, 2, 5) == (0, OK, 0)


def test_overheating_error_bit_and_shutdown(ax):
    bus, port, ph = ax
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    bus.faults.overheat(1)
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, OK, 0x04)
    bus.servo(1).temperature = 40
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, OK, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)


def test_checksum_error(ax):
    bus, port, ph = ax
    bus.faults.corrupt_instruction(nth=1)
    assert ph.write1ByteTxRx(port, 1, 25, 1) == (OK, 0x10)


def test_status_return_level(ax):
    _bus, port, ph = ax
    ph.write1ByteTxRx(port, 1, 16, 1)
    assert ph.write1ByteTxRx(port, 1, 25, 1)[0] == TIMEOUT
    assert ph.read1ByteTxRx(port, 1, 25) == (1, OK, 0)


def test_bulk_read_with_raw_sdk_calls(ax):
    """The SDK's P1.0 GroupBulkRead is broken (TypeError, reference B5): drive txPacket/readRx."""
    _bus, port, ph = ax
    ph.write2ByteTxRx(port, 1, GOAL, 300)
    params = [0x00, 2, 1, GOAL, 2, 2, PRESENT]
    tx = [0xFF, 0xFF, 0xFE, len(params) + 2, 0x92, *params, 0]
    assert ph.txPacket(port, tx) == OK
    port.setPacketTimeout(16)
    assert ph.readRx(port, 1, 2) == ([44, 1], OK, 0)
    assert ph.readRx(port, 2, 2) == ([0, 2], OK, 0)
