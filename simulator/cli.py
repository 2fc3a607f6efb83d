"""The command line of ``python -m simulator --config FILE (--pty | --tcp PORT)``: serve a
simulated bus to another process.

The first line of stdout is the device path alone (``--pty``) or ``socket://127.0.0.1:PORT``
(``--tcp``); then a banner on stderr names the servos served (ID, model), the baud rate and
protocol, the config, and "Ctrl-C to stop". The server runs on the wall clock until SIGINT or
SIGTERM and exits 0 (``signal_status=True``, as ``gimbalctl sim`` asks: 128 + the signal's
number, 130 or 143, the shell's convention). A bad config fails at start with exit status 2
and a message naming the file and key. With ``--events``, later
stdout lines report Bus Watchdog and motion events (``watchdog armed id=N t=T``, ``watchdog
tripped id=N t=T last_heard=T0 position=P``, ``moving``/``stopped id=N t=T position=P``; times in
``time.monotonic()`` seconds), for dead-man tests.

Owns: the argument parser and :func:`run` (called through :func:`simulator.main`). Imports the
bus, the clock and the server; nothing imports this module but :func:`simulator.main`.
"""

from __future__ import annotations

import argparse
import os
import sys

from simulator.bus import SimulatedBus
from simulator.checksum import crc16
from simulator.clock import WallClock
from simulator.errors import SimulatorConfigError
from simulator.server import Server, open_pty, tcp_listener

__all__ = ["run"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m simulator",
        description="Serve a simulated Dynamixel bus over a pseudo-terminal or TCP (127.0.0.1).")
    p.add_argument("--config", required=True, metavar="FILE",
                   help="gimbal description (TOML): [bus], [[joint]], optional [simulator]")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true",
                       help="serve on a new pseudo-terminal; prints its device path")
    where.add_argument("--tcp", type=int, metavar="PORT",
                       help="serve on 127.0.0.1:PORT (0: a free port); prints socket://…")
    p.add_argument("--events", action="store_true",
                   help="after the first line, print Bus Watchdog (armed, tripped) and "
                   "motion (moving, stopped) events with their times on stdout")
    p.add_argument("--factory", action="store_true",
                   help="factory-fresh servos (ID 1, 57,600 bps, torque off, EEPROM defaults), "
                   "plugged in one at a time as the host looks for a new one (as [simulator] "
                   "factory = true)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--wire-timing", dest="wire_timing", action="store_true", default=None,
                        help="delay replies by wire time + Return Delay Time (default)")
    timing.add_argument("--no-wire-timing", dest="wire_timing", action="store_false",
                        help="answer as fast as possible")
    return p


def _banner(bus: SimulatedBus, config: str, where: str) -> None:
    if bus.unplugged:
        boxed = len(bus.unplugged) + len(bus.servos)
        print(f"simulator: {boxed} factory-fresh servos (ID 1, 57600 bps, torque off), one "
              "plugged in; the next goes in when the host looks for a new one (a broadcast "
              f"Ping) and none is left at ID 1, 57600 bps; Protocol {bus.protocol:.1f}, on "
              f"{where}", file=sys.stderr)
    else:
        servos = ", ".join(f"ID {s.id} {s.model.name}" for s in bus.servos)
        print(f"simulator: serving {len(bus.servos)} servos ({servos}) at {bus.baudrate} bps, "
              f"Protocol {bus.protocol:.1f}, on {where}", file=sys.stderr)
    print(f"simulator: config {config}; Ctrl-C to stop", file=sys.stderr, flush=True)


def run(argv: list[str] | None = None, *, signal_status: bool = False) -> int:
    """Serve the bus that ``argv`` (default: ``sys.argv[1:]``) describes until SIGINT or SIGTERM;
    returns the exit status (0 when stopped, or with ``signal_status`` 128 + the number of the
    signal that stopped it; 2 for a bad config or port; a usage error raises ``SystemExit(2)``
    from argparse)."""

    def status(server: Server) -> int:
        stopped_by = server.stop_signal
        return 128 + stopped_by if signal_status and stopped_by is not None else 0

    args = _parser().parse_args(argv)
    try:
        bus = SimulatedBus.from_toml(args.config, clock=WallClock())
    except SimulatorConfigError as exc:
        print(f"simulator: {exc}", file=sys.stderr)
        return 2
    if args.wire_timing is not None:
        bus.wire_timing = args.wire_timing
    if args.factory and not bus.unplugged:
        if bus.protocol != 2.0:
            print("simulator: --factory needs Protocol 2.0 ([bus].protocol)", file=sys.stderr)
            return 2
        bus.factory_fresh()
    if args.tcp is not None and not 0 <= args.tcp <= 65535:
        print(f"simulator: --tcp {args.tcp}: not a TCP port number", file=sys.stderr)
        return 2
    crc16(bytes(8))  # build the CRC table now, not inside the first reply's deadline
    server = Server(bus, events=sys.stdout if args.events else None)
    server.install_signal_handlers()
    if args.pty:
        master, slave, path = open_pty()
        print(path, flush=True)
        _banner(bus, args.config, path)
        try:
            server.serve_pty(master, slave)
        finally:
            os.close(master)
            os.close(slave)
        return status(server)
    try:
        listener = tcp_listener(args.tcp)
    except OSError as exc:
        print(f"simulator: --tcp {args.tcp}: {exc.strerror}", file=sys.stderr)
        return 2
    with listener:
        url = f"socket://127.0.0.1:{listener.getsockname()[1]}"
        print(url, flush=True)
        _banner(bus, args.config, url)
        server.serve_tcp(listener)
    return status(server)

