"""Where the library's log records go while a CLI command runs: one line each, on stderr.

Without ``-v`` a person sees what the command says about itself (its ``error:`` line, its
``note:`` and ``warning:`` lines) and the library's warnings as ``warning: ...``, one line, no
traceback. Once the library logs an error or a record that carries a traceback (a fault is
being handled: the servos are stopped, the watchdog disarmed, the port closed), the records
that follow are the fault's details: the command's one ``error:`` line says what happened, and
``-v`` shows them all. The torque note of a move is printed by the command itself
(``note: torque was off ...``), so the library's record of it is not repeated. With ``-v``
every record at INFO and above (``-vv``: DEBUG) is printed with its logger's name and, where
it has one, its traceback.

Owns :func:`cli_logging`; imports only the standard library. The handler is attached to the
``gimbalctl`` logger for the command and removed afterwards; records still propagate (tests'
``caplog`` sees them), and Python's last-resort handler (which prints tracebacks of warnings
logged with ``exc_info``) is never reached.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["cli_logging"]

_SAID_BY_THE_COMMAND = ("torque was off on servo ID",)  # printed as a note by the CLI


class _OneLine(logging.Handler):
    """One ``warning: message`` line per library warning; details only with ``-v``."""

    def __init__(self, verbose: int) -> None:
        super().__init__(logging.DEBUG if verbose > 1 else logging.INFO if verbose else 0)
        self.verbose = verbose
        self.faulted = False  # a fault is being handled: what follows are its details

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
            if self.verbose:
                line = f"{record.name}: {record.levelname.lower()}: {text}"
                if record.exc_info:
                    line += "\n" + logging.Formatter().formatException(record.exc_info)
                print(line, file=sys.stderr, flush=True)
                return
            if record.levelno >= logging.ERROR or record.exc_info:
                self.faulted = True
            if self.faulted or record.levelno < logging.WARNING:
                return
            if text.startswith(_SAID_BY_THE_COMMAND):
                return
            print(f"warning: {text}", file=sys.stderr, flush=True)
        except Exception:  # a log line must never break a command (or its stop path)
            return


@contextmanager
def cli_logging(verbose: int) -> Iterator[None]:
    """Route the ``gimbalctl`` loggers' records to stderr as one line each for the block."""
    logger = logging.getLogger("gimbalctl")
    handler = _OneLine(verbose)
    previous = logger.level
    logger.addHandler(handler)
    if verbose:
        logger.setLevel(handler.level)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous)
