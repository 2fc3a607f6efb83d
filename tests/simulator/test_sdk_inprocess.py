"""The stock dynamixel-sdk as the client of the in-process port: it must not tell the simulator
from three servos on a U2D2 (docs/dynamixel.md §1)."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

import simulator
from simulator import framing

GOAL, PRESENT, TORQUE = 116, 132, 64


def u32(value: int) -> list[int]:
    return list((value & 0xFFFFFFFF).to_bytes(4, "little"))


def test_ping_and_broadcast_ping_report_model_numbers(ph, make_bus, open_port):
    bus = make_bus({1: "XM430-W350", 2: "XL430-W250", 5: "XM430-W350"})
    port = open_port(bus)
    assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 2) == (1060, sdk.COMM_SUCCESS, 0)
    _model, result, _ = ph.ping(port, 3)
    assert result == sdk.COMM_RX_TIMEOUT
    found, result = ph.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS
    assert found == {1: [1020, 48], 2: [1060, 48], 5: [1020, 48]}


@pytest.mark.parametrize(("addr", "size", "value"), [(65, 1, 1), (84, 2, 1234), (112, 4, 300)])
def test_read_write_1_2_4_bytes(port, ph, addr, size, value):
    write = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
    read = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
    assert write(port, 2, addr, value) == (sdk.COMM_SUCCESS, 0)
    assert read(port, 2, addr) == (value, sdk.COMM_SUCCESS, 0)


def test_negative_values_read_back_unsigned(port, ph):
    ph.write1ByteTxRx(port, 1, 11, 4)  # extended position: negative goals allowed
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write4ByteTxRx(port, 1, GOAL, (-1000) & 0xFFFFFFFF) == (sdk.COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, GOAL) == (2**32 - 1000, sdk.COMM_SUCCESS, 0)


def test_sync_write_then_sync_read_and_fast_sync_read(bus, port, ph):
    for i in (1, 2, 3):
        ph.write1ByteTxRx(port, i, TORQUE, 1)
    gw = sdk.GroupSyncWrite(port, ph, GOAL, 4)
    for i in (1, 2, 3):
        assert gw.addParam(i, u32(1000 * i))
    assert gw.txPacket() == sdk.COMM_SUCCESS
    assert [bus.servo(i).item_value("Goal Position") for i in (1, 2, 3)] == [1000, 2000, 3000]
    bus.clock.advance(5.0)  # Profile Velocity 0: the servos move at their Velocity Limit
    gr = sdk.GroupSyncRead(port, ph, PRESENT, 4)
    for i in (1, 2, 3):
        gr.addParam(i)
    assert gr.txRxPacket() == sdk.COMM_SUCCESS
    assert [gr.getData(i, PRESENT, 4) for i in (1, 2, 3)] == [1000, 2000, 3000]
    assert gr.fastSyncRead() == sdk.COMM_SUCCESS
    assert [gr.getData(i, PRESENT, 4) for i in (1, 2, 3)] == [1000, 2000, 3000]


def test_bulk_read_write_and_fast_bulk_read(bus, port, ph):
    bw = sdk.GroupBulkWrite(port, ph)
    assert bw.addParam(1, 112, 4, u32(123))
    assert bw.addParam(2, 65, 1, [1])
    assert bw.addParam(3, 84, 2, [0x34, 0x12])
    assert bw.txPacket() == sdk.COMM_SUCCESS
    bus.servo(2).temperature = 41
    br = sdk.GroupBulkRead(port, ph)
    br.addParam(1, 112, 4)
    br.addParam(2, 146, 1)
    br.addParam(3, 84, 2)
    for call in (br.txRxPacket, br.fastBulkRead):
        assert call() == sdk.COMM_SUCCESS
        assert [br.getData(1, 112, 4), br.getData(2, 146, 1), br.getData(3, 84, 2)] == [
            123, 41, 0x1234]


def test_eeprom_locked_while_torque_on(port, ph):
    assert ph.write1ByteTxRx(port, 1, 9, 0) == (sdk.COMM_SUCCESS, 0)  # Return Delay Time
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write1ByteTxRx(port, 1, 9, 10) == (sdk.COMM_SUCCESS, 7)  # Access Error
    assert ph.read1ByteTxRx(port, 1, 9) == (0, sdk.COMM_SUCCESS, 0)
    ph.write1ByteTxRx(port, 1, TORQUE, 0)
    assert ph.write1ByteTxRx(port, 1, 9, 10) == (sdk.COMM_SUCCESS, 0)


def test_goal_outside_position_limits_is_data_limit_error(bus, port, ph):
    ph.write4ByteTxRx(port, 1, 48, 3000)  # Max Position Limit
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3001) == (sdk.COMM_SUCCESS, 6)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (sdk.COMM_SUCCESS, 0)
    assert [g.position for g in bus.recorder.goals_for(1)] == [3000]


def test_goal_limit_clamp_option(ph, make_bus, open_port):
    bus = make_bus({1: "XM430-W350"}, goal_limit="clamp")
    port = open_port(bus)
    ph.write4ByteTxRx(port, 1, 48, 3000)
    ph.write1ByteTxRx(port, 1, TORQUE, 1)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3500) == (sdk.COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, GOAL) == (3000, sdk.COMM_SUCCESS, 0)


@pytest.mark.parametrize(("addr", "size", "value", "error"), [
    (0, 2, 1, 7),  # Model Number is read-only: Access Error
    (14, 2, 1, 7),  # undefined address: Access Error
    (116, 2, 100, 5),  # 2 bytes to a 4-byte item: Data Length Error
    (68, 1, 3, 4),  # Status Return Level 3: Data Range Error
    (11, 1, 2, 4),  # Operating Mode 2 does not exist: Data Range Error
])
def test_write_errors(port, ph, addr, size, value, error):
    write = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx}[size]
    assert write(port, 1, addr, value) == (sdk.COMM_SUCCESS, error)


def test_read_of_undefined_address_is_access_error_without_params(bus, port, ph):
    assert bus.exchange(framing.instruction2(1, 2, bytes([14, 0, 2, 0]))) == framing.status2(1, 7)
    assert bus.exchange(framing.instruction2(1, 2, bytes([132, 0, 0, 0]))) == framing.status2(1, 7)
    _data, result, error = ph.readTxRx(port, 1, 14, 2)
    assert (result, error) == (sdk.COMM_SUCCESS, 7)


def test_crc_error_on_a_corrupted_instruction(bus, port, ph):
    bus.faults.corrupt_instruction(nth=1)
    assert ph.write1ByteTxRx(port, 1, 65, 1) == (sdk.COMM_SUCCESS, 3)  # CRC Error
    assert ph.read1ByteTxRx(port, 1, 65) == (0, sdk.COMM_SUCCESS, 0)  # nothing was written


def test_status_that_needs_byte_stuffing_arrives_intact(bus, port, ph):
    bus.servo(1).poke(20, 4, -131073)  # Homing Offset bytes FF FF FD FF
    raw = bus.exchange(framing.instruction2(1, 2, bytes([20, 0, 4, 0])))
    assert b"\xff\xff\xfd\xfd\xff" in raw  # stuffed on the wire
    assert ph.read4ByteTxRx(port, 1, 20) == ((-131073) & 0xFFFFFFFF, sdk.COMM_SUCCESS, 0)


def test_fast_sync_read_reply_is_not_stuffed(bus):
    bus.servo(2).poke(20, 4, -131073)
    raw = bus.exchange(framing.instruction2(0xFE, 0x8A, bytes([20, 0, 4, 0, 1, 2])))
    assert raw[5] | (raw[6] << 8) == len(raw) - 7
    assert b"\xff\xff\xfd\xff" in raw and b"\xff\xff\xfd\xfd" not in raw


def test_missing_reply_times_out_in_virtual_time(bus, port, ph):
    t0 = bus.clock.now()
    _, result, _ = ph.ping(port, 9)
    assert result == sdk.COMM_RX_TIMEOUT
    # the SDK's budget: 11 bytes x 10 us + 2 x LATENCY_TIMER (16 ms) + 2 ms, after the 10-byte ping
    assert bus.clock.now() - t0 == pytest.approx(10e-5 + 11e-5 + 0.034, abs=1e-6)


def test_latency_timer_monkeypatch_is_honoured(bus, port, ph, monkeypatch):
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 1)
    t0 = bus.clock.now()
    ph.ping(port, 9)
    assert bus.clock.now() - t0 == pytest.approx(10e-5 + 11e-5 + 0.004, abs=1e-6)


def test_group_sync_read_fails_as_a_whole_when_one_servo_is_absent(bus, port, ph):
    bus.faults.set_absent(2)
    gr = sdk.GroupSyncRead(port, ph, PRESENT, 4)
    for i in (1, 2, 3):
        gr.addParam(i)
    assert gr.txRxPacket() == sdk.COMM_RX_TIMEOUT
    assert gr.fastSyncRead() == sdk.COMM_RX_CORRUPT  # the packet stops before ID 2's segment
    bus.faults.set_absent(2, False)
    assert gr.txRxPacket() == sdk.COMM_SUCCESS


def test_port_at_the_wrong_baud_rate_gets_no_answer(bus, ph, open_port):
    port = open_port(bus, 57600)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_baud_rate_change_takes_effect(bus, ph, open_port):
    port = open_port(bus)
    assert ph.write1ByteTxRx(port, 1, 8, 4) == (sdk.COMM_SUCCESS, 0)  # 2 Mbps
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(2_000_000)
    assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)


def test_id_change(bus, port, ph):
    assert ph.write1ByteTxRx(port, 3, 7, 9) == (sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 3)[1] == sdk.COMM_RX_TIMEOUT
    assert ph.ping(port, 9) == (1020, sdk.COMM_SUCCESS, 0)
    assert bus.servo(9).id == 9


def test_garbage_before_a_packet_is_skipped(bus, port, ph):
    port.writePort(b"\x00\xff\x12\xff\xff\xfd\x00\x01\xff\xff")  # junk with a false header
    bus.clock.advance(0.01)  # a gap longer than the inter-byte timeout
    assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)


def test_unknown_instruction_is_instruction_error(bus):
    reply = bus.exchange(framing.instruction2(1, 0x77))
    assert reply == framing.status2(1, 0x02)


def test_servo_api_and_unknown_id(bus):
    with pytest.raises(simulator.SimulatorConfigError, match="ID 8"):
        bus.servo(8)
    servo = bus.servo(1)
    servo.poke(65, 1, 1)
    assert servo.read(65, 1) == 1
    with pytest.raises(simulator.SimulatorConfigError, match="size 3"):
        servo.read(65, 3)


def test_unstuffed_instruction_resyncs_or_is_accepted(make_bus, open_port, ph):
    """The SDK sends FF FF FD in params unstuffed (reference §1.6 B1): by default the servo
    sees a false header and the write is lost; ``unstuffed="accept"`` takes it by its LEN."""
    value = (-131073) & 0xFFFFFFFF  # FF FF FD FF
    strict = make_bus({1: "XM430-W350"})
    port = open_port(strict)
    assert ph.write4ByteTxRx(port, 1, 20, value)[0] == sdk.COMM_RX_TIMEOUT
    assert strict.servo(1).item_value("Homing Offset") == 0
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS  # and the bus carries on
    lenient = make_bus({1: "XM430-W350"}, unstuffed="accept")
    port = open_port(lenient)
    assert ph.write4ByteTxRx(port, 1, 20, value) == (sdk.COMM_SUCCESS, 0)
    assert lenient.servo(1).item_value("Homing Offset") == -131073
    stuffed = framing.instruction2(1, 0x03, bytes([20, 0]) + value.to_bytes(4, "little"))
    assert strict.exchange(stuffed) == framing.status2(1, 0)  # stuffed properly: accepted
    assert strict.servo(1).item_value("Homing Offset") == -131073


def test_a_clock_with_only_now_and_sleep_works(ph):
    class SleepOnly:
        def __init__(self):
            self.t = 0.0

        def now(self):
            return self.t

        def sleep(self, seconds):
            self.t += max(0.0, seconds)

    clock = SleepOnly()
    bus = simulator.SimulatedBus({1: "XM430-W350"}, clock=clock)
    port = simulator.InProcessPort(bus)
    port.openPort()
    assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert clock.t > 0.034
