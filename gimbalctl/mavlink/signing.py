"""MAVLink 2 signing done in the right order, with timestamps that survive a restart.

pymavlink's own check stores a stream's timestamp *before* it compares the signature, so one
frame with a junk signature and timestamp 2⁴⁸-1 locks that stream (link id, system,
component) out for good. :class:`SignedMAVLink` checks the signature first (constant-time
compare), then the timestamp rules of the MAVLink signing spec (a known stream's timestamp
must grow; a new stream's may be at most one minute behind ours), and only then records
anything.

Replay across a restart: every accepted timestamp is kept below a *reservation* persisted
before the frame is accepted (:class:`SigningState`): a stream's reservation is its
timestamp plus :data:`RESERVE` (1 s), rewritten when a timestamp comes within half of it, so
the file is written about twice a second per active stream, never per frame. After a
restart every frame at or below a stream's reservation is refused (a replay, or that
stream's own frames for at most 1 s of its clock), and the device's own timestamp starts
above its last reservation, so nothing it sent can be replayed to it or by it. The file is
JSON, written to a temporary file in the same folder, flushed, fsynced and renamed over the
old one (atomic: a crash leaves the old or the new file, never half of one).

Owns :class:`SignedMAVLink`, :class:`SigningState`, :data:`RESERVE`,
:func:`signing_timestamp`. Imports pymavlink's common dialect and the error tree.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import struct
import tempfile
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mav

from gimbalctl.errors import ConfigError

__all__ = ["RESERVE", "SignedMAVLink", "SigningState", "signing_timestamp"]

RESERVE = 100_000  # 1 s in signing units (10 µs)
NEW_STREAM_BEHIND = 6_000_000  # a new stream may be 1 minute behind our timestamp
_SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00:00 UTC, MAVLink's signing time origin, s

Stream = tuple[int, int, int]  # (link id, system, component)


def signing_timestamp(unix_s: float) -> int:
    """MAVLink 2 signing time (units of 10 µs since 2015-01-01) of a Unix time, s."""
    return max(0, int((unix_s - _SIGNING_EPOCH) * 100_000))


class SigningState:
    """The persisted signing timestamps: each stream's reservation and the device's own.

    ``path`` None keeps them in memory only (a restart then forgets them)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.streams: dict[Stream, int] = {}
        self.own = 0
        self.writes = 0
        if path is not None and path.exists():
            self._load(path)

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            self.own = int(data["own"])
            for key, value in data["streams"].items():
                link, system, component = (int(v) for v in key.split("/"))
                self.streams[(link, system, component)] = int(value)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ConfigError(
                f"mavlink.signing_state_file {path}: unreadable ({exc}); it guards against "
                "replayed frames: restore it, or delete it to start afresh"
            ) from None

    def reservation(self, stream: Stream) -> int | None:
        """The persisted reservation of ``stream`` (signing units), or None."""
        return self.streams.get(stream)

    def reserve(self, stream: Stream, timestamp: int) -> None:
        """Make sure ``timestamp`` of ``stream`` is below its persisted reservation."""
        if timestamp > self.streams.get(stream, -1) - RESERVE // 2:
            self.streams[stream] = timestamp + RESERVE
            self.save()

    def reserve_own(self, timestamp: int) -> None:
        """Make sure the device's own ``timestamp`` is below its persisted reservation."""
        if timestamp > self.own - RESERVE // 2:
            self.own = timestamp + RESERVE
            self.save()

    def save(self) -> None:
        """Write the file atomically (temporary file, fsync, rename)."""
        if self.path is None:
            return
        data = {
            "version": 1,
            "own": self.own,
            "streams": {f"{a}/{b}/{c}": v for (a, b, c), v in sorted(self.streams.items())},
        }
        folder = self.path.parent
        fd, tmp = tempfile.mkstemp(prefix=self.path.name + ".", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(data, fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self.writes += 1


class SignedMAVLink(mav.MAVLink):
    """pymavlink's MAVLink 2 codec with the signature checked before any state changes and
    the timestamps kept in a :class:`SigningState`."""

    def __init__(self, *args: Any, state: SigningState, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.state = state
        self.accepted: dict[Stream, int] = {}

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        """True when the frame ``msgbuf`` is signed with our key and its timestamp is new."""
        key = self.signing.secret_key
        if key is None or len(msgbuf) < 13:
            return False
        digest = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        timestamp = tlow + (thigh << 32)
        stream = (int(msgbuf[-13]), int(srcSystem), int(srcComponent))
        last = self.accepted.get(stream)
        floor = self.state.reservation(stream)
        if last is not None and timestamp <= last:
            return False
        if floor is not None and timestamp <= floor and last is None:
            return False  # at or below what a previous run may have accepted
        if last is None and timestamp + NEW_STREAM_BEHIND < self.signing.timestamp:
            return False
        self.state.reserve(stream, timestamp)
        self.accepted[stream] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True

    # pymavlink before 2.4.42 calls the name-mangled private method
    _MAVLink__check_signature = check_signature
