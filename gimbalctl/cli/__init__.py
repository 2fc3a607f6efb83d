"""The ``gimbalctl`` command line (the console script ``gimbalctl = "gimbalctl.cli:main"``).

Imports run one way: :mod:`~gimbalctl.cli.dispatch` (entry point, exit codes, signals) ->
:mod:`~gimbalctl.cli.commands` (one handler per subcommand) -> :mod:`~gimbalctl.cli.output`
(JSON documents and text), :mod:`~gimbalctl.cli.simstate` (the built-in simulator's memory),
:mod:`~gimbalctl.cli.targets` (flags -> waypoint) and :mod:`~gimbalctl.cli.plotting` (CSV and
plots of a plan) -> :mod:`~gimbalctl.cli.parser` (the argparse tree, each flag by its own
name) -> :mod:`~gimbalctl.cli.completion` (shell completion from that tree). The CLI calls only
the public API (``gimbalctl``, its errors, clock and file formats); this package exports only
:func:`main` and must stay cheap to import: it imports nothing itself, and :func:`main` loads
the dispatcher under its own Ctrl-C guard, so a Ctrl-C from here on is exit 130, not a
traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gimbalctl.clock import Clock

__all__ = ["main"]


def main(argv: Sequence[str] | None = None, *, clock: Clock | None = None) -> int:
    """Run ``gimbalctl`` (see :func:`gimbalctl.cli.dispatch.main`); returns the exit code."""
    try:
        from gimbalctl.cli.dispatch import main as dispatch

        return dispatch(argv, clock=clock)
    except KeyboardInterrupt:  # before the dispatcher's own handling began
        text = "interrupted before any move started; nothing moved"
        if "--json" in (sys.argv[1:] if argv is None else argv):
            import json

            doc: dict[str, object] = {"ok": False, "schema_version": 1, "command": None}
            doc |= {"warnings": [], "error": text, "kind": "KeyboardInterrupt"}
            print(json.dumps({**doc, "interrupted": True, "status": None}, indent=2))
        print(text, file=sys.stderr)
        return 130
