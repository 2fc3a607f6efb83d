"""The ``gimbalctl`` entry point: parse, run one command, map the outcome to an exit code.

Exit codes: 0 ok, 2 usage or config error, 3 refused plan (limits), 4 bus or servo fault,
130 interrupted by Ctrl-C, 143 terminated by SIGTERM (in both cases the servos were braked
and stopped first, and the message says where the gimbal stopped).

Owns :func:`main`, the exit codes, the SIGTERM-as-Ctrl-C handler, the printing of errors and
warnings (``warning: ...`` on stderr, and in the JSON document's ``warnings``), and the JSON
document of a failure (``ok`` false, ``error``, ``kind``; also when the command line does not
parse, whenever ``--json`` is among the arguments). Ctrl-C is handled from the first line of
:func:`main`, before the parser and the heavy modules (numpy, the SDK, the simulator, rich,
matplotlib, which come in with :mod:`gimbalctl.cli.commands` once the arguments are good), so
an early Ctrl-C is exit 130 with one line, never a traceback. Imports :mod:`gimbalctl.errors`
and, inside :func:`main`, the parser and the commands; nothing imports this module but
``gimbalctl.cli``.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from gimbalctl.cli.logs import cli_logging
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
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a writer whose reader left
SCHEMA_VERSION = 1  # of the JSON documents (the same as gimbalctl.cli.output.SCHEMA_VERSION)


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


@contextmanager
def _warnings_to(log: list[str]) -> Iterator[None]:
    """Every warning raised in the block: one ``warning: text`` line on stderr (no source
    line), and its text appended to ``log`` (for the JSON document)."""

    def show(message: Any, category: Any, *args: Any, **kwargs: Any) -> None:
        log.append(str(message))
        print(f"warning: {message}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        # for developers, not users: a socket the interpreter closes after a fault, numpy's
        # floating-point notes (every number is range-checked before it reaches numpy)
        warnings.simplefilter("ignore", ResourceWarning)
        warnings.filterwarnings("ignore", category=RuntimeWarning, module="numpy")
        warnings.showwarning = show
        yield


def exit_code(exc: GimbalError) -> int:
    """The exit code of a command that raised ``exc``: 2 for bad input (usage, config,
    values), 3 for a refused plan, 4 for everything else (bus and servo faults)."""
    if isinstance(exc, UsageError | ConfigError | InputError):
        return EXIT_USAGE
    if isinstance(exc, PlanError):
        return EXIT_REFUSED
    return EXIT_FAULT


def _failure(command: str | None, error: str, kind: str, log: list[str], **extra: Any) -> str:
    doc = {
        "ok": False,
        "schema_version": SCHEMA_VERSION,
        "command": command,
        "warnings": log,
        "error": error,
        "kind": kind,
        **extra,
    }
    return json.dumps(doc, indent=2)


def _interrupted(exc: KeyboardInterrupt, moving: bool) -> tuple[str, dict[str, Any]]:
    """The message of an interrupt, and the JSON fields that say where the gimbal stopped.

    ``moving``: a command had the servos (``stopped_at`` set); a live command also says
    (``was_moving``) whether they were moving or holding still when the interrupt came."""
    word = "terminated" if isinstance(exc, Terminated) else "interrupted"
    if not moving:
        return f"{word} before any move started; nothing moved", {"status": None}
    status = getattr(exc, "stopped_at", None)
    still = getattr(exc, "was_moving", True) is False
    what = "the gimbal was holding still and holds" if still else "the move was braked and stopped"
    if status is None:
        return f"{word}: {what} (its pose could not be read)", {"status": None}
    where = ", ".join(f"{n} {a:.2f}°" for n, a in status["joints_deg"].items())
    return f"{word}: {what} at {where}", {"status": status}


def _command_of(words: Sequence[str]) -> str | None:
    """The subcommand among ``words`` (for a usage error's JSON), or None."""
    import argparse

    from gimbalctl.cli.parser import build_parser

    names: set[str] = set()
    for action in build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            names.update(action.choices)
    return next((w for w in words if w in names), None)


def _version(log: list[str]) -> str:
    from gimbalctl import __version__

    doc = {"ok": True, "schema_version": SCHEMA_VERSION, "command": None, "warnings": log}
    return json.dumps({**doc, "version": __version__}, indent=2)


def _details(args: Any, exc: BaseException) -> None:
    """With ``-v``: the notes the library added to ``exc`` (where a fault happened, the
    servos it could not hold), one line each on stderr."""
    if getattr(args, "verbose", None):
        for line in getattr(exc, "__notes__", ()):
            print(f"  {line}", file=sys.stderr)


def main(argv: Sequence[str] | None = None, *, clock: Clock | None = None) -> int:
    """Run the CLI; returns the exit code (see the module docstring).

    Parameters
    ----------
    argv : sequence of str or None
        The arguments (default ``sys.argv[1:]``).
    clock : Clock or None
        Inject a clock (tests: the simulator's virtual clock); default the wall clock.
    """
    words = list(sys.argv[1:] if argv is None else argv)
    wants_json = "--json" in words[: words.index("--")] if "--" in words else "--json" in words
    log: list[str] = []
    command: str | None = None
    try:
        from gimbalctl.cli.parser import build_parser, normalise_argv

        if wants_json and "--version" in words:
            print(_version(log))
            return EXIT_OK
        try:
            args = build_parser().parse_args(normalise_argv(words))
        except UsageError as exc:
            if wants_json:
                print(_failure(_command_of(words), str(exc), type(exc).__name__, log))
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except SystemExit as exc:  # --help, --version
            return int(exc.code or 0)
        command = args.command
        args.clock, args.warning_log = clock, log
        args.json = bool(getattr(args, "json", False))
        with _warnings_to(log), cli_logging(getattr(args, "verbose", None) or 0):
            from gimbalctl.cli.commands import COMMANDS  # numpy and the rest from here on

            try:
                with _sigterm_as_interrupt():
                    result = COMMANDS[command](args)
            except GimbalError as exc:
                if args.json:
                    details = getattr(exc, "details", None)
                    extra = {"details": details} if details else {}
                    print(_failure(command, str(exc), type(exc).__name__, log, **extra))
                print(f"error: {exc}", file=sys.stderr)
                _details(args, exc)
                return exit_code(exc)
        return int(result or 0)
    except KeyboardInterrupt as exc:
        moving = hasattr(exc, "stopped_at")
        text, fields = _interrupted(exc, moving)
        if wants_json:
            print(_failure(command, text, type(exc).__name__, log, interrupted=True, **fields))
        print(text, file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    except BrokenPipeError:  # `gimbalctl status | head -1`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush cannot fail
        return EXIT_BROKEN_PIPE
