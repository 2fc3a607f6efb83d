"""The ``gimbalctl`` entry point: parse, run one command, map the outcome to an exit code.

Exit codes: 0 ok, 2 usage or config error, 3 refused plan (limits), 4 bus or servo fault,
130 interrupted by Ctrl-C, 143 terminated by SIGTERM (in both cases the servos were braked
and stopped first).

Owns :func:`main`, the exit codes, the SIGTERM-as-Ctrl-C handler and the printing of errors.
Heavy modules (numpy, the SDK, the simulator, rich, matplotlib) come in with
:mod:`gimbalctl.cli.commands`, imported only once the arguments are good, so ``gimbalctl
--help`` costs little more than starting Python. Imports :mod:`gimbalctl.errors`,
:mod:`gimbalctl.clock` (a type), the parser and the commands; nothing imports this module but
``gimbalctl.cli``.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

from gimbalctl.cli.parser import build_parser, normalise_argv
from gimbalctl.errors import (
    ConfigError,
    GimbalError,
    InputError,
    PlanError,
    Terminated,
    UsageError,
)

if TYPE_CHECKING:
    from gimbalctl.clock import Clock

__all__ = [
    "EXIT_FAULT",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_REFUSED",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "exit_code",
    "main",
]

EXIT_OK, EXIT_USAGE, EXIT_REFUSED, EXIT_FAULT = 0, 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + SIGINT, 128 + SIGTERM


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While a command runs in the main thread, SIGTERM raises :class:`Terminated` (a
    KeyboardInterrupt), so the move brakes and the port is released as on Ctrl-C."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def exit_code(exc: GimbalError) -> int:
    """The exit code of a command that raised ``exc``: 2 for bad input (usage, config,
    values), 3 for a refused plan, 4 for everything else (bus and servo faults)."""
    if isinstance(exc, UsageError | ConfigError | InputError):
        return EXIT_USAGE
    if isinstance(exc, PlanError):
        return EXIT_REFUSED
    return EXIT_FAULT


def main(argv: Sequence[str] | None = None, *, clock: Clock | None = None) -> int:
    """Run the CLI; returns the exit code (see the module docstring).

    Parameters
    ----------
    argv : sequence of str or None
        The arguments (default ``sys.argv[1:]``).
    clock : Clock or None
        Inject a clock (tests: the simulator's virtual clock); default the wall clock.
    """
    try:
        args = build_parser().parse_args(normalise_argv(sys.argv[1:] if argv is None else argv))
        args.clock = clock
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    from gimbalctl.cli.commands import COMMANDS  # numpy and the rest once the arguments are good

    try:
        with _sigterm_as_interrupt():
            result = COMMANDS[args.command](args)
    except Terminated:
        print("terminated (a move in progress was braked and stopped)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("interrupted (a move in progress was braked and stopped)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except GimbalError as exc:
        if args.json:
            print(json.dumps({"ok": False, "error": str(exc), "kind": type(exc).__name__}))
        print(f"error: {exc}", file=sys.stderr)
        return exit_code(exc)
    return int(result or 0)
