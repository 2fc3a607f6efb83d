"""The bus budget: packet sizes against the stock SDK's bytes and the simulator's replies, and
every parameter of the cycle time moving the limit by what it should."""

from __future__ import annotations

import dataclasses

import pytest
from dynamixel_sdk import (
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    Protocol1PacketHandler,
    Protocol2PacketHandler,
)

import simulator
from gimbalctl.dynamixel import budget as B
from gimbalctl.dynamixel.bus import DynamixelBus

XM = "XM430-W350"




class TapPort(simulator.InProcessPort):
    """The simulator's in-process port, counting the bytes each way."""

    def __init__(self, bus):
        super().__init__(bus)
        self.sent = 0
        self.received = 0

    def writePort(self, packet):
        self.sent += len(packet)
        return super().writePort(packet)

    def readPort(self, length):
        data = super().readPort(length)
        self.received += len(data)
        return data


# --- packet sizes against the stock SDK ---------------------------------------------------


@pytest.mark.parametrize("n", [1, 3, 7])
def test_sync_write_bytes_are_what_the_sdk_writes(capture_port, n):
    for protocol, handler, address, size in ((2.0, Protocol2PacketHandler, 116, 4),
                                             (1.0, Protocol1PacketHandler, 30, 2)):
        port = capture_port()
        group = GroupSyncWrite(port, handler(), address, size)
        for sid in range(1, n + 1):
            group.addParam(sid, [0x10] * size)
        assert group.txPacket() == COMM_SUCCESS
        assert B.sync_write_bytes(protocol, n, size) == len(port.written)


@pytest.mark.parametrize("n", [1, 3, 7])
@pytest.mark.parametrize("fast", [False, True])
def test_sync_read_request_bytes_are_what_the_sdk_writes(capture_port, n, fast):
    port = capture_port()
    group = GroupSyncRead(port, Protocol2PacketHandler(), 132, 4)
    for sid in range(1, n + 1):
        group.addParam(sid)
    group.fastSyncReadTxPacket() if fast else group.txPacket()
    assert B.sync_read_request_bytes(n) == len(port.written)
    assert B.read_bytes(2.0, n, 4, fast=fast)[0] == len(port.written)


def test_protocol1_read_request_bytes_are_what_the_sdk_writes(capture_port):
    port = capture_port()
    Protocol1PacketHandler().readTx(port, 3, 36, 2)
    assert B.read_bytes(1.0, 1, 2, fast=False)[0] == len(port.written)
    assert B.read_bytes(1.0, 3, 2, fast=False)[0] == 3 * len(port.written)


@pytest.mark.parametrize("n", [1, 3, 5])
@pytest.mark.parametrize(("address", "size"), [(132, 4), (70, 1), (144, 3)])
@pytest.mark.parametrize("fast", [False, True])
def test_sync_read_reply_bytes_are_what_the_sdk_reads_from_the_simulator(n, address, size, fast):
    """The simulator (written from the e-Manual, no shared code) answers; the stock SDK parses
    the replies successfully and every byte sent is consumed."""
    sim = simulator.SimulatedBus({i: XM for i in range(1, n + 1)})
    port = TapPort(sim)
    port.openPort()
    group = GroupSyncRead(port, Protocol2PacketHandler(), address, size)
    for sid in range(1, n + 1):
        group.addParam(sid)
    result = group.fastSyncRead() if fast else group.txRxPacket()
    assert result == COMM_SUCCESS
    assert all(group.isAvailable(sid, address, size) for sid in range(1, n + 1))
    sim.clock.advance(1.0)
    assert port.getBytesAvailable() == 0  # nothing left unread
    assert B.read_bytes(2.0, n, size, fast=fast) == (port.sent, port.received)


@pytest.mark.parametrize("size", [1, 2])
def test_protocol1_status_bytes_are_what_the_sdk_reads_from_the_simulator(size):
    sim = simulator.SimulatedBus({1: "AX-12A", 2: "AX-12A", 3: "AX-12A"}, protocol=1.0)
    port = TapPort(sim)
    port.openPort()
    handler = Protocol1PacketHandler()
    read = handler.read2ByteTxRx if size == 2 else handler.read1ByteTxRx
    for sid in (1, 2, 3):
        _value, result, error = read(port, sid, 36 if size == 2 else 43)
        assert (result, error) == (COMM_SUCCESS, 0)
    assert B.read_bytes(1.0, 3, size, fast=False) == (port.sent, port.received)


@pytest.mark.parametrize("fast", [False, True])
def test_the_budget_counts_what_the_driver_sends_in_a_cycle_and_a_health_read(fast):
    """The driver's own cycle (Sync Write + position read) and health read, byte for byte."""
    sim = simulator.SimulatedBus({1: XM, 2: XM, 3: XM})
    port = TapPort(sim)
    with DynamixelBus(port, [(i, XM) for i in (1, 2, 3)], fast_sync_read=fast,
                      return_delay_us=0) as bus:
        timing = B.BusTiming(1_000_000, 3, fast_sync_read=fast)
        port.sent = port.received = 0
        bus.write_goals([2048, 2048, 2048])
        bus.read_positions()
        assert port.sent + port.received == B.cycle_bytes(timing)
        port.sent = port.received = 0
        bus.read_health()
        assert port.sent + port.received == B.health_bytes(timing)


def test_the_budget_counts_what_the_driver_sends_on_protocol1():
    sim = simulator.SimulatedBus({1: "AX-12A", 2: "AX-12A", 3: "AX-12A"}, protocol=1.0)
    port = TapPort(sim)
    with DynamixelBus(port, [(i, "AX-12A") for i in (1, 2, 3)], protocol=1.0) as bus:
        timing = B.BusTiming(1_000_000, 3, protocol=1.0)
        port.sent = port.received = 0
        bus.write_goals([512, 512, 512])
        bus.read_positions()
        assert port.sent + port.received == B.cycle_bytes(timing)
        port.sent = port.received = 0
        bus.read_health()
        assert port.sent + port.received == B.health_bytes(timing)


# --- every parameter moves the cycle time by what it should ----------------------------------

BASE = B.BusTiming(1_000_000, 3, return_delay_s=0.0, latency_s=0.0)


def change(**kw) -> B.BusTiming:
    return dataclasses.replace(BASE, **kw)


def test_reference_figures_without_host_allowance():
    """docs/dynamixel.md §4.1: 78 bytes (Fast) and 91 (Sync) per cycle for 3 servos."""
    wire = change(host_s=0.0)
    assert B.cycle_bytes(wire) == 29 + 17 + 32
    assert B.cycle_bytes(change(fast_sync_read=False)) == 29 + 17 + 45
    assert B.cycle_time_s(wire) == pytest.approx(780e-6)
    assert B.cycle_bytes(change(protocol=1.0)) == 17 + 3 * (8 + 8)  # reference: 65 bytes


def test_baud_rate_scales_the_wire_time():
    slow, fast = change(baudrate=57_600, host_s=0.0), change(baudrate=4_000_000, host_s=0.0)
    assert B.cycle_time_s(slow) == pytest.approx(78 * 10 / 57_600)
    assert B.cycle_time_s(fast) == pytest.approx(78 * 10 / 4_000_000)
    assert B.max_rate_hz(slow) < B.max_rate_hz(BASE) < B.max_rate_hz(change(baudrate=4_000_000))


def test_return_delay_time_counts_once_per_servo_reply():
    for protocol in (1.0, 2.0):
        for fast in (False, True):
            a = change(protocol=protocol, fast_sync_read=fast)
            b = dataclasses.replace(a, return_delay_s=100e-6)
            assert B.cycle_time_s(b) - B.cycle_time_s(a) == pytest.approx(3 * 100e-6)
            assert B.max_rate_hz(b) < B.max_rate_hz(a)


def test_servo_count_adds_bytes_and_replies():
    four = change(servos=4, host_s=0.0)
    # Sync Write +5 bytes, request +1, Fast segment +8
    assert B.cycle_bytes(four) - B.cycle_bytes(change(host_s=0.0)) == 5 + 1 + 8
    assert B.max_rate_hz(change(servos=4)) < B.max_rate_hz(BASE)
    one = change(servos=1, protocol=1.0, latency_s=1e-3)
    three = change(servos=3, protocol=1.0, latency_s=1e-3)
    assert B.cycle_time_s(three) - B.cycle_time_s(one) > 2 * (1e-3 + B.HOST_S)  # two more Reads


def test_protocol_1_reads_each_servo():
    p1 = change(protocol=1.0)
    assert B.cycle_bytes(p1) == 65
    # three read transactions instead of one: two more host allowances
    extra = B.cycle_time_s(p1) - 65 * 10e-6 - (B.cycle_time_s(BASE) - 78 * 10e-6)
    assert extra == pytest.approx(2 * B.HOST_S)
    assert B.max_rate_hz(p1) != B.max_rate_hz(BASE)


def test_read_kind_fast_sync_read_is_shorter_than_sync_read():
    plain = change(fast_sync_read=False)
    assert B.cycle_time_s(plain) - B.cycle_time_s(BASE) == pytest.approx((45 - 32) * 10e-6)
    assert B.max_rate_hz(plain) < B.max_rate_hz(BASE)
    assert not change(protocol=1.0).fast  # Protocol 1.0 has no Fast Sync Read


def test_latency_timer_counts_once_per_read_transaction():
    assert B.cycle_time_s(change(latency_s=1e-3)) - B.cycle_time_s(BASE) == pytest.approx(1e-3)
    p1 = change(protocol=1.0)
    later = dataclasses.replace(p1, latency_s=1e-3)
    assert B.cycle_time_s(later) - B.cycle_time_s(p1) == pytest.approx(3e-3)
    assert B.health_time_s(change(latency_s=1e-3)) - B.health_time_s(BASE) == pytest.approx(2e-3)
    assert B.max_rate_hz(change(latency_s=16e-3)) < 1 / 16e-3


def test_health_reads_lower_the_limit_and_must_fit_two_periods():
    t_c, t_h = B.cycle_time_s(BASE), B.health_time_s(BASE)
    assert B.max_rate_hz(BASE, 5.0) == pytest.approx(min((1 - 5 * t_h) / t_c, 2 / (t_c + t_h)))
    assert B.max_rate_hz(BASE, 50.0) < B.max_rate_hz(BASE, 5.0)
    slow = change(latency_s=16e-3)  # a health read (two reads) is longer than a period
    t_c, t_h = B.cycle_time_s(slow), B.health_time_s(slow)
    assert B.max_rate_hz(slow) == pytest.approx(2 / (t_c + t_h))
    # a status rate above the control rate: health every cycle
    assert B.max_rate_hz(slow, 1000.0) == pytest.approx(1 / (t_c + t_h))


def test_latency_for_port():
    assert B.latency_for_port("/dev/ttyUSB0", 16) == pytest.approx(0.016)
    assert B.latency_for_port("/dev/ttyACM0", 1) == pytest.approx(0.001)
    for port in ("sim", "/dev/pts/3", "socket://127.0.0.1:5000"):
        assert B.latency_for_port(port, 16) == 0.0


def test_describe_names_every_parameter():
    text = B.describe(change(latency_s=1e-3, return_delay_s=500e-6))
    assert text == ("1 Mbps, 3 servos, Protocol 2.0, Fast Sync Read, Return Delay Time 500 µs, "
                    "latency timer 1 ms")
    assert "57,600 bps" in B.describe(change(baudrate=57_600))
    assert "a Read per servo" in B.describe(change(protocol=1.0))
    assert "Sync Read, " in B.describe(change(fast_sync_read=False))


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="protocol"):
        change(protocol=3.0)
    with pytest.raises(ValueError, match="servos"):
        change(servos=0)
    with pytest.raises(ValueError, match="status_rate_hz"):
        B.max_rate_hz(BASE, 0.0)
