"""The MAVLink transport of the gimbal device: the links and the serving loop.

:class:`MavlinkLink` opens a connection string (``udpin:HOST:PORT`` or ``udp:HOST:PORT``:
listen; ``udpout:HOST:PORT``: send to that address; ``tcp:HOST:PORT``, ``tcpin:HOST:PORT`` or
a serial ``DEV,BAUD`` through pymavlink's ``mavutil``) for its bytes only, and encodes and
decodes with its own MAVLink 2 parser of the common dialect (robust parsing: a bad frame
becomes BAD_DATA, never an exception), so nothing depends on ``mavutil``'s process-wide
dialect. With a signing key every message sent is signed and unsigned or badly signed messages
are dropped by the parser (BAD_DATA), the signature checked before anything is recorded
(:mod:`.signing`). Each UDP datagram is parsed on its own, so a truncated frame cannot swallow
the next one.

Who gets telemetry on ``udpin``: only peers (address, port) that sent a message the device
accepted (from a system in ``accept_system_ids``, signed when signing is on), for as long as
they keep talking (:data:`PEER_TIMEOUT_S`), at most :data:`MAX_PEERS` at once. A socket that
sends one datagram of anything else gets nothing. ``udpout`` sends to its one address.

:func:`serve` runs a :class:`~gimbalctl.mavlink.device.GimbalDevice` on a link until it is told
to stop or interrupted (Ctrl-C/SIGTERM arrive as KeyboardInterrupt): the caller closes live
control (brake and hold) and the link.

Owns :data:`DEFAULT_URL`, :class:`MavlinkLink`, :func:`serve`, :func:`run_device` (link, live
control and device, opened and closed in order). Imports pymavlink, the device, the signing
module, the geometry and quaternion types, the ``[mavlink]`` config type and the errors.
"""

from __future__ import annotations

import contextlib
import select
import socket
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from gimbalctl.clock import Clock
from gimbalctl.errors import BusError, InputError, PortInUseError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink.device import GimbalDevice, LiveLike
from gimbalctl.mavlink.signing import SignedMAVLink, SigningState, signing_timestamp
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation.quaternion import Quaternion

__all__ = [
    "DEFAULT_URL",
    "MAX_PEERS",
    "PEER_TIMEOUT_S",
    "SWITCH_S",
    "MavlinkLink",
    "package_version",
    "run_device",
    "serve",
    "signing_timestamp",
]

DEFAULT_URL = "udpin:127.0.0.1:14560"
PEER_TIMEOUT_S = 10.0  # a udpin peer silent this long gets no more telemetry, s
MAX_PEERS = 8  # udpin peers served at once (the longest silent is dropped first)
_SCHEMES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")
_MAX_READS = 256  # datagrams or chunks read per poll before the device gets to send
SWITCH_S = 0.0005  # the GIL switch interval while serving, s (Python's default is 5 ms)

Peer = tuple[str, int] | None  # a UDP (host, port); None on a stream link


class _Writer:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))


class _Udp:
    """One UDP socket: listening (``udpin``/``udp``) or sending to one address (``udpout``).

    pymavlink's ``mavudp`` makes and binds the socket (the address is the user's ``--url``);
    this class reads and writes it itself, since ``mavudp.recv`` would make any sender its
    destination. SO_REUSEADDR (which mavudp sets) is cleared once bound, so no other socket can
    bind the same port and share our datagrams (a second device on it gets "in use")."""

    def __init__(self, url: str, system_id: int, component_id: int) -> None:
        self._conn = mavutil.mavlink_connection(
            url, source_system=system_id, source_component=component_id
        )
        self.port = self._conn.port  # the socket (named as in mavutil)
        self.listening = bool(self._conn.udp_server)
        self.port.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
        self.target: Peer = None
        if not self.listening:
            host, port = self._conn.destination_addr
            self.target = (socket.gethostbyname(host), int(port))

    def fileno(self) -> int:
        return self.port.fileno()

    def recv(self) -> tuple[bytes, Peer] | None:
        try:
            data, addr = self.port.recvfrom(65536)
        except (BlockingIOError, InterruptedError):
            return None
        except ConnectionRefusedError:  # an ICMP error of an earlier send
            return b"", None
        return data, (addr[0], addr[1])

    def sendto(self, buf: bytes, peer: tuple[str, int]) -> None:
        self.port.sendto(buf, peer)

    def close(self) -> None:
        self._conn.close()


class MavlinkLink:
    """One MAVLink 2 connection of the device.

    Parameters
    ----------
    url : str
        Connection string (see the module docstring).
    system_id, component_id : int
        The ids every message is sent with.
    signing_key : bytes or None
        32-byte MAVLink 2 signing key: sign everything, accept only good signatures.
    signing_state : Path or None
        The file the signing timestamps persist in (:mod:`.signing`; None: memory only).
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
        signing_state: Path | None = None,
        unix_time: Callable[[], float] = time.time,
    ) -> None:
        self.url, self.unix_time = url, unix_time
        self.state = SigningState(signing_state) if signing_key is not None else None
        self.conn = _open(url, system_id, component_id)
        self.udp = isinstance(self.conn, _Udp)
        self._writer = _Writer()
        state = self.state or SigningState(None)
        self.mav = SignedMAVLink(
            self._writer, srcSystem=system_id, srcComponent=component_id, state=state
        )
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = max(signing_timestamp(unix_time()), state.own)
            try:
                state.reserve_own(self.mav.signing.timestamp)  # writable? say so now
            except OSError as exc:
                self.conn.close()
                raise InputError(
                    f"mavlink.signing_state_file {signing_state}: cannot write it: "
                    f"{exc.strerror or exc}"
                ) from None
        self.peers: dict[tuple[str, int], float] = {}
        """udpin: the accepted peers and when each was last heard (``time.monotonic``)."""
        self.parser_errors = 0
        """Datagrams on which pymavlink's parser itself raised (counted, then dropped)."""

    def send(self, message: Any) -> None:
        """Pack (and sign) ``message`` and write it to the peers. UDP drops a send that fails
        (a peer that went away: the next status goes out again); a serial or TCP link that
        fails raises BusError."""
        signing = self.mav.signing
        if self.state is not None:
            signing.timestamp = max(signing.timestamp, signing_timestamp(self.unix_time()))
            self.state.reserve_own(signing.timestamp + 1)
        self.mav.send(message)
        buf = b"".join(self._writer.out)
        self._writer.out.clear()
        try:
            if not self.udp:
                self.conn.write(buf)
                return
            for peer in self._destinations():
                with contextlib.suppress(OSError):  # a peer gone: the next status retries
                    self.conn.sendto(buf, peer)
        except OSError as exc:
            raise BusError(f"MAVLink link {self.url}: {exc.strerror or exc}") from None

    def _destinations(self) -> list[tuple[str, int]]:
        if self.conn.target is not None:
            return [self.conn.target]
        now = time.monotonic()
        for peer in [p for p, t in self.peers.items() if now - t > PEER_TIMEOUT_S]:
            del self.peers[peer]
        return list(self.peers)

    def accept(self, peer: Peer) -> None:
        """``peer`` sent a message the device accepted: it gets telemetry from now on."""
        if peer is None or not self.udp:
            return
        self.peers[peer] = time.monotonic()
        while len(self.peers) > MAX_PEERS:
            del self.peers[min(self.peers, key=self.peers.__getitem__)]

    def receive(self, timeout_s: float) -> list[Any]:
        """Every message that arrives within ``timeout_s`` s (0: what is already there),
        BAD_DATA included."""
        return [m for m, _ in self.receive_from(timeout_s)]

    def receive_from(self, timeout_s: float) -> list[tuple[Any, Peer]]:
        """As :meth:`receive`, each message with the UDP address it came from (None on a
        stream link)."""
        out: list[tuple[Any, Peer]] = []
        if not self.udp:
            if not self.conn.select(max(0.0, timeout_s)):
                return out
            for _ in range(_MAX_READS):
                data = self.conn.recv(4096)
                if not data:
                    break
                out += [(m, None) for m in self._parse(bytes(data), whole=False)]
                if not self.conn.select(0.0):
                    break
            return out
        if not select.select([self.conn], [], [], max(0.0, timeout_s))[0]:
            return out
        for _ in range(_MAX_READS):
            got = self.conn.recv()
            if got is None:
                break
            data, peer = got
            out += [(m, peer) for m in self._parse(data, whole=True)]
        return out

    def _parse(self, data: bytes, *, whole: bool) -> list[Any]:
        if whole:  # a datagram holds whole frames: forget any partial one
            self._reset()
        try:
            return self.mav.parse_buffer(data) or []
        except Exception:  # pymavlink's parser must not stop the device; count and drop
            self.parser_errors += 1
            self._reset()
            return []

    def _reset(self) -> None:
        self.mav.buf, self.mav.buf_index = bytearray(), 0
        self.mav.expected_length = mav.HEADER_LEN_V1 + 2

    def close(self) -> None:
        """Release the socket or serial port (and persist the signing timestamps)."""
        try:
            if self.state is not None:
                self.state.save()
        finally:
            self.conn.close()


def _open(url: str, system_id: int, component_id: int) -> Any:
    if not url.startswith(_SCHEMES) and ":" in url.split(",")[0]:
        raise InputError(
            f"--url {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "tcpin:HOST:PORT or a serial device DEV,BAUD"
        )
    try:
        if url.startswith(("udpin:", "udpout:", "udp:")):
            return _Udp(url, system_id, component_id)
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
    until the device's next due message (and ``max_wait_s`` s).

    While serving, the interpreter's thread switch interval is at most :data:`SWITCH_S`
    (process-wide, restored after): a thread that wants the GIL while another runs Python
    waits up to the interval, 5 ms by default; with 0.5 ms the tail of a setpoint's latency is
    shorter and the control cycle keeps time as well (docs/mavlink.md, Latency)."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(min(previous, SWITCH_S))
    try:
        _serve(device, link, clock, should_stop, max_wait_s)
    finally:
        sys.setswitchinterval(previous)


def _serve(
    device: GimbalDevice,
    link: MavlinkLink,
    clock: Clock,
    should_stop: Callable[[], bool],
    max_wait_s: float,
) -> None:
    while not should_stop():
        wait = min(max_wait_s, device.next_due() - clock.now())
        for message, peer in link.receive_from(wait):
            if device.accepts(message):  # before handling: a reply goes to it
                link.accept(peer)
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
        signing_state=settings.signing_state_file,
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
