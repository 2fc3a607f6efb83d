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
error tree and :mod:`gimbalctl.files` (every other format builds on it, so it must not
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
from gimbalctl.files import read_regular

__all__ = ["MAX_FILE_BYTES", "TableReader", "nearest", "read_toml"]

MAX_FILE_BYTES = 16 << 20  # a config or waypoint file larger than this is refused, bytes


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; any failure becomes a :class:`ConfigError` naming the file (a FIFO,
    a device or a directory is refused before a byte is read: :mod:`gimbalctl.files`).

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
    except ValueError as exc:  # tomllib's int() of more than sys.get_int_max_str_digits()
        raise ConfigError(f"not valid TOML: {str(exc).split(':')[0]}", path=name) from None
    except RecursionError:  # tomllib recurses once per level of nested arrays/inline tables
        raise ConfigError("not valid TOML: arrays or tables nested too deeply", path=name) from None


def nearest(name: object, candidates: Sequence[str], cutoff: float = 0.7) -> str | None:
    """The candidate ``name`` is most likely a typo of: a close spelling (difflib), two
    letters swapped (``prot`` -> ``port``), or the key without its unit (``ypr`` ->
    ``ypr_deg``); None when nothing is near."""
    text = str(name)
    near = difflib.get_close_matches(text, candidates, n=1, cutoff=cutoff)
    if near:
        return near[0]
    for candidate in candidates:
        differ = [i for i, (a, b) in enumerate(zip(text, candidate, strict=False)) if a != b]
        swapped = len(differ) == 2 and differ[1] == differ[0] + 1
        if len(text) == len(candidate) and swapped and sorted(text) == sorted(candidate):
            return candidate
    return next((c for c in candidates if text and c.startswith(f"{text}_")), None)


def _describe(value: object) -> str:
    return f"{_short(value)} ({type(value).__name__})"


def _short(value: object) -> str:
    """``repr(value)``, an integer of more than 20 digits as its digit count."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        return f"an integer of about {int(abs(value).bit_length() * 0.30103) + 1} digits"
    return repr(value)


def _bound(value: float | None) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def _range(low: float | None, high: float | None, positive: bool, unit: str) -> str:
    """The allowed range in words: ``[0, 16] ms``, ``(0, 60] s``, ``at least 1 Hz``."""
    tail = f" {unit}" if unit else ""
    if low is None and positive:
        span = f"(0, {_bound(high)}]" if high is not None else "> 0"
    elif low is not None and high is not None:
        span = f"[{_bound(low)}, {_bound(high)}]"
    else:
        span = f">= {_bound(low)}" if low is not None else f"<= {_bound(high)}"
    return f"the allowed range {span}{tail}"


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

    def given(self) -> list[str]:
        """The keys the table sets (as written; non-string keys of an API mapping as str)."""
        return [str(k) for k in self._table]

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
            close = difflib.get_close_matches(name, strangers, n=1, cutoff=0.8)
            swapped = [k for k in strangers if nearest(k, [name], cutoff=1.0) == name]
            if close or swapped:
                typo = (close or swapped)[0]
                raise self.error(
                    typo, f"unknown key: did you mean {name!r}? ({name!r} is required)"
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
        unit: str = "",
    ) -> float:
        """A finite number; ``positive`` requires > 0; ``low``/``high`` are inclusive bounds;
        ``unit`` (e.g. ``"deg/s"``) is named in a refusal, with the range."""
        value = self._take(name, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:  # an integer beyond any float
            number = math.inf
        if not math.isfinite(number):
            raise self.error(name, f"expected a finite number, got {_short(value)}")
        below = (positive and number <= 0) or (low is not None and number < low)
        if below or (high is not None and number > high):
            got = f"{_short(value)} {unit}".rstrip()
            raise self.error(name, f"{got} is outside {_range(low, high, positive, unit)}")
        return number

    def integer(
        self,
        name: str,
        default: object = None,
        *,
        low: int | None = None,
        high: int | None = None,
        unit: str = "",
    ) -> int:
        """An integer within the inclusive bounds ``low``..``high``."""
        value = self._take(name, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {_describe(value)}")
        if (low is not None and value < low) or (high is not None and value > high):
            got = f"{_short(value)} {unit}".rstrip()
            raise self.error(name, f"{got} is outside {_range(low, high, False, unit)}")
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
            near = nearest(unknown[0], sorted(names))
            hint = f"did you mean {near!r}? " if near else ""
            raise self.error(unknown[0], f"unknown key; {hint}(known keys here: {known})")


_REQUIRED = object()
