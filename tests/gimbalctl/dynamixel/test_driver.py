"""DynamixelBus end to end against the simulator (which the real dynamixel-sdk also talks to)."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from dynamixel_sdk import PacketHandler
from dynamixel_sdk.robotis_def import COMM_PORT_BUSY

import simulator
from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.errors import (
    BusError,
    BusTimeoutError,
    CorruptReplyError,
    InputError,
    LimitError,
    ModelMismatchError,
    ServoAlarmError,
    ServoStatusError,
)

XM = "XM430-W350"
SYNC_WRITE, SYNC_READ, FAST_SYNC_READ, WRITE = 0x83, 0x82, 0x8A, 0x03


def writes_to(sim, address):
    """Unicast Write instructions the simulator received for ``address``."""
    return [
        r
        for r in sim.recorder.instructions_with(WRITE)
        if struct.unpack_from("<H", r.params)[0] == address
    ]


# --- connect ---------------------------------------------------------------------------------


def test_connect_configures_every_servo_and_enables_torque(sim, make_bus):
    dxl = make_bus()
    report = dxl.connect()
    assert sorted(report.servos) == [1, 2, 3]
    assert all(info.model_number == 1020 for info in report.servos.values())
    assert report.fast_sync_read is True
    for sid in (1, 2, 3):
        servo = sim.servo(sid)
        assert servo.item_value("Return Delay Time") == 0
        assert servo.item_value("Torque Enable") == 1
        assert servo.item_value("Goal Position") == servo.present_position
        assert servo.item_value("Bus Watchdog") == 0  # disarmed outside streaming()
    assert sim.servo(1).item_value("Min Position Limit") == 1024
    assert sim.servo(2).item_value("Max Position Limit") == 3072
    assert sim.servo(3).item_value("Max Position Limit") == 4095  # no limits given: untouched
    assert "return_delay_time 250 -> 0" in report.written[1]


def test_second_connect_writes_no_eeprom(sim, make_bus):
    make_bus().connect()
    sim.recorder.clear()
    report = make_bus().connect()
    assert report.written == {}
    assert writes_to(sim, 9) == [] and writes_to(sim, 52) == []
    assert writes_to(sim, 64)  # torque on is still written


def test_absent_servo_at_connect_names_its_id(sim, make_bus):
    sim.faults.set_absent(2)
    with pytest.raises(BusTimeoutError, match="servo ID 2: ping") as info:
        make_bus().connect()
    assert info.value.servo_id == 2


def test_wrong_model_names_the_servo_and_both_models(make_bus):
    wrong = simulator.SimulatedBus({1: XM, 2: "XL430-W250", 3: XM})
    with pytest.raises(ModelMismatchError, match=r"model number 1060 \(XL430-W250\)") as info:
        make_bus(bus=wrong).connect()
    assert info.value.servo_id == 2


def test_latched_hardware_error_refuses_connect_until_reboot(sim, make_bus):
    sim.faults.overload(3)
    with pytest.raises(ServoAlarmError, match="overload") as info:
        make_bus().connect()
    assert info.value.servo_id == 3
    sim.servo(3).clear_injected_errors()  # the cause is gone; the status stays latched
    assert sim.servo(3).item_value("Hardware Error Status") == 0x20
    dxl = make_bus()
    dxl.open()
    dxl.reboot(3)
    assert sim.servo(3).item_value("Hardware Error Status") == 0
    dxl.connect()
    assert sim.servo(3).item_value("Torque Enable") == 1


def test_tripped_watchdog_is_cleared_and_reported(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    dxl.write(1, "bus_watchdog", 2)  # 40 ms
    sim.clock.sleep(0.2)  # host silent: the watchdog trips
    assert sim.servo(1).read(98, 1, signed=True) == -1
    report = make_bus().connect()
    assert report.watchdog_cleared == [1]
    assert sim.servo(1).item_value("Bus Watchdog") == 0


def test_present_position_outside_limits_refuses_torque(make_bus):
    limp = simulator.SimulatedBus({1: XM, 2: XM, 3: XM}, positions={1: 500})
    with pytest.raises(LimitError, match="servo ID 1: present position tick 500"):
        make_bus(bus=limp).connect()
    assert limp.servo(1).item_value("Torque Enable") == 0


# --- streaming -------------------------------------------------------------------------------


@pytest.mark.parametrize("fast", [True, False])
def test_goals_reach_the_servos_and_positions_come_back(sim, make_bus, fast):
    dxl = make_bus(fast_sync_read=fast)
    dxl.connect()
    sim.recorder.clear()
    goals = np.array([2100, 1900, 2500])
    with dxl.streaming():
        for _ in range(30):
            dxl.write_goals(goals)
            ticks = dxl.read_positions()
            sim.clock.sleep(0.01)
    assert ticks.dtype == np.int64
    assert ticks.tolist() == [sim.servo(i).present_position for i in (1, 2, 3)]
    assert ticks.tolist() == goals.tolist()  # a step response settles within 0.3 s
    assert [g.position for g in sim.recorder.goals_for(2)][-1] == 1900
    reads = sim.recorder.instructions_with(FAST_SYNC_READ if fast else SYNC_READ)
    assert len(reads) == 30


def test_out_of_range_goal_raises_before_anything_is_sent(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.recorder.clear()
    with pytest.raises(LimitError, match=r"goal tick 3073 for servo ID 2 outside \[1024, 3072\]"):
        dxl.write_goals([2048, 3073, 2048])
    with pytest.raises(InputError, match="expected 3 goals"):
        dxl.write_goals([2048, 2048])
    with pytest.raises(InputError, match=r"2048\.5"):
        dxl.write_goals(np.array([2048.5, 2048, 2048]))
    assert sim.recorder.instructions_with(SYNC_WRITE) == []


def test_a_dropped_reply_is_retried(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.faults.drop_reply(nth=1)
    assert dxl.read_positions().tolist() == [sim.servo(i).present_position for i in (1, 2, 3)]
    assert dxl.stats.retries == 1


def test_a_servo_gone_silent_mid_move_is_named(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.faults.set_absent(3)
    t0 = sim.clock.now()
    with pytest.raises(
        BusTimeoutError, match=r"servo ID 3: read Present Position .*no status"
    ) as info:
        dxl.read_positions()
    assert info.value.servo_id == 3
    # Bounded: 3 attempts plus the pings that isolate the servo, each a few ms of bus time.
    assert sim.clock.now() - t0 < 0.05


def test_corrupt_replies_raise_after_the_retries(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.faults.corrupt_reply(rate=1.0)
    with pytest.raises(CorruptReplyError, match=r"read Present Position .*incorrect status packet"):
        dxl.read_positions()
    assert dxl.stats.retries == 2 and dxl.stats.corrupt == 3  # every failed attempt counts


def test_overheating_raises_an_alarm_naming_servo_and_cause(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.faults.overheat(2)
    sim.clock.sleep(0.01)
    with pytest.raises(ServoAlarmError, match="overheating") as info:
        dxl.read_positions()
    assert info.value.servo_id == 2
    health = dxl.read_health()
    assert health[2].hardware_error & 0x04 and "overheating error" in health[2].errors
    assert health[2].temperature_c > 80 and health[1].hardware_error == 0
    assert 11.0 < health[1].voltage_v < 13.0


def test_watchdog_armed_while_streaming_and_rearmed_after_a_pause(sim, make_bus):
    dxl = make_bus(watchdog_ms=60)
    dxl.connect()
    with dxl.streaming():
        assert sim.servo(1).item_value("Bus Watchdog") == 3
        dxl.write_goals([2048, 2048, 2048])
        sim.clock.sleep(0.2)  # the host stalls: every watchdog trips
        assert sim.servo(2).read(98, 1, signed=True) == -1
        dxl.write_goals([2200, 2048, 2048])  # re-arms first, so the goal is accepted
        assert dxl.stats.watchdog_rearms == 1
        sim.clock.sleep(0.02)
        assert sim.servo(1).item_value("Goal Position") == 2200
    assert sim.servo(1).item_value("Bus Watchdog") == 0


def test_a_stall_while_a_read_waits_for_its_reply_counts_as_silence(sim, make_bus):
    """The silence before a write is measured from when the last instruction went out, not
    from when its reply was taken (seen under load: a read's thread descheduled after its
    instruction, the next goals written less than 3/4 of the period after the read returned
    but more than the period after the servos last heard anything; they tripped and ignored
    every later goal, the health reads showing nothing)."""
    dxl = make_bus(watchdog_ms=100)
    dxl.connect()
    port = dxl.link.require_port()
    real_read = port.readPort

    def slow_reply(length):
        sim.clock.sleep(0.06)  # the reply is taken 60 ms after the instruction was heard
        port.readPort = real_read
        return real_read(length)

    with dxl.streaming():
        dxl.write_goals([2048, 2048, 2048])
        port.readPort = slow_reply
        dxl.read_position_list()
        sim.clock.sleep(0.05)  # 50 ms after the read returned, 110 ms after it was heard
        dxl.write_goals([2200, 2048, 2048])
        sim.clock.sleep(0.02)
        assert sim.servo(1).item_value("Goal Position") == 2200
        assert dxl.stats.watchdog_rearms == 1


def test_stop_holds_every_servo_where_it_is(sim, make_bus):
    slow = 0.5  # rad/s profile so that the servos are mid-move when stopped
    specs = [ServoSpec(i, XM, profile_velocity_rad_s=slow) for i in (1, 2, 3)]
    dxl = make_bus(specs)
    dxl.connect()
    dxl.write_goals([3000, 1000, 2048])
    sim.clock.sleep(0.3)
    assert dxl.stop() == {}
    held = [sim.servo(i).item_value("Goal Position") for i in (1, 2, 3)]
    sim.clock.sleep(0.5)
    after = [sim.servo(i).present_position for i in (1, 2, 3)]
    assert 2048 < held[0] < 3000 and 1000 < held[1] < 2048
    assert all(abs(a - h) <= 30 for a, h in zip(after, held, strict=True))  # decelerates to a stop


def test_stop_reports_a_dead_servo_and_holds_the_others(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    sim.faults.set_absent(2)
    failed = dxl.stop()
    assert list(failed) == [2] and isinstance(failed[2], BusTimeoutError)


def test_torque_off_and_on_without_a_jump(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    dxl.torque(False)
    assert sim.servo(1).item_value("Torque Enable") == 0
    dxl.write(1, "goal_position", 2600)  # a stale goal left while limp
    dxl.torque(True)
    assert sim.servo(1).item_value("Goal Position") == sim.servo(1).present_position == 2048
    sim.clock.sleep(0.5)
    assert sim.servo(1).present_position == 2048


# --- SDK traps -------------------------------------------------------------------------------


def test_status_error_from_the_servo_is_a_servo_status_error(make_bus):
    dxl = make_bus()
    dxl.connect()
    with pytest.raises(ServoStatusError, match=r"servo ID 1: .*Access Error") as info:
        dxl.write(1, "return_delay_time", 10)  # EEPROM with torque on
    assert info.value.servo_id == 1


def test_interrupt_between_tx_and_rx_does_not_wedge_the_port(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    port = dxl.port
    real_read = port.readPort

    def interrupted(length):
        port.readPort = real_read
        raise KeyboardInterrupt("interrupted in readPort")

    # The trap itself: the bare SDK leaves is_using set and then refuses the port.
    ph = PacketHandler(2.0)
    port.readPort = interrupted
    with pytest.raises(KeyboardInterrupt, match="interrupted in readPort"):
        ph.read1ByteTxRx(port, 1, 146)
    assert ph.read1ByteTxRx(port, 1, 146)[1] == COMM_PORT_BUSY
    port.is_using = False
    # Our driver resets it, so the next call works.
    port.readPort = interrupted
    with pytest.raises(KeyboardInterrupt, match="interrupted in readPort"):
        dxl.read(1, "present_temperature")
    assert dxl.read(1, "present_temperature") == 30
    port.readPort = interrupted
    with pytest.raises(KeyboardInterrupt, match="interrupted in readPort"):
        dxl.read(2, "present_temperature")
    dxl.close()
    assert port.is_using is False and port.is_open is False


def test_a_write_that_needs_byte_stuffing_arrives_intact(sim, make_bus):
    dxl = make_bus([(1, XM)])
    dxl.connect()
    dxl.torque(False)
    dxl.write(1, "operating_mode", 4)  # extended position: negative goals are legal
    dxl.write(1, "torque_enable", 1)
    value = struct.unpack("<i", b"\xff\xff\xfd\xff")[0]  # -131073: bytes FF FF FD FF
    wire = bytearray()
    real_write = dxl.port.writePort

    def tap(packet):
        wire.extend(bytes(packet))
        return real_write(packet)

    dxl.port.writePort = tap
    # The bare SDK puts the pattern on the wire unstuffed (B1) ...
    PacketHandler(2.0).write4ByteTxRx(dxl.port, 1, 116, value & 0xFFFFFFFF)
    dxl.port.is_using = False
    assert b"\xff\xff\xfd\xff" in wire and b"\xff\xff\xfd\xfd" not in wire
    # ... our driver stuffs it (LEN counts the stuffed byte), and the servo stores the value.
    wire.clear()
    dxl.write(1, "goal_position", value)
    assert wire[5] == 10 and b"\xff\xff\xfd\xfd\xff" in wire
    assert sim.servo(1).read(116, 4, signed=True) == value


def test_scan_finds_servos_with_models_and_firmware(sim):
    dxl = DynamixelBus(simulator.InProcessPort(sim), [], latency_ms=1)
    dxl.open()
    found = dxl.scan()
    assert [(s.servo_id, s.model_name) for s in found] == [(i, XM) for i in (1, 2, 3)]
    assert found[0].firmware == sim.servo(1).item_value("Firmware Version")
    assert [s.servo_id for s in dxl.scan(ids=[2, 9])] == [2]
    dxl.close()


def test_calls_on_a_closed_bus_raise_bus_error(make_bus):
    dxl = make_bus()
    with pytest.raises(BusError, match="not open"):
        dxl.read_positions()


def test_constructor_rejects_bad_values_naming_them():
    port = simulator.InProcessPort(simulator.SimulatedBus({1: XM}))
    with pytest.raises(InputError, match=r"watchdog_ms .* got 30"):
        DynamixelBus(port, [(1, XM)], watchdog_ms=30)
    with pytest.raises(InputError, match=r"return_delay_us .* got 3"):
        DynamixelBus(port, [(1, XM)], return_delay_us=3)
    with pytest.raises(InputError, match="duplicate"):
        DynamixelBus(port, [(1, XM), (1, XM)])
    with pytest.raises(InputError, match=r"servo ID 1: AX-12A speaks Protocol 1\.0"):
        DynamixelBus(port, [(1, "AX-12A")])
    with pytest.raises(InputError, match=r"tick limits \[3000, 2000\]"):
        DynamixelBus(port, [(1, XM, 3000, 2000)])


# --- Protocol 1.0 ----------------------------------------------------------------------------


def test_ax12_bus_streams_with_individual_reads():
    sim1 = simulator.SimulatedBus({1: "AX-12A", 2: "AX-12A"}, protocol=1.0)
    dxl = DynamixelBus(
        simulator.InProcessPort(sim1),
        [(1, "AX-12A", 100, 900), (2, "AX-12A")],
        protocol=1.0,
        latency_ms=1,
        return_delay_us=0,
    )
    dxl.connect()
    try:
        assert sim1.servo(1).item_value("CW Angle Limit") == 100
        dxl.write_goals([600, 400])
        sim1.clock.sleep(1.0)
        assert dxl.read_positions().tolist() == [
            sim1.servo(1).present_position,
            sim1.servo(2).present_position,
        ]
        assert abs(sim1.servo(1).present_position - 600) <= 2
        health = dxl.read_health()
        assert health[1].hardware_error == 0 and health[1].temperature_c > 0
        with pytest.raises(BusError, match=r"Protocol 1\.0"):
            dxl.reboot(1)
    finally:
        dxl.close()


# --- more wire faults ------------------------------------------------------------------------


@pytest.mark.parametrize("fault", ["truncate", "delay", "corrupt"])
def test_one_bad_reply_mid_stream_is_retried_with_correct_values(sim, make_bus, fault):
    dxl = make_bus()
    dxl.connect()
    dxl.write_goals([2100, 2000, 2200])
    sim.clock.sleep(0.5)
    truth = [sim.servo(i).present_position for i in (1, 2, 3)]
    if fault == "truncate":
        sim.faults.truncate_reply(nth=1, keep=12)
    elif fault == "delay":
        sim.faults.delay_reply(0.006, nth=1)  # later than the ~4 ms packet timeout
    else:
        sim.faults.corrupt_reply(nth=1)
    assert dxl.read_positions().tolist() == truth
    assert dxl.stats.retries >= 1
    assert dxl.read_positions().tolist() == truth  # and the stream carries on
    assert dxl.stats.retries == 1


def test_interrupt_inside_a_streaming_read_leaves_the_bus_usable(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    port = dxl.port
    real_read = port.readPort

    def interrupted(length):
        port.readPort = real_read
        raise KeyboardInterrupt("interrupted in readPort")

    port.readPort = interrupted
    with pytest.raises(KeyboardInterrupt, match="interrupted in readPort"):
        dxl.read_positions()
    assert dxl.stop() == {}
    assert dxl.read_positions().tolist() == [sim.servo(i).present_position for i in (1, 2, 3)]


def test_reboot_waits_for_the_servo_and_leaves_torque_off(sim, make_bus):
    dxl = make_bus()
    dxl.connect()
    info = dxl.reboot(2)
    assert info.servo_id == 2 and info.model_number == 1020
    assert sim.servo(2).item_value("Torque Enable") == 0
    dxl.torque(True)
    assert sim.servo(2).item_value("Torque Enable") == 1


def test_latency_timer_is_set_while_open_and_restored_on_close(make_bus):
    from dynamixel_sdk import port_handler

    before = port_handler.LATENCY_TIMER
    dxl = make_bus(latency_ms=3)
    dxl.connect()
    assert port_handler.LATENCY_TIMER == 3
    dxl.close()
    assert before == port_handler.LATENCY_TIMER


def test_limits_move_up_past_the_old_range_in_a_safe_order(sim, make_bus):
    servo = sim.servo(1)
    servo.poke(52, 4, 0)  # Min Position Limit
    servo.poke(48, 4, 1000)  # Max Position Limit, below the new minimum
    sim.recorder.clear()
    make_bus([(1, XM, 2000, 3000)]).connect()
    order = [struct.unpack_from("<H", r.params)[0] for r in sim.recorder.instructions_with(WRITE)]
    assert order.index(48) < order.index(52)  # max raised first, so min <= max throughout
    assert (servo.item_value("Min Position Limit"), servo.item_value("Max Position Limit")) == (
        2000,
        3000,
    )


def test_a_closed_bus_cannot_be_reopened_on_its_old_port_object(make_bus):
    dxl = make_bus()
    dxl.connect()
    dxl.close()
    dxl.close()  # twice is fine
    with pytest.raises(BusError, match="was closed"):
        dxl.connect()


def test_connect_waits_for_a_bus_that_answers_late(sim, make_bus):
    sim.faults.silence(1, packets=5)  # e.g. still booting: the first five pings go unanswered
    make_bus().connect()
    assert sim.servo(1).item_value("Torque Enable") == 1


def test_connect_gives_up_on_an_absent_first_servo_after_its_timeout(sim, make_bus):
    sim.faults.set_absent(1)
    t0 = sim.clock.now()
    with pytest.raises(BusTimeoutError, match=r"servo ID 1: no answer to Ping within 0\.2 s"):
        make_bus(connect_timeout_s=0.2).connect()
    assert 0.2 <= sim.clock.now() - t0 < 0.3


# --- the one place where results become exceptions -------------------------------------------


@pytest.mark.parametrize(
    ("code", "cls"),
    [
        (-1000, BusError),  # COMM_PORT_BUSY
        (-1001, BusError),  # COMM_TX_FAIL
        (-1002, BusError),  # COMM_RX_FAIL
        (-2000, BusError),  # COMM_TX_ERROR
        (-3000, BusError),  # COMM_RX_WAITING
        (-3001, BusTimeoutError),
        (-3002, CorruptReplyError),
        (-9000, BusError),  # COMM_NOT_AVAILABLE
    ],
)
def test_every_sdk_result_code_becomes_our_error_naming_the_servo(make_bus, code, cls):
    dxl = make_bus()
    with pytest.raises(cls, match="servo ID 3") as info:
        dxl.link.raise_for(code, 0, 3, "read thing")
    assert type(info.value) is cls


@pytest.mark.parametrize(
    ("number", "name"),
    [
        (1, "Result Fail"),
        (2, "Instruction Error"),
        (3, "CRC Error"),
        (4, "Data Range Error"),
        (5, "Data Length Error"),
        (6, "Data Limit Error"),
        (7, "Access Error"),
    ],
)
def test_every_status_error_number_is_named(make_bus, number, name):
    with pytest.raises(ServoStatusError, match=f"servo ID 2: write x: {name}"):
        make_bus().link.raise_for(0, number, 2, "write x")


def test_protocol1_error_bits_split_into_alarms_and_status_errors():
    sim1 = simulator.SimulatedBus({1: "AX-12A"}, protocol=1.0)
    dxl = DynamixelBus(simulator.InProcessPort(sim1), [(1, "AX-12A")], protocol=1.0)
    with pytest.raises(ServoAlarmError, match="overheating error"):
        dxl.link.raise_for(0, 0x04, 1, "read")
    with pytest.raises(ServoStatusError, match="angle limit error"):
        dxl.link.raise_for(0, 0x02, 1, "write")
    dxl.link.raise_for(0, 0x04, 1, "read", alert_ok=True)  # alarms may be reported, not raised


def test_a_goal_outside_the_servo_limits_is_a_data_limit_error(make_bus):
    dxl = make_bus()
    dxl.connect()
    with pytest.raises(ServoStatusError, match=r"servo ID 1: .*Data Limit Error"):
        dxl.write(1, "goal_position", 4000)  # the servo's Max Position Limit is 3072


def test_negative_present_positions_are_sign_converted(sim, make_bus):
    dxl = make_bus([(1, XM)])
    dxl.connect()
    dxl.torque(False)
    dxl.write(1, "operating_mode", 4)  # extended position
    dxl.write(1, "torque_enable", 1)
    dxl.write(1, "goal_position", -700)
    sim.clock.sleep(2.0)
    assert sim.servo(1).present_position == -700
    assert dxl.read_positions().tolist() == [-700]
    assert dxl.read(1, "present_position") == -700


@pytest.mark.parametrize("missing", ["truncate", "silent"])
def test_the_silent_middle_servo_of_a_fast_read_is_named(make_bus, missing):
    sim = simulator.SimulatedBus({1: XM, 2: XM, 3: XM}, fast_read_missing=missing)
    dxl = make_bus(bus=sim)
    dxl.connect()
    sim.faults.set_absent(2)
    with pytest.raises(
        BusTimeoutError, match=r"servo ID 2: read Present Position .*no status"
    ) as info:
        dxl.read_positions()
    assert info.value.servo_id == 2


def test_old_firmware_falls_back_to_plain_sync_read(sim, make_bus):
    sim.servo(2).poke(6, 1, 44)  # Fast Sync Read needs firmware 45+
    dxl = make_bus()
    report = dxl.connect()
    assert report.fast_sync_read is False and report.servos[2].firmware == 44
    sim.recorder.clear()
    assert dxl.read_positions().tolist() == [2048, 2048, 2048]
    assert sim.recorder.instructions_with(SYNC_READ) and not sim.recorder.instructions_with(
        FAST_SYNC_READ
    )


# --- Protocol 1.0 (no Sync Read: one Read per servo) names the servo and the read -----------------


@pytest.fixture
def ax_bus():
    """Three AX-12A on Protocol 1.0, connected; the simulator beside the driver."""
    sim1 = simulator.SimulatedBus({1: "AX-12A", 2: "AX-12A", 3: "AX-12A"}, protocol=1.0)
    dxl = DynamixelBus(
        simulator.InProcessPort(sim1),
        [(1, "AX-12A"), (2, "AX-12A"), (3, "AX-12A")],
        protocol=1.0,
        latency_ms=1,
        return_delay_us=0,
    )
    dxl.connect()
    try:
        yield sim1, dxl
    finally:
        dxl.close()


def test_protocol1_a_silent_servo_is_named_after_the_retries(ax_bus):
    sim1, dxl = ax_bus
    sim1.faults.set_absent(2)
    with pytest.raises(
        BusTimeoutError,
        match=r"servo ID 2: read Present Position: no status packet .*Protocol 1\.0",
    ) as info:
        dxl.read_positions()
    assert info.value.servo_id == 2
    assert dxl.stats.retries == 2  # three attempts on servo 2; servo 1 answered at once


def test_protocol1_an_overheating_servo_is_an_alarm_naming_it(ax_bus):
    sim1, dxl = ax_bus
    sim1.faults.overheat(3)
    sim1.clock.sleep(0.01)
    with pytest.raises(ServoAlarmError, match=r"servo ID 3: read Present Position: .*overheat"):
        dxl.read_positions()


def test_protocol1_corrupt_replies_of_one_servo_name_it(ax_bus):
    sim1, dxl = ax_bus
    sim1.faults.corrupt_reply(rate=1.0, servo_id=3)
    with pytest.raises(
        CorruptReplyError, match=r"servo ID 3: read Present Position: incorrect status packet"
    ) as info:
        dxl.read_positions()
    assert info.value.servo_id == 3
    assert dxl.stats.corrupt == 3
    sim1.faults.clear()
    positions = dxl.read_positions().tolist()  # the line is clean again, values true
    assert positions == [sim1.servo(i).present_position for i in (1, 2, 3)]
