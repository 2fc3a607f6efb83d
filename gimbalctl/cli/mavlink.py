"""``gimbalctl mavlink``: run the gimbal as a MAVLink gimbal device until Ctrl-C/SIGTERM.

Owns :func:`add_parser` (the subcommand and its ``--url``) and :func:`cmd_mavlink`. The
``[mavlink]`` section is validated before the gimbal is opened, and the link before anything
moves; on Ctrl-C/SIGTERM live control brakes and holds, the link and the port are released and
the dispatcher exits 130/143. Imports only the standard library at module level (the parser
imports this module, and ``gimbalctl --help`` must stay cheap); the handler uses the public
API (``gimbalctl``, :mod:`gimbalctl.formats`).
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from gimbalctl.cli.record import add_record_option, recording

__all__ = ["DEFAULT_URL", "add_parser", "cmd_mavlink"]

DEFAULT_URL = "udpin:127.0.0.1:14560"


def add_parser(sub: Any) -> None:
    """Add the ``mavlink`` subcommand to the subparsers ``sub``."""
    p = sub.add_parser("mavlink", help="run as a MAVLink gimbal device (Gimbal Protocol v2)")
    add_record_option(p)
    p.add_argument(
        "--url",
        default=DEFAULT_URL,
        help="pymavlink connection: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
        f"tcpin:HOST:PORT or a serial DEV,BAUD (default {DEFAULT_URL}, loopback only)",
    )


def cmd_mavlink(args: argparse.Namespace) -> int:
    """Serve until interrupted; prints one line when serving starts and one when it ends."""
    import gimbalctl
    from gimbalctl.cli.session import open_gimbal
    from gimbalctl.formats.config import default_config_path
    from gimbalctl.formats.mavlinkconfig import mavlink_config

    path = default_config_path() if args.config is None else gimbalctl.find_config(args.config)
    config = gimbalctl.load_config(path, port=args.port)
    settings = mavlink_config(config)

    _log_to_stderr(verbose=bool(getattr(args, "verbose", 0)))

    def ready(device: Any) -> None:
        print(
            f"mavlink: gimbal device {settings.system_id}/{settings.component_id} on "
            f"{args.url}, status at {settings.status_rate_hz:g} Hz"
            + (", signing on" if settings.signing_key else "")
            + (", its own gimbal manager" if settings.manager else "")
            + f"; accepting systems {', '.join(map(str, settings.accept_system_ids))}",
            flush=True,
        )

    with open_gimbal(args, torque_on=True, live=True) as gimbal, recording(args, gimbal):
        device = gimbal.serve_mavlink(args.url, settings=settings, ready=ready)
    if device.fault is not None:
        print(f"mavlink: last fault: {device.fault}", file=sys.stderr)
    return 0


def _log_to_stderr(*, verbose: bool) -> None:
    """The MAVLink wing's log lines (a dropped system, a handler error) as plain lines on
    stderr; ``-v`` adds the informational ones."""
    log = logging.getLogger("gimbalctl.mavlink")
    if not any(getattr(h, "_gimbalctl", False) for h in log.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        handler._gimbalctl = True  # type: ignore[attr-defined]
        log.addHandler(handler)
        log.propagate = False
    log.setLevel(logging.INFO if verbose else logging.WARNING)
