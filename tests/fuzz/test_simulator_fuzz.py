"""Fuzzing the simulator's bus input: it never raises, and it keeps serving the stock SDK.

Garbage (random bytes, header fragments, truncated packets, packets with a wrong CRC or
checksum) goes in through :meth:`simulator.SimulatedBus.exchange` and through
:class:`simulator.InProcessPort`; afterwards the unmodified dynamixel-sdk must Ping and Read
every servo again (resynchronisation). Random packets with a *valid* CRC (any ID, any
instruction, any parameters) may change a servo's state, but must never crash the bus, and
every reply must be a well-formed status packet.
"""

from __future__ import annotations

import os
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

import dynamixel_sdk as sdk
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator
from simulator import framing
from simulator.checksum import checksum1, crc16

SCALE = float(os.environ.get("GIMBALCTL_FUZZ_SCALE", "1"))
XM, AX = "XM430-W350", "AX-12A"
PRESENT_X, PRESENT_AX = 132, 36


def fuzz_settings(n: int) -> settings:
    """``n`` examples (times GIMBALCTL_FUZZ_SCALE), no deadline."""
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def make(protocol: float) -> tuple[simulator.SimulatedBus, simulator.InProcessPort]:
    """Three servos (IDs 1-3) on a virtual clock, and an open in-process port at 1 Mbps."""
    model = XM if protocol == 2.0 else AX
    bus = simulator.SimulatedBus({1: model, 2: model, 3: model}, protocol=protocol)
    port = simulator.InProcessPort(bus, latency_timer_ms=1)
    assert port.openPort()
    return bus, port


# ------------------------------------------------------------------------------ strategies
_IDS = st.sampled_from([1, 2, 3, 0xFE, 0, 200, 0xFD, 0xFF])
_INSTRUCTIONS = st.sampled_from(
    [0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x55, 0x82, 0x83, 0x8A, 0x92, 0x93, 0x9A]
) | st.integers(0, 255)


@st.composite
def _packet(draw, protocol: float) -> bytes:
    sid, inst = draw(_IDS), draw(_INSTRUCTIONS)
    params = draw(st.binary(max_size=24))
    if protocol == 2.0:
        return framing.instruction2(sid, inst, params)
    return framing.instruction1(sid, inst, params[:20])


@st.composite
def garbage_chunk(draw, protocol: float) -> bytes:
    """One chunk of bus garbage that no servo may execute."""
    kind = draw(st.sampled_from(["random", "fragment", "truncated", "bad_check", "ff_runs"]))
    if kind == "random":
        return draw(st.binary(min_size=1, max_size=64))
    if kind == "fragment":
        return draw(st.sampled_from([
            b"\xff", b"\xff\xff", b"\xff\xff\xfd", b"\xff\xff\xfd\x00", b"\xff\xff\xfd\xfd",
            b"\xff\xff\xfd\x00\x01\xff\xff", b"\xff\xff\xfd\x00\x01\x00\x04",
            b"\xff\xff\xfd\x00\xfe\x03\x00", b"\xff\xff\x01", b"\xff\xff\x01\xff",
            b"\xff\xff\xfe\x02", b"\xff\xff\x01\x00", b"\xff\xff\x01\x01",
        ]))
    if kind == "ff_runs":
        return b"\xff" * draw(st.integers(1, 12)) + draw(st.binary(max_size=8))
    pkt = draw(_packet(protocol))
    if kind == "truncated":
        return pkt[: draw(st.integers(1, len(pkt) - 1))]
    # a complete packet with a wrong CRC / checksum: answered with a CRC error at most
    bad = bytearray(pkt)
    bad[-1] ^= draw(st.integers(1, 255))
    return bytes(bad)


def garbage(protocol: float):
    """A list of garbage chunks (written one after another)."""
    return st.lists(garbage_chunk(protocol), min_size=1, max_size=12)


# ------------------------------------------------------------------------------ checks
def _serves_every_servo(bus: simulator.SimulatedBus, port: simulator.InProcessPort,
                        protocol: float, tries: int) -> None:
    """The stock SDK Pings and Reads Present Position of IDs 1-3 within ``tries`` attempts."""
    ph = sdk.PacketHandler(protocol)
    model_number = 1020 if protocol == 2.0 else 12
    for sid in (1, 2, 3):
        for attempt in range(tries):
            model, result, error = ph.ping(port, sid)
            if result == sdk.COMM_SUCCESS:
                break
            assert attempt + 1 < tries, f"ID {sid}: {ph.getTxRxResult(result)}"
        assert (model, error) == (model_number, 0)
        expected = round(bus.servo(sid).present_position)
        for attempt in range(tries):
            if protocol == 2.0:
                value, result, error = ph.read4ByteTxRx(port, sid, PRESENT_X)
            else:
                value, result, error = ph.read2ByteTxRx(port, sid, PRESENT_AX)
            if result == sdk.COMM_SUCCESS:
                break
            assert attempt + 1 < tries, f"ID {sid}: {ph.getTxRxResult(result)}"
        assert error == 0 and value == expected


def _well_formed(reply: bytes, protocol: float) -> bool:
    if protocol == 2.0:
        return (len(reply) >= 11 and reply[:4] == b"\xff\xff\xfd\x00"
                and reply[5] | reply[6] << 8 == len(reply) - 7 and reply[7] == 0x55
                and crc16(reply[:-2]) == reply[-2] | reply[-1] << 8)
    return (len(reply) >= 6 and reply[:2] == b"\xff\xff" and reply[3] == len(reply) - 4
            and checksum1(reply[2:-1]) == reply[-1])


def _settle(bus: simulator.SimulatedBus, port: simulator.InProcessPort, protocol: float) -> None:
    """Let the line idle past the byte-to-byte timeout (a partial packet is then abandoned)."""
    bus.clock.advance(2 * (framing.BYTE_GAP_S if protocol == 2.0 else framing.BYTE_GAP1_S))
    port.clearPort()


# ------------------------------------------------------------------------------ tests
@fuzz_settings(150)
@given(protocol=st.sampled_from([2.0, 1.0]), chunks=st.data())
def test_garbage_through_the_port_then_the_sdk_still_works(protocol, chunks):
    """Garbage written to the port; after an idle line, the stock SDK's first Ping and Read
    of every servo succeed."""
    bus, port = make(protocol)
    for chunk in chunks.draw(garbage(protocol)):
        assert port.writePort(chunk) == len(chunk)
        port.clearPort()
    _settle(bus, port, protocol)
    _serves_every_servo(bus, port, protocol, tries=1)


@fuzz_settings(150)
@given(protocol=st.sampled_from([2.0, 1.0]), chunks=st.data())
def test_garbage_through_exchange_never_raises(protocol, chunks):
    """``bus.exchange`` on garbage returns bytes (CRC-error statuses at most), never raises."""
    bus, port = make(protocol)
    for chunk in chunks.draw(garbage(protocol)):
        reply = bus.exchange(chunk)
        assert isinstance(reply, bytes)
        bus.clock.advance(1e-4)
    _settle(bus, port, protocol)
    _serves_every_servo(bus, port, protocol, tries=1)


@fuzz_settings(200)
@given(protocol=st.sampled_from([2.0, 1.0]), data=st.data())
def test_random_valid_packets_never_crash_the_bus(protocol, data):
    """Valid-CRC packets with any ID, instruction and parameters: replies are well formed,
    and every servo that still has its ID, baud rate and protocol answers a Ping."""
    bus, port = make(protocol)
    packets = data.draw(st.lists(_packet(protocol), min_size=1, max_size=8))
    for pkt in packets:
        fast = protocol == 2.0 and pkt[7] in (0x8A, 0x9A)
        for _t, reply in bus.receive(pkt, bus.clock.now(), bus.clock.now()):
            # a Fast Sync/Bulk Read reply is cut short where a listed servo is missing
            assert fast or _well_formed(reply, protocol), reply.hex(" ")
        bus.clock.advance(data.draw(st.sampled_from([0.0, 1e-3, 0.05, 1.0])))
    bus.clock.advance(3.0)  # past any reboot
    _settle(bus, port, protocol)
    ph = sdk.PacketHandler(protocol)
    ids = [s.id for s in bus.servos]
    for servo in bus.servos:
        if (ids.count(servo.id) == 1 and servo.hears(port.baudrate)
                and servo.protocol_type == protocol and servo.id <= 252):
            try:
                _model, result, _error = ph.ping(port, servo.id)
            except IndexError:  # the SDK's Protocol 1.0 ping reads the model number unchecked
                result = sdk.COMM_RX_CORRUPT
            assert result == sdk.COMM_SUCCESS, f"ID {servo.id}: {ph.getTxRxResult(result)}"


def test_the_resync_check_can_fail():
    """The check fails when a servo really is gone (so the fuzz tests can fail)."""
    bus, port = make(2.0)
    bus.faults.set_absent(2)
    with pytest.raises(AssertionError, match="ID 2"):
        _serves_every_servo(bus, port, 2.0, tries=2)


# Found by the fuzzer: a Fast Sync/Bulk Read whose reply would exceed 65535 bytes raised
# ValueError out of SimulatedBus.receive.
@pytest.mark.parametrize(("inst", "params"), [(0x8A, b"\x84\x00\xff\xff\x01"),
                                              (0x9A, b"\x01\x84\x00\xff\xff")])
def test_a_fast_read_of_65535_bytes(inst, params):
    """Fast (Sync|Bulk) Read of 65535 bytes from one servo: no exception, no oversized reply."""
    bus, _port = make(2.0)
    reply = bus.exchange(framing.instruction2(0xFE, inst, params))
    assert isinstance(reply, bytes) and len(reply) <= framing.MAX_LEN2 + 7


# Found by the fuzzer: abandoned bytes used to be rescanned when the next byte arrived, and a
# reply they triggered (a checksum error for ID 1) went out on top of the reply to the next
# request; the stock SDK took it for its answer (IndexError in its Protocol 1.0 ping).
def test_an_idle_line_forgets_garbage():
    """Garbage, 1 s of silence, then the SDK's first Ping gets its own reply."""
    bus, port = make(1.0)
    for chunk in (b"\xff\xff\xfd", b"\xff\xff\x01\x04\x01\x00\x00", b"\x00"):
        port.writePort(chunk)
    bus.clock.advance(1.0)
    port.clearPort()
    model, result, error = sdk.PacketHandler(1.0).ping(port, 1)
    assert (model, result, error) == (12, sdk.COMM_SUCCESS, 0)


def test_the_tcp_server_survives_garbage_clients(first_line, url_port_handler, monkeypatch):
    """``python -m simulator --tcp 0``: clients that send 64 KiB of garbage, or half a packet,
    then hang up; the next client's stock SDK pings and reads every servo."""
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(root / "config" / "sim.toml"),
         "--tcp", "0"], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout is not None
        url = first_line(proc.stdout, 20.0).strip()
        host, port = url.removeprefix("socket://").rsplit(":", 1)
        rng = random.Random(6)
        for payload in (rng.randbytes(65536), framing.instruction2(1, 0x03, b"\x40\x00\x01")[:9],
                        b"\xff\xff\xfd\x00\x01\xff\x03" + rng.randbytes(100)):
            with socket.create_connection((host, int(port)), timeout=5.0) as client:
                client.sendall(payload)
        # the server is another process: on a loaded host it may still be reading the garbage,
        # and a reply may take longer than the 34 ms a USB adapter's budget allows; each request
        # is given 202 ms, and tried until it succeeds or 10 s pass
        monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 100)
        port_handler = url_port_handler(url)
        assert port_handler.openPort()
        ph = sdk.PacketHandler(2.0)

        def answered(call):
            deadline = time.monotonic() + 10.0
            while True:
                out = call()
                if out[1] != sdk.COMM_RX_TIMEOUT or time.monotonic() > deadline:
                    return out
                port_handler.clearPort()

        try:
            for sid in (1, 2, 3):
                model, result, _ = answered(lambda sid=sid: ph.ping(port_handler, sid))
                assert (model, result) == (1020, sdk.COMM_SUCCESS), ph.getTxRxResult(result)
                _value, result, error = answered(
                    lambda sid=sid: ph.read4ByteTxRx(port_handler, sid, PRESENT_X)
                )
                assert (result, error) == (sdk.COMM_SUCCESS, 0), ph.getTxRxResult(result)
        finally:
            port_handler.closePort()
        assert proc.poll() is None, "the server died"
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=10)
    assert b"Traceback" not in err, err.decode(errors="replace")
