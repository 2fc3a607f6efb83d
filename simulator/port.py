"""An in-process port that dynamixel-sdk's PacketHandler and GroupSync*/GroupBulk* accept.

:class:`InProcessPort` duck-types ``dynamixel_sdk.PortHandler`` (same methods and attributes),
but its bytes go to and come from a :class:`simulator.SimulatedBus`, and its time is
``bus.clock``: writing advances the clock by the wire time of the instruction (10 bits per byte
at the port's baud rate); reading advances it to the moment the requested bytes have arrived
(Return Delay Time + wire time of the status packet). When the awaited bytes will not come
before the SDK's packet timeout, reading jumps the clock just past the timeout, so a missing
reply times out deterministically in virtual time instead of spinning forever.

Owns: :class:`InProcessPort`. Imports only the bus and the clock, and not ``dynamixel_sdk``
(it duck-types the SDK's port).
"""

from __future__ import annotations

import sys
from collections import deque
from typing import Any

from simulator.bus import SimulatedBus
from simulator.clock import VirtualClock

__all__ = ["SDK_BAUDRATES", "InProcessPort"]

# the baud rates dynamixel_sdk.PortHandler.getCFlagBaud accepts
SDK_BAUDRATES = frozenset({9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000,
                           921600, 1000000, 1152000, 2000000, 2500000, 3000000, 3500000,
                           4000000})
_EPS_S = 1e-7  # how far past the deadline a timed-out read moves the clock, s


class InProcessPort:
    """A ``PortHandler`` look-alike wired to ``bus``.

    Parameters
    ----------
    bus : SimulatedBus
        The simulated bus.
    port_name : str
        Reported by ``getPortName()``.
    latency_timer_ms : float or None
        The latency constant of the SDK's timeout formula, ms; None reads the current
        ``dynamixel_sdk.port_handler.LATENCY_TIMER`` (so the usual monkeypatch applies), or 16.
    wire_timing : bool or None
        Whether bytes take their wire time (+ Return Delay Time); default True on a
        :class:`VirtualClock`, else ``bus.wire_timing``. Off: replies arrive at once.
    """

    def __init__(self, bus: SimulatedBus, port_name: str = "sim", *,
                 latency_timer_ms: float | None = None,
                 wire_timing: bool | None = None) -> None:
        self.bus = bus
        self.clock = bus.clock
        clock = bus.clock
        # a clock with only now() and sleep() (gimbalctl's Clock protocol) waits by sleeping
        self._advance_to = getattr(clock, "advance_to", None) or (
            lambda t: clock.sleep(t - clock.now()))
        # a VirtualClock is read and moved without a call on the hot paths (writePort,
        # readPort, setPacketTimeout): the same values as now() and advance_to(), cheaper
        self._vclock = clock if type(clock) is VirtualClock else None
        self.port_name = port_name
        self.is_open = False
        self.baudrate = 1_000_000  # the SDK's DEFAULT_BAUDRATE
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.tx_time_per_byte = 0.0
        self.is_using = False
        self.ser = None
        self.latency_timer_ms = latency_timer_ms
        if wire_timing is None:
            wire_timing = isinstance(self.clock, VirtualClock) or bus.wire_timing
        self.wire_timing = wire_timing
        self._byte_s = 0.0
        # pending status packets as the bus returns them: (t first byte starts (s), data);
        # only the first can be partly read: _off of its bytes are gone
        self._rx: deque[tuple[float, bytes]] = deque()
        self._off = 0

    # ---------------------------------------------------------------- open / close
    def openPort(self) -> bool:
        """Open at the current ``baudrate`` (like the SDK: ``setBaudRate(self.baudrate)``)."""
        return self.setBaudRate(self.baudrate)

    def closePort(self) -> None:
        """Close the port (pending bytes are lost)."""
        self._rx.clear()
        self._off = 0
        self.is_open = False

    def clearPort(self) -> None:
        """Discard every byte that has arrived by now (later bytes still arrive)."""
        rx = self._rx
        if not rx:
            return
        now = self.clock.now()
        bt = self._byte_s
        while rx:
            t_start, data = rx[0]
            arrived = self._arrived(t_start, data, now, bt)
            if arrived >= len(data):
                rx.popleft()
                self._off = 0
                continue
            self._off = max(self._off, arrived)
            break

    def setPortName(self, port_name: str) -> None:
        """Rename the port."""
        self.port_name = port_name

    def getPortName(self) -> str:
        """The port's name."""
        return self.port_name

    def setBaudRate(self, baudrate: int) -> bool:
        """Set ``baudrate`` (bps) and (re)open; False for a rate the SDK does not accept."""
        baud = self.getCFlagBaud(baudrate)
        if baud <= 0:
            return False
        self.baudrate = baudrate
        return self.setupPort(baud)

    def getBaudRate(self) -> int:
        """The port's baud rate, bps."""
        return self.baudrate

    def getCFlagBaud(self, baudrate: int) -> int:
        """``baudrate`` if the SDK would accept it, else -1."""
        return baudrate if baudrate in SDK_BAUDRATES else -1

    def setupPort(self, cflag_baud: int) -> bool:
        """Open the simulated line at ``self.baudrate``; the input buffer is emptied."""
        self.is_open = True
        self._rx.clear()
        self._off = 0
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        self._byte_s = 10.0 / self.baudrate if self.wire_timing else 0.0
        return True

    # ---------------------------------------------------------------- bytes
    @staticmethod
    def _arrived(t_start: float, data: bytes, now: float, bt: float) -> int:
        """How many bytes of ``data`` (first byte from ``t_start``, s) have fully arrived at
        ``now`` (s)."""
        if bt <= 0.0:
            return len(data) if now >= t_start else 0
        k = int((now - t_start) / bt + 1e-9)
        return 0 if k < 0 else min(k, len(data))

    def getBytesAvailable(self) -> int:
        """Bytes that have arrived and not been read."""
        now = self.clock.now()
        bt = self._byte_s
        off = self._off
        total = 0
        for t_start, data in self._rx:
            total += max(0, self._arrived(t_start, data, now, bt) - off)
            off = 0
        return total

    def writePort(self, packet: Any) -> int:
        """Send ``packet`` (bytes or list of ints) to the bus -> bytes written."""
        if not self.is_open:
            return 0
        data = bytes(packet)
        vc = self._vclock
        t0 = self.clock.now() if vc is None else vc.t
        t1 = t0 + len(data) * self._byte_s
        if self._byte_s:
            if vc is None:
                self._advance_to(t1)
            elif t1 > vc.t:
                vc.t = t1
        replies = self.bus.receive(data, t0, t1, self.baudrate)
        if replies:
            self._rx.extend(replies)
        return len(data)

    def readPort(self, length: int) -> bytes:
        """Up to ``length`` bytes that have arrived; waits (in bus time) for the awaited bytes
        as long as the packet timeout allows, then returns what has arrived (maybe b"")."""
        rx = self._rx
        if not rx:
            deadline = (self.packet_start_time + self.packet_timeout) / 1000.0
            if self.clock.now() <= deadline:
                self._advance_to(deadline + _EPS_S)
            return b""
        if length <= 0:
            return b""
        t_start, data = rx[0]
        n = len(data)
        t_end = t_start + n * self._byte_s
        vc = self._vclock
        if (self.clock.now() if vc is None else vc.t) < t_end:
            # not all there yet: wait for the whole status packet, or the timeout
            deadline = (self.packet_start_time + self.packet_timeout) / 1000.0
            if t_end > deadline:
                if self.clock.now() <= deadline:
                    self._advance_to(deadline + _EPS_S)
                return self._take_arrived(length)
            if vc is None:
                self._advance_to(t_end)
            else:
                vc.t = t_end  # later than now: advance_to(t_end)
        off = self._off
        end = off + length
        if end < n:  # part of the packet (the SDK first reads the header)
            self._off = end
            return data[off:end]
        rx.popleft()
        self._off = 0
        if end == n or not rx:
            return data[off:] if off else data
        return data[off:] + self._take_arrived(end - n)  # and from the next packets

    def _take_arrived(self, length: int) -> bytes:
        """Up to ``length`` bytes that have fully arrived by now (partial packets too)."""
        now = self.clock.now()
        bt = self._byte_s
        rx = self._rx
        out = bytearray()
        while rx and len(out) < length:
            t_start, data = rx[0]
            start = self._off
            avail = self._arrived(t_start, data, now, bt) - start
            if avail <= 0:
                break
            take = min(avail, length - len(out))
            out += data[start:start + take]
            if start + take >= len(data):
                rx.popleft()
                self._off = 0
            else:
                self._off = start + take
        return bytes(out)

    # ---------------------------------------------------------------- timeouts (bus time)
    def setPacketTimeout(self, packet_length: int) -> None:
        """Start a wait for ``packet_length`` bytes (the SDK's formula, ms on bus time)."""
        vc = self._vclock
        self.packet_start_time = (self.clock.now() if vc is None else vc.t) * 1000.0
        latency = self.latency_timer_ms
        if latency is None:
            mod = sys.modules.get("dynamixel_sdk.port_handler")
            latency = float(getattr(mod, "LATENCY_TIMER", 16)) if mod else 16.0
        self.packet_timeout = (self.tx_time_per_byte * packet_length + latency * 2.0 + 2.0)

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """Start a wait of ``msec`` ms (bus time)."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = msec

    def isPacketTimeout(self) -> bool:
        """Whether the current wait has expired (then the budget is set to 0, as in the SDK)."""
        if self.getTimeSinceStart() > self.packet_timeout:
            self.packet_timeout = 0
            return True
        return False

    def getCurrentTime(self) -> float:
        """Bus time, ms."""
        return self.clock.now() * 1000.0

    def getTimeSinceStart(self) -> float:
        """ms since the current wait started."""
        time_since = self.getCurrentTime() - self.packet_start_time
        if time_since < 0.0:
            self.packet_start_time = self.getCurrentTime()
        return time_since

    def __repr__(self) -> str:
        state = "open" if self.is_open else "closed"
        return f"InProcessPort({self.port_name!r}, {self.baudrate} bps, {state})"
