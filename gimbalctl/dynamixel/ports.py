"""Open a Dynamixel port by name: a serial device or a pyserial URL.

=============================  ===============================================================
name                           port
=============================  ===============================================================
``/dev/ttyUSB0``, ``/dev/pts/N``  :class:`SerialPortHandler`: the SDK's ``PortHandler`` on
                               ``serial.Serial``, opened with an exclusive lock
``socket://127.0.0.1:P``       :class:`UrlPortHandler`: the same through ``serial_for_url``
(any ``scheme://``)            (the stock ``PortHandler`` treats URLs as file names, §1.2)
=============================  ===============================================================

Both handler classes are the SDK's ``PortHandler`` with three changes: the packet timer runs on
``time.monotonic`` instead of the wall clock (docs/dynamixel.md §1.6 B9), the device is
locked so a second process gets :class:`~gimbalctl.errors.PortInUseError`, and
:meth:`SerialPortHandler.wait_readable` lets the driver sleep in ``select`` instead of spinning
while it waits for a reply. A simulated port is not opened by name here: it is built by
:class:`gimbalctl.Gimbal` and handed to the driver as a port object. Must not import the
simulator, the link or the bus.

:func:`open_port` also sets ``dynamixel_sdk.port_handler.LATENCY_TIMER`` (a module global that the
SDK reads at every timeout, §1.2) to the adapter's real latency timer: 16 ms is the FTDI default,
1 ms is what the README tells users to set. It is process-wide: the last port opened sets it.

A pseudo-terminal or a network URL has no latency timer, but the other end is a process (the
simulator, socat, ser2net): it answers only when the scheduler runs it, and on a loaded machine
that is tens of ms after the request (measured in docs/simulator.md, "Reply timeouts"). On such a
port (:func:`process_peer`) the SDK's latency constant is at least :data:`PEER_LATENCY_MS`, so a
reply timeout (wire time + 2 x latency + 2 ms) is about 52 ms there instead of about 4 ms.
"""

from __future__ import annotations

import errno
import select
import socket
import time

import serial
from dynamixel_sdk import port_handler as _sdk_port_handler
from dynamixel_sdk.port_handler import PortHandler

from gimbalctl.errors import BusError, InputError, PortInUseError

__all__ = [
    "PEER_LATENCY_MS",
    "SerialPortHandler",
    "UrlPortHandler",
    "open_port",
    "process_peer",
    "set_latency_timer",
]

PEER_LATENCY_MS = 25.0
"""The least latency constant (ms) on a port whose other end is a process (see above)."""

_termios_error: type[Exception]
try:  # POSIX: pyserial's tcflush on a vanished tty raises termios.error (not an OSError)
    import termios

    _termios_error = termios.error
except ImportError:  # pragma: no cover - Windows
    _termios_error = OSError
_IO_ERRORS = (serial.SerialException, OSError, _termios_error)


def process_peer(name: str) -> bool:
    """Whether the port called ``name`` leads to another process, not a USB adapter: a
    pseudo-terminal (``/dev/pts/N``) or a URL (``socket://…``)."""
    return name.startswith("/dev/pts/") or "://" in name


def set_latency_timer(latency_ms: float) -> None:
    """Set the SDK's ``LATENCY_TIMER`` (ms, 0..255) used in every packet timeout of this process."""
    if not (isinstance(latency_ms, int | float) and 0 <= latency_ms <= 255):
        raise InputError(f"latency timer must be in [0, 255] ms, got {latency_ms!r}")
    _sdk_port_handler.LATENCY_TIMER = latency_ms


class SerialPortHandler(PortHandler):
    """The SDK ``PortHandler`` on a serial device, locked, timed on the monotonic clock.

    Parameters
    ----------
    port_name : str
        Device path, e.g. ``/dev/ttyUSB0``.
    """

    is_open: bool  # set by the SDK's PortHandler.__init__ (an untyped base class)
    packet_timeout: float
    packet_start_time: float
    armed_timeout_ms = 0.0
    """The last reply timeout armed (ms), for error messages (the SDK zeroes its own)."""

    def setPacketTimeout(self, packet_length: int) -> None:
        """Arm the reply timer for ``packet_length`` bytes, as the SDK does (and remember it)."""
        super().setPacketTimeout(packet_length)
        self.armed_timeout_ms = self.packet_timeout

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """Arm the reply timer for ``msec`` ms (and remember it)."""
        super().setPacketTimeoutMillis(msec)
        self.armed_timeout_ms = msec

    def getCurrentTime(self) -> float:
        """Milliseconds on the monotonic clock (the SDK uses ``time.time``)."""
        return time.monotonic_ns() / 1e6

    def _open_serial(self) -> serial.SerialBase:
        return serial.Serial(
            port=self.port_name,
            baudrate=self.baudrate,
            bytesize=serial.EIGHTBITS,
            timeout=0,
            exclusive=True,
        )

    def setupPort(self, cflag_baud: int) -> bool:
        """Open the device at ``self.baudrate`` (non-blocking reads), as the SDK does."""
        if self.is_open:
            self.closePort()
        self.ser = self._open_serial()
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    # I/O: an unplugged adapter raises SerialException, OSError (EIO) or termios.error;
    # they become BusError, so callers that stop on bus faults stop on these too.
    def _lost(self, exc: Exception) -> BusError:
        return BusError(f"port {self.port_name!r}: I/O failed (adapter unplugged?): {exc}")

    def readPort(self, length: int) -> bytes:
        """Up to ``length`` bytes that have arrived; while a packet timer runs and nothing has
        arrived, waits in ``select`` for input or the timer's end (s) instead of returning at
        once, so the SDK's receive loops sleep instead of spinning (B9)."""
        try:
            data = self.ser.read(length)
            if data or self.packet_timeout <= 0:
                return data
            left_ms = self.packet_timeout - (self.getCurrentTime() - self.packet_start_time)
            if left_ms > 0 and self.wait_readable(left_ms / 1000.0):
                data = self.ser.read(length)
            return data
        except _IO_ERRORS as exc:
            raise self._lost(exc) from exc

    def writePort(self, packet: bytes | list[int]) -> int:
        """Write ``packet``; the number of bytes written."""
        try:
            return self.ser.write(packet)
        except _IO_ERRORS as exc:
            raise self._lost(exc) from exc

    def clearPort(self) -> None:
        """Discard the input buffer."""
        try:
            self.ser.reset_input_buffer()
        except _IO_ERRORS as exc:
            raise self._lost(exc) from exc

    def getBytesAvailable(self) -> int:
        """Bytes waiting in the input buffer."""
        try:
            return self.ser.in_waiting
        except _IO_ERRORS as exc:
            raise self._lost(exc) from exc

    def wait_readable(self, timeout_s: float) -> bool:
        """Block until input is available or ``timeout_s`` (s) passes; True if readable."""
        if timeout_s <= 0:
            return False
        try:
            ready, _, _ = select.select([self.ser.fileno()], [], [], timeout_s)
        except (OSError, ValueError) as exc:  # closed or lost descriptor
            raise self._lost(exc) from exc
        return bool(ready)


class UrlPortHandler(SerialPortHandler):
    """:class:`SerialPortHandler` on a pyserial URL such as ``socket://127.0.0.1:5000``."""

    def _open_serial(self) -> serial.SerialBase:
        ser = serial.serial_for_url(
            self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS, timeout=0
        )
        sock = getattr(ser, "_socket", None)
        if sock is not None:  # small packets must not wait for Nagle's algorithm
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return ser


def _open_error(name: str, exc: Exception) -> BusError:
    text = str(exc)
    code = getattr(exc, "errno", None)
    if "exclusively lock" in text or code in (errno.EBUSY, errno.EAGAIN):
        return PortInUseError(f"port {name!r} is already in use by another process ({text})")
    if code == errno.ENOENT or "No such file" in text:
        return BusError(f"port {name!r}: no such device (is the adapter plugged in?)")
    if code == errno.EACCES or "Permission denied" in text:
        return BusError(f"port {name!r}: permission denied (add your user to the 'dialout' group)")
    return BusError(f"port {name!r}: cannot open: {text}")


def open_port(name: str, baudrate: int, *, latency_ms: float = 16.0) -> SerialPortHandler:
    """Open the port called ``name`` at ``baudrate`` and return it, ready for the SDK.

    Parameters
    ----------
    name : str
        A device path or a pyserial URL (``socket://HOST:PORT``).
    baudrate : int
        Bits per second; one the SDK accepts (e.g. 57600, 1000000, 4000000).
    latency_ms : float
        The adapter's latency timer, ms; sets ``dynamixel_sdk.port_handler.LATENCY_TIMER``
        (at least :data:`PEER_LATENCY_MS` on a pty or URL).

    Raises
    ------
    PortInUseError
        Another process holds the device.
    BusError
        The device does not exist, may not be opened, or refuses the baud rate.
    InputError
        A bad name.
    """
    if not isinstance(name, str) or not name.strip() or "\x00" in name:
        raise InputError(f"port name must be a non-empty string without NUL, got {name!r}")
    set_latency_timer(max(latency_ms, PEER_LATENCY_MS) if process_peer(name) else latency_ms)
    port = UrlPortHandler(name) if "://" in name else SerialPortHandler(name)
    try:
        ok = port.setBaudRate(baudrate)
    except (serial.SerialException, OSError) as exc:
        raise _open_error(name, exc) from exc
    if not ok:
        raise BusError(f"port {name!r}: baud rate {baudrate!r} is not supported by dynamixel-sdk")
    return port
