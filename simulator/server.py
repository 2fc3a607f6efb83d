"""Serving a simulated bus to another process: a pseudo-terminal or TCP on 127.0.0.1.

Both run on the wall clock (:class:`simulator.WallClock`). With ``bus.wire_timing`` on, each
status packet is written when its last byte would have arrived on a real bus: Return Delay Time
plus 10 bits per byte at the baud rate after the instruction. One thread, one ``select`` loop;
SIGINT/SIGTERM end it cleanly.

Owns: :class:`Server`, :func:`open_pty`, :func:`pty_baudrate`, :func:`tcp_listener`. Imports only
the bus (what it serves); the command line is :mod:`simulator.cli`.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import select
import signal
import socket
import termios
import tty
from collections.abc import Callable
from typing import Any, TextIO

from simulator.bus import SimulatedBus

__all__ = ["Server", "open_pty", "pty_baudrate", "tcp_listener"]

_MAX_WAIT_S = 0.1  # longest select() wait, s (so a stop request is seen promptly)
_QUICKACK = getattr(socket, "TCP_QUICKACK", None)  # Linux only


def _speed_table() -> dict[int, int]:
    table = {}
    for name in dir(termios):
        if name.startswith("B") and name[1:].isdigit():
            table[getattr(termios, name)] = int(name[1:])
    return table


_SPEEDS = _speed_table()


def open_pty() -> tuple[int, int, str]:
    """A raw pseudo-terminal pair -> (master fd, slave fd, slave device path)."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


def pty_baudrate(slave_fd: int) -> int | None:
    """The baud rate the client set on the pty (bps), or None if it cannot be told."""
    try:
        attrs = termios.tcgetattr(slave_fd)
    except termios.error:
        return None
    return _SPEEDS.get(attrs[5]) or None


class Server:
    """Serves ``bus`` over one byte stream at a time.

    Parameters
    ----------
    bus : SimulatedBus
        The bus, normally on a :class:`simulator.WallClock`.
    """

    def __init__(self, bus: SimulatedBus, events: TextIO | None = None) -> None:
        self.bus = bus
        self.stopping = False
        self.stop_signal: int | None = None  # the signal that stopped the loop, if any
        self.events = events
        self._pending: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._armed: dict[int, bool] = {}
        self._tripped: dict[int, float | None] = {}
        self._moving: dict[int, bool] = {}

    def stop(self, signum: int | None = None, *_args: Any) -> None:
        """Ask the loop to finish (safe from a signal handler; ``signum`` is kept in
        :attr:`stop_signal`)."""
        if signum is not None:
            self.stop_signal = signum
        self.stopping = True

    def install_signal_handlers(self) -> None:
        """Stop on SIGINT and SIGTERM."""
        signal.signal(signal.SIGINT, self.stop)
        signal.signal(signal.SIGTERM, self.stop)

    # ---------------------------------------------------------------- core loop
    def _feed(self, data: bytes, baud: float) -> None:
        bus = self.bus
        now = bus.clock.now()
        bt = 10.0 / baud
        first = now - len(data) * bt if bus.wire_timing else now
        for t_start, pkt in bus.receive(data, first, now, baud):
            due = t_start + len(pkt) * bt if bus.wire_timing else now
            self._seq += 1
            heapq.heappush(self._pending, (due, self._seq, pkt))

    def _report_events(self) -> None:
        """With ``events``: bring every servo to now and print one line per change:
        ``watchdog armed id=N t=T``, ``watchdog tripped id=N t=T last_heard=T0 position=P``,
        ``moving id=N t=T position=P``, ``stopped id=N t=T position=P`` (times on the
        server's clock, s; positions in ticks)."""
        if self.events is None:
            return
        now = self.bus.clock.now()
        for servo in self.bus.servos:
            servo.sync(now)
            sid = servo.id
            armed = bool(servo.mem[98]) and not servo.watchdog_tripped
            if armed and not self._armed.get(sid, False):
                print(f"watchdog armed id={sid} t={now:.6f}", file=self.events, flush=True)
            self._armed[sid] = armed
            moving = servo.moving
            if moving != self._moving.get(sid, False):
                word = "moving" if moving else "stopped"
                print(f"{word} id={sid} t={now:.6f} position={servo.present_position}",
                      file=self.events, flush=True)
            self._moving[sid] = moving
            trip = servo.watchdog_trip_time
            if trip is not None and trip != self._tripped.get(sid):
                print(f"watchdog tripped id={sid} t={trip:.6f} last_heard={servo.last_heard:.6f}"
                      f" position={servo.present_position}", file=self.events, flush=True)
            self._tripped[sid] = trip

    def _flush_due(self, write: Callable[[bytes], None]) -> None:
        now = self.bus.clock.now()
        pending = self._pending
        while pending and pending[0][0] <= now:
            _due, _seq, pkt = heapq.heappop(pending)
            write(pkt)

    def _timeout(self) -> float:
        if not self._pending:
            return _MAX_WAIT_S
        return max(0.0, min(_MAX_WAIT_S, self._pending[0][0] - self.bus.clock.now()))

    def serve_fd(self, fd: int, baud_of: Callable[[], float]) -> None:
        """Serve the non-blocking fd ``fd`` until stopped; ``baud_of()`` -> baud, bps."""

        def write(pkt: bytes) -> None:
            view = memoryview(pkt)
            while view:
                try:
                    n = os.write(fd, view)
                except BlockingIOError:
                    select.select([], [fd], [], _MAX_WAIT_S)
                    continue
                view = view[n:]

        while not self.stopping:
            ready, _, _ = select.select([fd], [], [], self._timeout())
            if ready:
                try:
                    data = os.read(fd, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:  # EIO: no client holds the slave end right now
                    data = b""
                    select.select([], [], [], _MAX_WAIT_S)
                if data:
                    self._feed(data, baud_of())
            self._flush_due(write)
            self._report_events()

    def serve_pty(self, master: int, slave: int) -> None:
        """Serve a pty pair until stopped; the client opens the slave path."""
        default = float(self.bus.baudrate)

        def baud() -> float:
            return float(pty_baudrate(slave) or default)

        self.serve_fd(master, baud)

    def serve_tcp(self, listener: socket.socket) -> None:
        """Accept one client at a time on ``listener`` and serve it until stopped."""
        listener.settimeout(_MAX_WAIT_S)
        baud = float(self.bus.baudrate)
        while not self.stopping:
            try:
                conn, _addr = listener.accept()
            except (TimeoutError, InterruptedError):
                continue
            with conn:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn.setblocking(False)
                self._pending.clear()
                self._serve_socket(conn, baud)

    def _serve_socket(self, conn: socket.socket, baud: float) -> None:
        def write(pkt: bytes) -> None:
            with contextlib.suppress(OSError):
                conn.sendall(pkt)

        while not self.stopping:
            ready, _, _ = select.select([conn], [], [], self._timeout())
            if ready:
                try:
                    data = conn.recv(4096)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    return
                if not data:
                    return  # the client closed the connection
                if _QUICKACK is not None:
                    # acknowledge at once: a client with Nagle on (pyserial's socket://) holds
                    # its next packet until our ACK, and a delayed ACK (40 ms) would make it
                    # miss the SDK's timeout after a packet that gets no reply (Sync Write)
                    with contextlib.suppress(OSError):
                        conn.setsockopt(socket.IPPROTO_TCP, _QUICKACK, 1)
                self._feed(data, baud)
            self._flush_due(write)
            self._report_events()


def tcp_listener(port: int) -> socket.socket:
    """A TCP socket listening on 127.0.0.1:``port`` (0: any free port)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    sock.listen(1)
    return sock
