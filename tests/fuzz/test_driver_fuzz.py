"""Fuzzing the driver with bad replies: only GimbalError subclasses, never a hang.

A fake port (duck-typing ``dynamixel_sdk.PortHandler``, the full method list of
``simulator/port.py``) forwards every instruction to a real simulator, then answers with its
reply mutated: bits flipped, cut short, extended, replaced by random bytes, dropped,
duplicated, delayed past the timeout, or re-framed with a *valid* CRC around a wrong ID, error
byte or length, or (Fast Sync Read) with two segments swapped or one segment's ID changed. Time
is a virtual clock; a read with nothing to deliver jumps it to the packet deadline, so every
timeout happens at once. ``DynamixelBus`` (connect, read_positions, read_health, write_goals,
stop, close) must then raise only GimbalError subclasses, and every position read it accepts
must equal what the simulator's servos really hold (they rest at distinct positions).
"""

from __future__ import annotations

import os
from collections import deque
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator
from gimbalctl.dynamixel.bus import DynamixelBus
from gimbalctl.errors import GimbalError
from simulator import checksum, framing

SCALE = float(os.environ.get("GIMBALCTL_FUZZ_SCALE", "1"))
XM, AX = "XM430-W350", "AX-12A"
MAX_PORT_CALLS = 200_000  # far more than any transaction sequence here needs
MAX_VIRTUAL_S = 3600.0
# "pass" first (what hypothesis shrinks towards); the valid-CRC "reframe" modes weigh triple:
# a reply with a bad CRC is refused early, a well-framed lie goes deeper
MODES = ["pass", "flip", "cut", "extend", "random", "drop", "dup", "delay", "noise",
         "garbage_prefix", *["reframe_id", "reframe_error", "reframe_length"] * 3,
         *["reframe_segments"] * 3]
# where the servos rest (distinct, so that a reply handed to the wrong servo shows)
POSITIONS = {2.0: {1: 1500, 2: 2048, 3: 2600}, 1.0: {1: 400, 2: 512, 3: 600}}


class Hang(BaseException):  # not an Exception: the driver must not swallow it
    """The driver kept polling the port (or the clock) without end."""


class FuzzPort:
    """A ``PortHandler`` look-alike whose replies are the simulator's, mutated by ``draw``.

    Parameters
    ----------
    bus : simulator.SimulatedBus
        The simulator producing the true replies (shares :attr:`clock`).
    draw : callable
        ``draw(strategy) -> value`` (hypothesis ``data.draw``): picks each mutation.
    rate : int
        Percentage of replies that are mutated.
    """

    def __init__(self, bus: simulator.SimulatedBus, draw: Any, rate: int) -> None:
        self.bus = bus
        self.clock = bus.clock
        self.draw = draw
        self.rate = rate
        self.port_name = "fuzz"
        self.is_open = False
        self.baudrate = 1_000_000
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.tx_time_per_byte = 0.01
        self.is_using = False
        self.ser = None
        self.calls = 0
        self.mutations: dict[str, int] = {}
        self._rx: deque[tuple[float, bytearray]] = deque()  # (arrival time s, bytes left)

    # -- bookkeeping -------------------------------------------------------------------------
    def _tick(self) -> None:
        self.calls += 1
        if self.calls > MAX_PORT_CALLS or self.clock.now() > MAX_VIRTUAL_S:
            raise Hang(f"{self.calls} port calls, {self.clock.now():.1f} s virtual time")

    # -- open / close ------------------------------------------------------------------------
    def openPort(self) -> bool:
        return self.setBaudRate(self.baudrate)

    def closePort(self) -> None:
        self._rx.clear()
        self.is_open = False

    def clearPort(self) -> None:
        self._tick()
        now = self.clock.now()
        while self._rx and self._rx[0][0] <= now:
            self._rx.popleft()

    def setPortName(self, port_name: str) -> None:
        self.port_name = port_name

    def getPortName(self) -> str:
        return self.port_name

    def setBaudRate(self, baudrate: int) -> bool:
        if self.getCFlagBaud(baudrate) <= 0:
            return False
        self.baudrate = baudrate
        return self.setupPort(baudrate)

    def getBaudRate(self) -> int:
        return self.baudrate

    def getCFlagBaud(self, baudrate: int) -> int:
        return baudrate if baudrate in simulator.port.SDK_BAUDRATES else -1

    def setupPort(self, cflag_baud: int) -> bool:
        self.is_open = True
        self._rx.clear()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    # -- bytes -------------------------------------------------------------------------------
    def getBytesAvailable(self) -> int:
        self._tick()
        now = self.clock.now()
        return sum(len(d) for t, d in self._rx if t <= now)

    def writePort(self, packet: Any) -> int:
        self._tick()
        if not self.is_open:
            return 0
        data = bytes(packet)
        t0 = self.clock.now()
        self.clock.advance(len(data) * 10.0 / self.baudrate)
        t1 = self.clock.now()
        replies = [pkt for _t, pkt in self.bus.receive(data, t0, t1, self.baudrate)]
        if not replies and self.draw(st.integers(0, 99)) < self.rate // 4:
            replies = [b""]  # unsolicited bytes after an instruction that gets no reply
        for reply in replies:
            for delay, chunk in self._mutate(reply):
                if chunk:
                    self._rx.append((t1 + 1e-5 + delay, bytearray(chunk)))
        return len(data)

    def readPort(self, length: int) -> bytes:
        self._tick()
        if length <= 0:
            return b""
        now = self.clock.now()
        deadline = (self.packet_start_time + self.packet_timeout) / 1000.0
        if not (self._rx and self._rx[0][0] <= now):
            if self._rx and self._rx[0][0] <= deadline:
                self.clock.advance_to(self._rx[0][0])
            else:
                self.clock.advance_to(max(now, deadline) + 1e-6)
                return b""
        _t, chunk = self._rx[0]
        out = bytes(chunk[:length])
        del chunk[:length]
        if not chunk:
            self._rx.popleft()
        return out

    # -- timeouts (ms on the virtual clock, the SDK's formulas) ------------------------------
    def setPacketTimeout(self, packet_length: int) -> None:
        from dynamixel_sdk import port_handler

        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length
                               + port_handler.LATENCY_TIMER * 2.0 + 2.0)

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = msec

    def isPacketTimeout(self) -> bool:
        self._tick()
        if self.getTimeSinceStart() > self.packet_timeout:
            self.packet_timeout = 0
            return True
        return False

    def getCurrentTime(self) -> float:
        return self.clock.now() * 1000.0

    def getTimeSinceStart(self) -> float:
        elapsed = self.getCurrentTime() - self.packet_start_time
        if elapsed < 0.0:
            self.packet_start_time = self.getCurrentTime()
        return elapsed

    # -- mutations ---------------------------------------------------------------------------
    def _mutate(self, reply: bytes) -> list[tuple[float, bytes]]:
        """The chunks (delay s, bytes) that arrive instead of ``reply``."""
        draw = self.draw
        if reply and draw(st.integers(0, 99)) >= self.rate:
            return [(0.0, reply)]
        mode = draw(st.sampled_from(MODES[1:])) if reply else "noise"
        self.mutations[mode] = self.mutations.get(mode, 0) + 1
        p2 = self.bus.protocol == 2.0
        if mode == "flip":
            b = bytearray(reply)
            for _ in range(draw(st.integers(1, 3))):
                b[draw(st.integers(0, len(b) - 1))] ^= draw(st.integers(1, 255))
            return [(0.0, bytes(b))]
        if mode == "cut":
            return [(0.0, reply[: draw(st.integers(0, len(reply) - 1))])]
        if mode == "extend":
            return [(0.0, reply + draw(st.binary(min_size=1, max_size=32)))]
        if mode in ("random", "noise"):
            return [(0.0, draw(st.binary(min_size=1, max_size=64)))]
        if mode == "drop":
            return []
        if mode == "dup":
            return [(0.0, reply), (0.0, reply)]
        if mode == "delay":
            return [(draw(st.sampled_from([0.002, 0.005, 0.02, 0.2])), reply)]
        if mode == "garbage_prefix":
            return [(0.0, draw(st.binary(min_size=1, max_size=16)) + reply)]
        if mode == "reframe_segments":
            if p2 and reply[4] == 0xFE and (len(reply) - 8) % 3 == 0:
                return [(0.0, self._reframe_segments(reply))]
            mode = "reframe_id"
        # re-framed with a valid CRC / checksum around a wrong ID, error byte or length
        if p2:
            sid, body = reply[4], bytearray(framing.unstuff(reply[7:-2]))  # 0x55 ERR params
        else:
            sid, body = reply[2], bytearray(reply[4:-1])  # ERR params
        err_at = 1 if p2 else 0
        if mode == "reframe_id":
            sid = draw(st.integers(0, 255).filter(lambda i: i != sid))
        elif mode == "reframe_error" and len(body) > err_at:
            body[err_at] = draw(st.integers(1, 255))
        elif mode == "reframe_length":
            n = len(body) - err_at - 1
            keep = draw(st.integers(0, max(0, n + 8)))
            params = bytes(body[err_at + 1:])[:keep]
            params += draw(st.binary(min_size=max(0, keep - n), max_size=max(0, keep - n)))
            body = body[: err_at + 1] + params
        if p2:
            return [(0.0, framing.status2(sid, body[1] if len(body) > 1 else 0, bytes(body[2:])))]
        return [(0.0, framing.status1(sid, body[0] if body else 0, bytes(body[1:])))]


    def _reframe_segments(self, reply: bytes) -> bytes:
        """A Fast Sync Read reply (3 segments) with two segments swapped or one segment's ID
        changed, every cumulative segment CRC recomputed (so the packet is well framed)."""
        size = (len(reply) - 8) // 3
        segs = [bytearray(reply[8 + k * size : 6 + (k + 1) * size]) for k in range(3)]
        i, j = self.draw(st.sampled_from([(0, 1), (0, 2), (1, 2)]))
        if self.draw(st.booleans()):
            segs[i], segs[j] = segs[j], segs[i]
        else:
            segs[i][1] = self.draw(st.integers(0, 255).filter(lambda v: v != segs[i][1]))
        out = bytearray(reply[:8])
        for seg in segs:
            out += seg
            crc = checksum.crc16(out)
            out += bytes((crc & 0xFF, crc >> 8))
        return bytes(out)


def fuzz_settings(n: int) -> settings:
    """``n`` examples (times GIMBALCTL_FUZZ_SCALE), no deadline."""
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _servos(protocol: float) -> tuple[dict[int, str], list[tuple]]:
    model = XM if protocol == 2.0 else AX
    if protocol == 2.0:
        specs = [(1, XM, 1024, 3072), (2, XM, 1024, 3072), (3, XM)]
    else:
        specs = [(1, AX), (2, AX), (3, AX)]
    return {1: model, 2: model, 3: model}, specs


def _only_gimbal_errors(call: Any, *args: Any) -> Any:
    """``call(*args)``; a GimbalError (with a message) is an allowed outcome, returned."""
    try:
        return call(*args)
    except GimbalError as exc:
        assert str(exc).strip(), f"{type(exc).__name__} without a message"
        return exc


def _exercise(port: FuzzPort, protocol: float, *, retries: int = 2,
              stream_rate: int | None = None) -> list[Any]:
    """connect, then stream, read health, stop and close; the outcome of each step.

    ``stream_rate`` (percent) replaces the port's mutation rate once connect has succeeded.
    The goals are where the servos rest, so every accepted position read must equal it.
    """
    _servo_models, specs = _servos(protocol)
    truth = [port.bus.servo(i).present_position for i in (1, 2, 3)]
    dxl = DynamixelBus(port, specs, protocol=protocol, latency_ms=1, retries=retries,
                       return_delay_us=0, watchdog_ms=100 if protocol == 2.0 else 0)
    outcomes = [_only_gimbal_errors(dxl.connect)]
    if not isinstance(outcomes[0], GimbalError):
        if stream_rate is not None:
            port.rate = stream_rate
        with _quiet_streaming(dxl):
            for _ in range(3):
                outcomes.append(_only_gimbal_errors(dxl.write_goals, truth))
                outcomes.append(_only_gimbal_errors(dxl.read_positions))
                if not isinstance(outcomes[-1], GimbalError):
                    assert outcomes[-1].tolist() == truth, port.mutations
                assert [port.bus.servo(i).present_position for i in (1, 2, 3)] == truth
        outcomes.append(_only_gimbal_errors(dxl.read_health))
    failed = dxl.stop()  # documented: never raises a GimbalError
    assert isinstance(failed, dict)
    assert all(isinstance(e, GimbalError) for e in failed.values())
    dxl.close()
    dxl.close()
    return outcomes


class _quiet_streaming:  # used like a function
    """``dxl.streaming()`` whose arming / disarming may fail with a GimbalError."""

    def __init__(self, dxl: DynamixelBus) -> None:
        self.cm = dxl.streaming()

    def __enter__(self) -> None:
        _only_gimbal_errors(self.cm.__enter__)

    def __exit__(self, *exc: object) -> bool:
        _only_gimbal_errors(self.cm.__exit__, None, None, None)
        return False


@fuzz_settings(200)
@given(protocol=st.sampled_from([2.0, 1.0]), connect_rate=st.sampled_from([0, 3, 10, 100]),
       stream_rate=st.sampled_from([10, 40, 100]), retries=st.sampled_from([2, 0]),
       data=st.data())
def test_mutated_replies_raise_only_gimbal_errors(protocol, connect_rate, stream_rate, retries,
                                                  data):
    """Every step ends in a result or a GimbalError; no IndexError, struct.error, hang..."""
    servos, _ = _servos(protocol)
    bus = simulator.SimulatedBus(servos, protocol=protocol, positions=POSITIONS[protocol])
    port = FuzzPort(bus, data.draw, connect_rate)
    _exercise(port, protocol, retries=retries, stream_rate=stream_rate)


def test_without_mutations_everything_works():
    """The fake port itself is faithful: no mutation, no error."""
    for protocol in (2.0, 1.0):
        servos, _ = _servos(protocol)
        port = FuzzPort(simulator.SimulatedBus(servos, protocol=protocol), lambda s: 99, 0)
        outcomes = _exercise(port, protocol)
        assert len(outcomes) == 8
        assert not [o for o in outcomes if isinstance(o, GimbalError)], outcomes


def test_a_port_that_always_answers_half_a_packet_fails_fast():
    """Every reply is a header that never completes: connect fails with a GimbalError within
    one virtual second (timeouts and retries are bounded)."""
    servos, _ = _servos(2.0)
    bus = simulator.SimulatedBus(servos)
    port = FuzzPort(bus, lambda s: 0, 100)
    port._mutate = lambda reply: [(0.0, b"\xff\xff\xfd\x00\x01\x07\x00\x55")]  # type: ignore
    outcomes = _exercise(port, 2.0)
    assert isinstance(outcomes[0], GimbalError)
    assert bus.clock.now() < 1.0


def test_the_hang_guard_trips():
    """A driver loop that polls forever is reported as a Hang, not waited out."""
    servos, _ = _servos(2.0)
    port = FuzzPort(simulator.SimulatedBus(servos), lambda s: 0, 0)
    port.openPort()
    with pytest.raises(Hang, match=r"port calls, .* s virtual time"):
        while True:
            port.getBytesAvailable()
