"""The optional live view: the recording's channels served to Foxglove over its WebSocket
protocol (foxglove-sdk's server) on 127.0.0.1 only, for as long as the recording runs."""

import base64
import contextlib
import json
import os
import socket
import time
from pathlib import Path

import numpy as np
import pytest

import gimbalctl


def listening(port):
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and int(fields[1].rsplit(":", 1)[1], 16) == port:
                    found.append(fields[1].rsplit(":", 1)[0])
    return found


def handshake(port):
    """Open a WebSocket to the server (bounded timeouts); (response head, first frames)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
        ).encode()
    )
    data = b""
    while data.count(b'"op":"advertise"') == 0 or not data.rstrip().endswith(b"}]}"):
        chunk = sock.recv(65536)  # raises on timeout: never waits unbounded
        if not chunk:
            break
        data += chunk
    sock.close()
    head, _, frames = data.partition(b"\r\n\r\n")
    return head.decode(), frames


def frames_json(frames):
    """The JSON text frames of a server's first bytes (unmasked server frames)."""
    out, i = [], 0
    while i + 2 <= len(frames):
        length = frames[i + 1] & 0x7F
        i += 2
        if length == 126:
            length, i = int.from_bytes(frames[i : i + 2], "big"), i + 2
        elif length == 127:
            length, i = int.from_bytes(frames[i : i + 8], "big"), i + 8
        out.append(json.loads(frames[i : i + length]))
        i += length
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_the_live_view_serves_the_channels_on_loopback_only_while_recording(sim, tmp_path):
    path = tmp_path / "live-view.mcap"
    with sim.record(path, live_view_port=0) as recorder:
        port = recorder.live_view_port
        assert port and listening(port) == ["0100007F"]  # 127.0.0.1 only, nothing on tcp6
        sim.move_to(np.radians([10.0, 0.0, 0.0]))  # the channels exist once written to
        head, frames = handshake(port)
        assert head.startswith("HTTP/1.1 101") and "foxglove.sdk.v1" in head
        messages = frames_json(frames)
        assert messages[0]["op"] == "serverInfo" and messages[0]["name"] == "gimbalctl"
        advertised = {
            c["topic"]: c for m in messages if m["op"] == "advertise" for c in m["channels"]
        }
        assert advertised["/tf"]["schemaName"] == "foxglove.FrameTransform"
        assert {"/gimbal/cycle", "/gimbal/events", "/log"} <= set(advertised)
    deadline = time.monotonic() + 5.0  # the server's thread closes its socket asynchronously
    while listening(port) and time.monotonic() < deadline:
        time.sleep(0.01)  # a condition wait on a real socket, bounded (as test_security)
    assert listening(port) == []  # stopped with the recording
    assert len(gimbalctl.read_recording(path).t) == sim.last_report.steps


def test_live_view_needs_record_and_a_port(capsys):
    import simulator
    from gimbalctl.cli import main

    code = main(["move", "--ypr", "5,0,0", "--live-view", "0"], clock=simulator.VirtualClock())
    assert code == 2 and "--live-view needs --record FILE.mcap" in capsys.readouterr().err
    argv = ["move", "--ypr", "5,0,0", "--record", "/tmp/x.mcap", "--live-view", "70000"]
    code = main(argv, clock=simulator.VirtualClock())
    assert code == 2 and "--live-view 70000: expected a TCP port" in capsys.readouterr().err
