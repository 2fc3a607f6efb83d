"""``--record FILE.mcap``: one reusable option and one context helper for every command that
moves the gimbal (``move``, ``run``, ``demo`` here; ``track``, ``jog``, ``mavlink`` add it the
same way)::

    add_record_option(sub_parser)                 # in the parser
    with recording(args, gimbal):                 # in the handler, around the motion
        gimbal.run(traj)

Owns :func:`add_record_option` and :func:`recording`. Imports only the standard library and
the errors at the top (the parser imports this module, and ``gimbalctl --help`` must stay
cheap); the recording itself is ``Gimbal.record``, the public API.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from gimbalctl.errors import UsageError

if TYPE_CHECKING:
    from gimbalctl import Gimbal

__all__ = ["add_record_option", "recording"]


def add_record_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--record FILE.mcap`` and ``--live-view PORT`` to a subcommand's parser (stored as
    ``args.record`` and ``args.live_view``)."""
    parser.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record every control cycle, health read and event to an MCAP file "
        "(opens in Foxglove; summarise with 'gimbalctl report')",
    )
    parser.add_argument(
        "--live-view",
        type=int,
        metavar="PORT",
        help="with --record: also serve it live to Foxglove at ws://127.0.0.1:PORT",
    )


@contextmanager
def recording(args: argparse.Namespace, gimbal: Gimbal) -> Iterator[None]:
    """Record ``gimbal`` into ``args.record`` while the block runs (nothing when the option is
    absent or empty); the file is finished also when the block raises (a fault, Ctrl-C). Says
    on stderr what was written."""
    path, port = getattr(args, "record", None), getattr(args, "live_view", None)
    if port is not None and not path:
        raise UsageError("--live-view needs --record FILE.mcap")
    if port is not None and not 0 <= port <= 65535:
        raise UsageError(f"--live-view {port}: expected a TCP port, 0 to 65535")
    if not path:
        yield
        return
    with gimbal.record(path, live_view_port=port) as recorder:
        if recorder.live_view_port is not None:
            print(
                f"live view: ws://127.0.0.1:{recorder.live_view_port} "
                "(Foxglove: Open connection, Foxglove WebSocket)",
                file=sys.stderr,
                flush=True,
            )
        yield
    dropped = f", {recorder.dropped} dropped" if recorder.dropped else ""
    print(
        f"recorded {recorder.cycles} cycles, {recorder.healths} health reads, "
        f"{recorder.events} events to {path}{dropped}",
        file=sys.stderr,
    )
