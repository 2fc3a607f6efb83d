"""Typed, strict reading of one TOML table: every error names the file, the key and the value.

A :class:`TableReader` wraps one table (a ``dict`` from ``tomllib``) with the file it came from
and the dotted key prefix that leads to it. Each getter checks the type and range of one key and
consumes it; :meth:`TableReader.finish` then refuses any key that was not consumed, so a typo
(``max_sped_deg_s``) is an error, not a silently ignored setting. Nothing is ever clamped.
An unknown key is reported with the nearest known one ("did you mean") and every known key of
its table; a required key that is missing while a near spelling of it is present is reported
as that typo, not only as missing.

Only data is read: TOML cannot execute code, and no getter opens another file.

Owns :func:`read_toml` and :class:`TableReader`; imports only the standard library, the
error tree and :mod:`gimbalctl.formats.files` (every other format builds on it, so it must not
import them).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gimbalctl.errors import ConfigError
from gimbalctl.formats.files import read_regular

__all__ = ["MAX_FILE_BYTES", "TableReader", "read_toml"]

MAX_FILE_BYTES = 16 << 20  # a config or waypoint file larger than this is refused, bytes


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; any failure becomes a :class:`ConfigError` naming the file (a FIFO,
    a device or a directory is refused before a byte is read: :mod:`gimbalctl.formats.files`).

    Parameters
    ----------
    path : str or Path
        The file to read.
    """
    name = str(path)
    raw = read_regular(path, MAX_FILE_BYTES, what="a config or waypoint file")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", path=name) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=name) from None
    except RecursionError:  # tomllib recurses once per level of nested arrays/inline tables
        raise ConfigError("not valid TOML: arrays or tables nested too deeply", path=name) from None


def _describe(value: object) -> str:
    return f"{value!r} ({type(value).__name__})"


class TableReader:
    """Strict accessor for one TOML table.

    Parameters
    ----------
    table : Mapping
        The parsed table.
    path : str
        The file it came from (for messages).
    prefix : str
        The dotted key that leads to this table, e.g. ``"joint[2]"``; empty for the top level.
    """

    def __init__(self, table: object, path: str, prefix: str = "") -> None:
        if not isinstance(table, Mapping):
            raise ConfigError(f"expected a table, got {_describe(table)}", path=path, key=prefix)
        self._table = table
        self._seen: set[str] = set()
        self._known: set[str] = set()  # keys asked about with has(): known, maybe absent
        self.path = path
        self.prefix = prefix

    def key(self, name: str) -> str:
        """The full dotted key of ``name`` in this table."""
        return f"{self.prefix}.{name}" if self.prefix else str(name)  # (non-str keys: API)

    def error(self, name: str, message: str) -> ConfigError:
        """A :class:`ConfigError` for key ``name`` of this table."""
        return ConfigError(message, path=self.path, key=self.key(name))

    def has(self, name: str) -> bool:
        """Whether the table sets ``name`` (which makes ``name`` a known key of the table)."""
        self._known.add(name)
        return name in self._table

    def _take(self, name: str, default: object) -> object:
        self._seen.add(name)
        if name in self._table:
            return self._table[name]
        if default is _REQUIRED:
            strangers = [k for k in self._table if isinstance(k, str) and k not in self._names()]
            typo = difflib.get_close_matches(name, strangers, n=1, cutoff=0.8)
            if typo:
                raise self.error(
                    typo[0], f"unknown key: did you mean {name!r}? ({name!r} is required)"
                )
            raise self.error(name, "missing (required)")
        return default

    def _names(self) -> set[str]:
        return self._seen | self._known

    def number(
        self,
        name: str,
        default: object = None,
        *,
        low: float | None = None,
        high: float | None = None,
        positive: bool = False,
    ) -> float:
        """A finite number; ``positive`` requires > 0; ``low``/``high`` are inclusive bounds."""
        value = self._take(name, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {_describe(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.error(name, f"expected a finite number, got {value!r}")
        if positive and number <= 0:
            raise self.error(name, f"expected a number > 0, got {value!r}")
        if (low is not None and number < low) or (high is not None and number > high):
            raise self.error(name, f"{value!r} is outside the allowed range [{low}, {high}]")
        return number

    def integer(
        self, name: str, default: object = None, *, low: int | None = None, high: int | None = None
    ) -> int:
        """An integer within the inclusive bounds ``low``..``high``."""
        value = self._take(name, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {_describe(value)}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise self.error(name, f"{value!r} is outside the allowed range [{low}, {high}]")
        return value

    def string(self, name: str, default: object = None, *, choices: Sequence[str] = ()) -> str:
        """A non-empty string, one of ``choices`` when given."""
        value = self._take(name, _REQUIRED if default is None else default)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"expected a non-empty string, got {_describe(value)}")
        if choices and value not in choices:
            raise self.error(name, f"{value!r} is not one of {', '.join(map(repr, choices))}")
        return value

    def boolean(self, name: str, default: object = None) -> bool:
        """``true`` or ``false``."""
        value = self._take(name, _REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {_describe(value)}")
        return value

    def numbers(self, name: str, length: int, default: object = None) -> tuple[float, ...]:
        """An array of exactly ``length`` finite numbers."""
        value = self._take(name, _REQUIRED if default is None else default)
        if not isinstance(value, list | tuple) or len(value) != length:
            raise self.error(name, f"expected an array of {length} numbers, got {_describe(value)}")
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(name, f"expected numbers, got {_describe(item)} in {value!r}")
            if not math.isfinite(item):
                raise self.error(name, f"expected finite numbers, got {item!r} in {value!r}")
            out.append(float(item))
        return tuple(out)

    def array(self, name: str) -> list[int | float]:
        """A required array of numbers (no booleans), as written: its length and finiteness are
        checked by the caller (the orientation boundary, :mod:`gimbalctl.rotation.inputs`)."""
        value = self._take(name, _REQUIRED)
        if not isinstance(value, list | tuple):
            raise self.error(name, f"expected an array of numbers, got {_describe(value)}")
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(name, f"expected numbers, got {_describe(item)} in {value!r}")
        return list(value)

    def table(self, name: str, *, required: bool = False) -> TableReader:
        """The sub-table ``name`` (an empty one when absent and not ``required``)."""
        value = self._take(name, _REQUIRED if required else {})
        return TableReader(value, self.path, self.key(name))

    def tables(self, name: str) -> list[TableReader]:
        """The array of tables ``name`` (``[[name]]``); it must hold at least one table."""
        value = self._take(name, _REQUIRED)
        if not isinstance(value, list) or not value:
            raise self.error(name, f"expected [[{name}]] tables, got {_describe(value)}")
        prefix = self.key(name)
        return [TableReader(item, self.path, f"{prefix}[{i}]") for i, item in enumerate(value)]

    def skip(self, *names: str) -> None:
        """Mark keys as known without reading them (they belong to another component)."""
        self._seen.update(names)

    def finish(self) -> None:
        """Refuse every key of the table that no getter consumed (typos, unknown settings)."""
        names = self._names()
        unknown = [name for name in self._table if name not in names]
        if unknown:
            known = ", ".join(sorted(names)) or "none"
            near = difflib.get_close_matches(str(unknown[0]), sorted(names), n=1, cutoff=0.7)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise self.error(unknown[0], f"unknown key; {hint}(known keys here: {known})")


_REQUIRED = object()
