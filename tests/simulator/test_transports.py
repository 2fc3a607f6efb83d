"""End to end: ``python -m simulator`` in a separate process, the stock SDK over a pty (the
unmodified PortHandler) and over TCP (``socket://``, a setupPort override). Waits are bounded;
the server runs on the wall clock with wire timing."""

from __future__ import annotations

import signal
import statistics
import subprocess
import sys
import time

import dynamixel_sdk as sdk
import pytest

pytestmark = pytest.mark.e2e

OK, TIMEOUT = sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT
TORQUE, GOAL, PRESENT = 64, 116, 132
CONFIG = """
[bus]
baudrate = 1000000
protocol = 2.0

[[joint]]
id = 1
model = "XM430-W350"
zero_tick = 1000

[[joint]]
id = 2
model = "XM430-W350"
zero_tick = 2000

[[simulator.servo]]
id = 3
model = "XL430-W250"
position = 3000
"""


@pytest.fixture(autouse=True)
def generous_timeouts(monkeypatch):
    """A loaded CI machine can delay the server process by tens of ms: give the SDK a 102 ms
    budget (it only matters when a reply is late; tests that expect a timeout set their own)."""
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 50)


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "bus.toml"
    path.write_text(CONFIG)
    return path


@pytest.fixture(scope="module", params=["pty", "tcp"])
def link(request, config, module_server_factory):
    """(opened port, packet handler) on one transport, shared by the module's tests."""
    server = module_server_factory(config, request.param)
    port = server.port()
    assert port.openPort()
    assert port.setBaudRate(1_000_000)
    yield port, sdk.PacketHandler(2.0)
    port.closePort()


def u32(v):
    return list((v & 0xFFFFFFFF).to_bytes(4, "little"))


def test_ping_and_broadcast_ping(link):
    port, ph = link
    assert ph.ping(port, 1) == (1020, OK, 0)
    assert ph.ping(port, 3) == (1060, OK, 0)
    found, result = ph.broadcastPing(port)
    assert result == OK
    assert found == {1: [1020, 48], 2: [1020, 48], 3: [1060, 48]}


def test_read_write_1_2_4_bytes(link):
    port, ph = link
    assert ph.write1ByteTxRx(port, 2, 65, 1) == (OK, 0)
    assert ph.write2ByteTxRx(port, 2, 84, 900) == (OK, 0)
    assert ph.write4ByteTxRx(port, 2, 112, 77) == (OK, 0)
    assert ph.read1ByteTxRx(port, 2, 65) == (1, OK, 0)
    assert ph.read2ByteTxRx(port, 2, 84) == (900, OK, 0)
    assert ph.read4ByteTxRx(port, 2, 112) == (77, OK, 0)
    assert ph.read4ByteTxRx(port, 1, PRESENT) == (1000, OK, 0)


def test_sync_write_sync_read_fast_sync_read(link):
    port, ph = link
    gw = sdk.GroupSyncWrite(port, ph, 108, 4)  # Profile Acceleration, no motion involved
    for i in (1, 2, 3):
        gw.addParam(i, u32(10 * i))
    assert gw.txPacket() == OK
    gr = sdk.GroupSyncRead(port, ph, 108, 4)
    for i in (1, 2, 3):
        gr.addParam(i)
    assert gr.txRxPacket() == OK
    assert [gr.getData(i, 108, 4) for i in (1, 2, 3)] == [10, 20, 30]
    gw.changeParam(2, u32(99))
    assert gw.txPacket() == OK
    assert gr.fastSyncRead() == OK
    assert [gr.getData(i, 108, 4) for i in (1, 2, 3)] == [10, 99, 30]


def test_bulk_read_write(link):
    port, ph = link
    bw = sdk.GroupBulkWrite(port, ph)
    bw.addParam(1, 65, 1, [1])
    bw.addParam(3, 84, 2, [0x22, 0x01])
    assert bw.txPacket() == OK
    br = sdk.GroupBulkRead(port, ph)
    br.addParam(1, 65, 1)
    br.addParam(3, 84, 2)
    br.addParam(2, PRESENT, 4)
    for call in (br.txRxPacket, br.fastBulkRead):
        assert call() == OK
        assert [br.getData(1, 65, 1), br.getData(3, 84, 2), br.getData(2, PRESENT, 4)] == [
            1, 0x122, 2000]


def test_eeprom_lock_and_data_limit(link):
    port, ph = link
    assert ph.write4ByteTxRx(port, 1, 48, 3000) == (OK, 0)  # Max Position Limit
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    try:
        assert ph.write4ByteTxRx(port, 1, 48, 4095) == (OK, 7)  # EEPROM locked: Access Error
        assert ph.write4ByteTxRx(port, 1, GOAL, 3001) == (OK, 6)  # Data Limit Error
        assert ph.write4ByteTxRx(port, 1, GOAL, 1000) == (OK, 0)
    finally:
        ph.write1ByteTxRx(port, 1, TORQUE, 0)
        ph.write4ByteTxRx(port, 1, 48, 4095)


def test_crc_error_on_a_corrupted_instruction(link):
    port, ph = link
    packet = bytes.fromhex("FF FF FD 00 02 07 00 02 84 00 04 00 1D 16")  # CRC off by one
    port.clearPort()
    port.is_using = True
    assert port.writePort(packet) == len(packet)
    port.setPacketTimeout(11)
    rx, result = ph.rxPacket(port, False)
    assert result == OK
    assert (rx[4], rx[8]) == (2, 0x03)  # ID 2 answers CRC Error


def _stuffed_write_homing_offset(port, ph, servo_id: int, raw: bytes) -> None:
    """WRITE ``raw`` (4 bytes) to Homing Offset in a packet stuffed by hand (the SDK's txPacket
    sends FF FF FD unstuffed, reference §1.6 B1); CRC from the SDK's own updateCRC."""
    body = bytes([0x03, 20, 0]) + raw.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, servo_id, (len(body) + 2) & 0xFF, 0])
    pkt = list(head + body)
    crc = ph.updateCRC(0, pkt, len(pkt))
    pkt += [crc & 0xFF, crc >> 8]
    port.clearPort()
    port.is_using = True
    assert port.writePort(pkt) == len(pkt)
    port.setPacketTimeout(11)
    rx, result = ph.rxPacket(port, False)
    assert (result, rx[8]) == (OK, 0)


def test_status_that_needs_byte_stuffing_arrives_intact(link):
    port, ph = link
    value = (-131073) & 0xFFFFFFFF  # Homing Offset: bytes FF FF FD FF
    _stuffed_write_homing_offset(port, ph, 3, value.to_bytes(4, "little"))
    assert ph.read4ByteTxRx(port, 3, 20) == (value, OK, 0)  # the status is stuffed, SDK undoes it
    assert ph.write4ByteTxRx(port, 3, 20, 0) == (OK, 0)


def test_the_sdks_unstuffed_write_is_lost_like_on_a_real_bus(link, monkeypatch):
    port, ph = link
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 4)  # no answer is expected
    assert ph.write4ByteTxRx(port, 3, 20, (-131073) & 0xFFFFFFFF)[0] == TIMEOUT
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 50)
    assert ph.read4ByteTxRx(port, 3, 20) == (0, OK, 0)


def test_replies_take_wire_time_and_return_delay_time(link):
    port, ph = link
    rtts = []
    for _ in range(5):
        t0 = time.perf_counter()
        assert ph.ping(port, 2)[1] == OK
        rtts.append(time.perf_counter() - t0)
    # 24 bytes at 1 Mbps (240 µs) + Return Delay Time 500 µs is the least a real bus needs
    assert statistics.median(rtts) >= 740e-6


def test_absent_id_times_out(link, monkeypatch):
    port, ph = link
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 1)
    assert ph.ping(port, 9)[1] == TIMEOUT


# ---------------------------------------------------------------- the command line
def test_pty_first_line_is_the_device_path_and_sigint_stops(server_factory, config):
    server = server_factory(config, "pty", "--no-wire-timing")
    assert server.address.startswith("/dev/pts/")
    port = server.port()
    assert port.openPort()
    assert sdk.PacketHandler(2.0).ping(port, 1) == (1020, OK, 0)
    port.closePort()
    assert server.stop(signal.SIGINT) == 0


def test_tcp_binds_loopback_only(server_factory, config):
    server = server_factory(config, "tcp")
    assert server.address.startswith("socket://127.0.0.1:")
    assert server.stop(signal.SIGTERM) == 0


def test_bad_config_fails_at_start_naming_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.replace('model = "XL430-W250"', 'model = "XL999"'))
    done = subprocess.run([sys.executable, "-m", "simulator", "--config", str(bad), "--pty"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stdout == ""
    assert f"{bad}: simulator.servo[0].model: unknown servo model 'XL999'" in done.stderr


@pytest.mark.parametrize("mode", ["pty", "tcp"])
def test_a_client_can_close_and_come_back(server_factory, config, mode):
    server = server_factory(config, mode)
    ph = sdk.PacketHandler(2.0)
    for _ in range(2):
        port = server.port()
        assert port.openPort()
        assert ph.ping(port, 2) == (1020, OK, 0)
        port.closePort()
    assert server.stop() == 0
