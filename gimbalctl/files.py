"""Opening a file a user names (a config, a waypoint file, a recording): regular files only.

A FIFO, a terminal or a device given as a file would block the command forever or feed it an
endless stream, so :func:`open_regular` opens without blocking (``O_NONBLOCK``), checks with
``fstat`` on the open descriptor (no race with a rename) that it is a regular file, and only
then hands back an ordinary blocking binary file. :func:`read_regular` reads at most a given
number of bytes of one. Every refusal is a :class:`~gimbalctl.errors.ConfigError` naming the
file (or ``error`` builds another exception from the message: the recording reader raises its
own kind).

Owns :func:`open_regular` and :func:`read_regular`; imports only the standard library and the
error tree (the TOML reader and the recording reader build on it).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from gimbalctl.errors import ConfigError, GimbalError

__all__ = ["open_regular", "read_regular"]

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a directory"),
)


def _config_error(message: str, path: str) -> GimbalError:
    return ConfigError(message, path=path)


def open_regular(
    path: str | Path, *, error: Callable[[str, str], GimbalError] = _config_error
) -> BinaryIO:
    """``path`` opened for reading in binary, refused unless it is a regular file.

    Parameters
    ----------
    path : str or Path
        The file.
    error : callable
        ``error(message, path)`` builds the exception to raise (default a ConfigError).
    """
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}", name) from None
    except ValueError:  # "embedded null byte": no file can have this name
        raise error("cannot read the file: its name contains a NUL byte", name) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((text for test, text in _KINDS if test(mode)), "not a regular file")
            raise error(f"cannot read the file: it is {kind}, not a regular file", name)
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(
    path: str | Path,
    limit: int,
    *,
    what: str = "a file",
    error: Callable[[str, str], GimbalError] = _config_error,
) -> bytes:
    """The bytes of the regular file ``path``, refused (``error``) when larger than ``limit``
    bytes; ``what`` names the kind of file in that message."""
    with open_regular(path, error=error) as fh:
        try:
            raw = fh.read(limit + 1)
        except OSError as exc:
            raise error(f"cannot read the file: {exc.strerror or exc}", str(path)) from None
    if len(raw) > limit:
        size = f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit} bytes"
        raise error(f"larger than {size}, too large for {what}", str(path))
    return raw
