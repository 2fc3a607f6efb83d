"""The MAVLink transport of the gimbal device: a pymavlink connection and the serving loop.

:class:`MavlinkLink` opens a pymavlink connection string (``udpin:HOST:PORT``,
``udpout:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:HOST:PORT`` or a serial ``DEV,BAUD``) for its
bytes only, and encodes and decodes with its own MAVLink 2 parser of the common dialect (robust
parsing: a bad frame becomes BAD_DATA, never an exception), so nothing depends on
``mavutil``'s process-wide dialect. With a signing key every message sent is signed and
unsigned or badly signed messages are dropped by the parser (BAD_DATA). On datagram links each
datagram is parsed on its own, so a truncated frame cannot swallow the next one.

:func:`serve` runs a :class:`~gimbalctl.mavlink.device.GimbalDevice` on a link until it is told
to stop or interrupted (Ctrl-C/SIGTERM arrive as KeyboardInterrupt): the caller closes live
control (brake and hold) and the link.

Owns :data:`DEFAULT_URL`, :class:`MavlinkLink`, :func:`serve`, :func:`run_device` (link, live
control and device, opened and closed in order), :func:`signing_timestamp`. Imports pymavlink,
the device, the geometry and quaternion types, the ``[mavlink]`` config type and the errors.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from importlib import metadata
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from gimbalctl.clock import Clock
from gimbalctl.errors import BusError, InputError, PortInUseError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink.device import GimbalDevice, LiveLike
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation.quaternion import Quaternion

__all__ = [
    "DEFAULT_URL",
    "MavlinkLink",
    "package_version",
    "run_device",
    "serve",
    "signing_timestamp",
]

DEFAULT_URL = "udpin:127.0.0.1:14560"
_SCHEMES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
_MAX_READS = 256  # datagrams or chunks read per poll before the device gets to send
_SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00:00 UTC, MAVLink's signing time origin, s


def signing_timestamp(unix_s: float) -> int:
    """MAVLink 2 signing time (units of 10 µs since 2015-01-01) of a Unix time, s."""
    return max(0, int((unix_s - _SIGNING_EPOCH) * 100_000))


class _Writer:
    def __init__(self, conn: Any) -> None:
        self.conn = conn

    def write(self, buf: bytes) -> None:
        self.conn.write(buf)


class MavlinkLink:
    """One MAVLink 2 connection of the device.

    Parameters
    ----------
    url : str
        pymavlink connection string (see the module docstring).
    system_id, component_id : int
        The ids every message is sent with.
    signing_key : bytes or None
        32-byte MAVLink 2 signing key: sign everything, accept only good signatures.
    unix_time : callable
        Wall-clock time (s since 1970) for the signing timestamp.
    """

    def __init__(
        self,
        url: str,
        *,
        system_id: int,
        component_id: int,
        signing_key: bytes | None = None,
        unix_time: Callable[[], float] = time.time,
    ) -> None:
        self.url = url
        self.conn = _open(url, system_id, component_id)
        self.datagrams = isinstance(self.conn, mavutil.mavudp)
        self.mav = mav.MAVLink(_Writer(self.conn), srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = signing_timestamp(unix_time())
        self.parser_errors = 0
        """Datagrams on which pymavlink's parser itself raised (counted, then dropped)."""

    def send(self, message: Any) -> None:
        """Pack (and sign) ``message`` and write it. UDP drops a send that fails (a peer
        that went away: the next status goes out again); a serial or TCP link that fails
        raises BusError."""
        try:
            self.mav.send(message)
        except OSError as exc:
            raise BusError(f"MAVLink link {self.url}: {exc.strerror or exc}") from None

    def receive(self, timeout_s: float) -> list[Any]:
        """Every message that arrives within ``timeout_s`` s (0: what is already there),
        BAD_DATA included."""
        out: list[Any] = []
        if not self.conn.select(max(0.0, timeout_s)):
            return out
        for _ in range(_MAX_READS):
            data = self.conn.recv(4096)
            if not data:
                break
            out += self._parse(bytes(data))
            if not self.conn.select(0.0):
                break
        return out

    def _parse(self, data: bytes) -> list[Any]:
        if self.datagrams:  # a datagram holds whole frames: forget any partial one
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            self.mav.expected_length = mav.HEADER_LEN_V1 + 2
        try:
            return self.mav.parse_buffer(data) or []
        except Exception:  # pymavlink's parser must not stop the device; count and drop
            self.parser_errors += 1
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            self.mav.expected_length = mav.HEADER_LEN_V1 + 2
            return []

    def close(self) -> None:
        """Release the socket or serial port."""
        self.conn.close()


def _open(url: str, system_id: int, component_id: int) -> Any:
    if not url.startswith(_SCHEMES) and ":" in url.split(",")[0]:
        raise InputError(
            f"--url {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "tcpin:HOST:PORT or a serial device DEV,BAUD"
        )
    try:
        return mavutil.mavlink_connection(
            url, source_system=system_id, source_component=component_id, autoreconnect=False
        )
    except OSError as exc:
        if exc.errno == 98:  # EADDRINUSE
            raise PortInUseError(f"--url {url!r}: address already in use") from None
        raise InputError(f"--url {url!r}: cannot open it: {exc.strerror or exc}") from None
    except (ValueError, IndexError) as exc:
        raise InputError(f"--url {url!r}: {exc}") from None


def serve(
    device: GimbalDevice,
    link: MavlinkLink,
    clock: Clock,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    max_wait_s: float = 0.05,
) -> None:
    """Receive, handle and send until ``should_stop()`` is true; waits on the link at most
    until the device's next due message (and ``max_wait_s`` s)."""
    while not should_stop():
        wait = min(max_wait_s, device.next_due() - clock.now())
        for message in link.receive(wait):
            device.handle(message)
        device.tick()


def package_version() -> str:
    """gimbalctl's installed version (GIMBAL_DEVICE_INFORMATION.firmware_version)."""
    try:
        return metadata.version("gimbalctl")
    except metadata.PackageNotFoundError:
        return "0.0.0"


def run_device(
    url: str,
    settings: MavlinkConfig,
    *,
    geometry: GimbalGeometry,
    servo_ids: tuple[int, ...],
    home: Quaternion,
    clock: Clock,
    start_live: Callable[[], LiveLike],
    model: str,
    version: str | None = None,
    ready: Callable[[GimbalDevice], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> GimbalDevice:
    """Open ``url``, start live control, serve until stopped or interrupted; then close live
    control (brake and hold) and the link, also on Ctrl-C/SIGTERM. The link is opened first,
    so a bad or busy address moves nothing. ``ready(device)`` is called once serving starts.
    Returns the device (its counters)."""
    link = MavlinkLink(
        url,
        system_id=settings.system_id,
        component_id=settings.component_id,
        signing_key=settings.signing_key,
    )
    try:
        live = start_live()
        try:
            device = GimbalDevice(
                live,
                geometry,
                settings,
                servo_ids=servo_ids,
                home=home,
                clock=clock,
                send=link.send,
                model=model,
                version=version or package_version(),
            )
            if ready is not None:
                ready(device)
            serve(device, link, clock, should_stop=should_stop)
            return device
        finally:
            live.close()
    finally:
        link.close()
