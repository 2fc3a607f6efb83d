"""Control-table rules: Shutdown and the alert bit, Reboot, Bus Watchdog, Registered
Instruction, Status Return Level, Return Delay Time (on the virtual clock), Factory Reset."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from simulator import framing

TORQUE, GOAL, PRESENT, HW_ERROR = 64, 116, 132, 70
OK = sdk.COMM_SUCCESS


def test_overheating_shuts_down_with_alert_until_reboot(bus, port, ph):
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    bus.faults.overheat(1)  # 5 °C above the Temperature Limit (80 °C)
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (0, OK, 0x80)  # torque off, alert bit
    assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0x04, OK, 0x80)
    assert ph.ping(port, 1) == (1020, OK, 0x80)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0x81)  # Result Fail + alert
    bus.servo(1).temperature = 40.0  # cooling does not clear the latch
    assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0x04, OK, 0x80)
    assert ph.reboot(port, 1) == (OK, 0x80)  # answered before rebooting
    assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0, OK, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert [ph.ping(port, i)[2] for i in (2, 3)] == [0, 0]  # the others never alerted


def test_reboot_relatches_when_the_condition_persists(bus, port, ph):
    bus.faults.overload(2)
    assert ph.read1ByteTxRx(port, 2, HW_ERROR) == (0x20, OK, 0x80)
    ph.reboot(port, 2)
    assert ph.read1ByteTxRx(port, 2, HW_ERROR) == (0x20, OK, 0x80)
    bus.servo(2).clear_injected_errors()
    ph.reboot(port, 2)
    assert ph.read1ByteTxRx(port, 2, HW_ERROR) == (0, OK, 0)


def test_condition_not_in_shutdown_does_not_shut_down(bus, port, ph):
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    bus.servo(1).voltage = 8.0  # below Min Voltage Limit 9.5 V; Shutdown 0x34 lacks bit 0
    assert ph.read1ByteTxRx(port, 1, TORQUE) == (1, OK, 0)
    ph.write1ByteTxRx(port, 1, TORQUE, 0)
    ph.write1ByteTxRx(port, 1, 63, 0x35)  # now enable the input-voltage bit
    assert ph.read1ByteTxRx(port, 1, HW_ERROR) == (0x01, OK, 0x80)


def test_bus_watchdog_stops_and_locks_goals(bus, port, ph):
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write4ByteTxRx(port, 1, 112, 50)  # Profile Velocity: a slow, long move
    assert ph.write1ByteTxRx(port, 1, 98, 5) == (OK, 0)  # 5 × 20 ms = 100 ms
    start = bus.servo(1).present_position
    assert ph.write4ByteTxRx(port, 1, GOAL, start - 2000) == (OK, 0)
    t_last = bus.recorder.instructions[-1].t
    servo = bus.servo(1)
    bus.clock.advance_to(t_last + 0.099)
    assert servo.item_value("Bus Watchdog") == 5 and bus.servo(1).moving
    bus.clock.advance_to(t_last + 0.101)
    stopped_at = bus.servo(1).present_position
    assert bus.servo(1).item_value("Bus Watchdog") == -1
    bus.clock.advance(1.0)
    assert bus.servo(1).present_position == stopped_at  # it stopped at the trip
    assert stopped_at == pytest.approx(start - 0.100 * 50 / 64 * 1000, abs=2)
    assert ph.read1ByteTxRx(port, 1, 98) == (0xFF, OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, start) == (OK, 4)  # Data Range Error
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (OK, 0)  # clears the watchdog error
    assert ph.write4ByteTxRx(port, 1, GOAL, start) == (OK, 0)


def test_bus_watchdog_is_fed_by_traffic(bus, port, ph):
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write1ByteTxRx(port, 1, 98, 3)  # 60 ms
    for _ in range(20):
        bus.clock.advance(0.050)
        assert ph.read4ByteTxRx(port, 1, PRESENT)[1:] == (OK, 0)
    assert bus.servo(1).item_value("Bus Watchdog") == 3


def test_registered_instruction_and_action(bus, port, ph):
    assert ph.regWriteTxRx(port, 2, 65, 1, [1]) == (OK, 0)
    assert ph.read1ByteTxRx(port, 2, 69) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 2, 65) == (0, OK, 0)
    assert ph.action(port, sdk.BROADCAST_ID) == OK
    assert ph.read1ByteTxRx(port, 2, 65) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 2, 69) == (0, OK, 0)
    reply = bus.exchange(framing.instruction2(2, 0x05))  # Action with nothing registered
    assert reply == framing.status2(2, 0x02)


def test_status_return_level(bus, port, ph):
    ph.write1ByteTxRx(port, 1, 68, 1)
    assert ph.write1ByteTxRx(port, 1, 65, 1)[0] == sdk.COMM_RX_TIMEOUT  # no status for write
    assert ph.read1ByteTxRx(port, 1, 65) == (1, OK, 0)  # but for read, and it was written
    ph.write1ByteTxRx(port, 1, 68, 0)
    assert ph.read1ByteTxRx(port, 1, 65)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 1) == (1020, OK, 0)  # ping always answers
    bus.servo(1).poke(68, 1, 2)
    assert ph.write1ByteTxRx(port, 1, 65, 0) == (OK, 0)


def test_broadcast_read_and_write_get_no_status(bus):
    assert bus.exchange(framing.instruction2(0xFE, 0x02, bytes([132, 0, 4, 0]))) == b""
    assert bus.exchange(framing.instruction2(0xFE, 0x03, bytes([65, 0, 1]))) == b""
    assert [bus.servo(i).item_value("LED") for i in (1, 2, 3)] == [1, 1, 1]


@pytest.mark.parametrize("rdt", [0, 250])
def test_return_delay_time_on_the_virtual_clock(bus, port, ph, rdt):
    for i in (1, 2, 3):
        bus.servo(i).poke(9, 1, rdt)
    t0 = bus.clock.now()
    assert ph.ping(port, 1)[1] == OK
    # 10-byte ping + RDT (× 2 µs) + 14-byte status, 10 µs per byte at 1 Mbps
    assert bus.clock.now() - t0 == pytest.approx(24e-5 + rdt * 2e-6, abs=1e-9)
    gr = sdk.GroupSyncRead(port, ph, PRESENT, 4)
    for i in (1, 2, 3):
        gr.addParam(i)
    t0 = bus.clock.now()
    assert gr.txRxPacket() == OK
    # 17-byte Sync Read + 3 × (RDT + 15-byte status)
    assert bus.clock.now() - t0 == pytest.approx(17e-5 + 3 * (rdt * 2e-6 + 15e-5), abs=1e-9)


def test_factory_reset_options(bus, port, ph):
    ph.write1ByteTxRx(port, 3, 9, 0)
    assert ph.factoryReset(port, 3, 0x02) == (OK, 0)  # all but ID and baud rate
    assert ph.read1ByteTxRx(port, 3, 9) == (250, OK, 0)
    assert ph.factoryReset(port, 3, 0xFF) == (OK, 0)  # everything: ID 1, 57600 bps
    assert sorted(s.id for s in bus.servos) == [1, 1, 2]
    assert bus.servos[2].baudrate == 57600
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.factoryReset(port, 1, 0x01) == (OK, 1)  # Result Fail with torque on
    broadcast_all = framing.instruction2(0xFE, 0x06, b"\xff")
    assert bus.exchange(broadcast_all) == b""
    assert bus.servo(2).item_value("Return Delay Time") == 250


def test_clear_is_refused_while_moving(bus, port, ph):
    ph.write1ByteTxRx(port, 1, 11, 4)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    ph.write4ByteTxRx(port, 1, 112, 100)
    ph.write4ByteTxRx(port, 1, GOAL, 3 * 4096)
    assert ph.clearMultiTurn(port, 1) == (OK, 1)
    bus.clock.advance(10.0)
    assert ph.clearMultiTurn(port, 1) == (OK, 0)
    assert ph.read4ByteTxRx(port, 1, PRESENT)[0] == 0


def test_indirect_address_reads_the_target(bus, port, ph):
    for k, addr in enumerate(range(132, 136)):
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, addr) == (OK, 0)
    ph.write2ByteTxRx(port, 1, 176, 146)  # Indirect Address 5 -> Present Temperature
    bus.servo(1).temperature = 44
    data, result, error = ph.readTxRx(port, 1, 224, 5)
    assert (result, error) == (OK, 0)
    assert int.from_bytes(bytes(data[:4]), "little") == bus.servo(1).present_position
    assert data[4] == 44


def test_indirect_data_writes_reach_the_target(bus, port, ph):
    for k in range(4):
        ph.write2ByteTxRx(port, 2, 168 + 2 * k, GOAL + k)  # Indirect 1-4 -> Goal Position
    ph.write2ByteTxRx(port, 2, 176, 65)  # Indirect 5 -> LED
    ph.write1ByteTxRx(port, 2, TORQUE, 1)
    assert ph.writeTxRx(port, 2, 224, 5, [0x00, 0x09, 0, 0, 1]) == (OK, 0)
    assert bus.servo(2).item_value("Goal Position") == 0x900
    assert bus.servo(2).item_value("LED") == 1
    assert [(g.position, g.instruction) for g in bus.recorder.goals_for(2)] == [(0x900, 0x03)]
    assert ph.writeTxRx(port, 2, 224, 2, [0, 9]) == (OK, 5)  # half of Goal Position
    assert ph.writeTxRx(port, 2, 224, 4, [0xFF, 0xFF, 0, 0]) == (OK, 6)  # past Max Position


def test_control_table_backup_store_and_restore(bus, port, ph):
    backup = bytes([0x01, 0x43, 0x54, 0x52, 0x4C])
    restore = bytes([0x02, 0x43, 0x54, 0x52, 0x4C])
    ph.write1ByteTxRx(port, 1, 9, 12)
    assert bus.exchange(framing.instruction2(1, 0x20, backup)) == framing.status2(1, 0)
    assert bus.servo(1).item_value("Backup Ready") == 1
    ph.write1ByteTxRx(port, 1, 9, 99)
    assert bus.exchange(framing.instruction2(1, 0x20, restore)) == framing.status2(1, 0)
    assert ph.read1ByteTxRx(port, 1, 9) == (12, OK, 0)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert bus.exchange(framing.instruction2(1, 0x20, backup)) == framing.status2(1, 0x01)
