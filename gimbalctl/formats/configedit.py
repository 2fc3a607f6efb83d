"""Writing values back into a gimbal config file, keeping its comments and layout.

``gimbalctl setup`` and ``gimbalctl calibrate`` change a few values (a joint's ``id``,
``model``, ``zero_tick``, ``direction``; ``[bus].baudrate``) in a file a person wrote and
commented. The edit goes through ``tomlkit``, which keeps every comment, blank line, key order
and quoting, and the column of a changed value's trailing comment. The new text is validated as
a whole config (:func:`~gimbalctl.formats.config.parse_config`) before the file is replaced
(atomically, through a temporary file beside it), so a bad value is refused naming the file and
key and the file stays as it was.

Owns :func:`edit_config` and :func:`edited_text`. Imports tomlkit, the config validation and the
error tree; must not import the driver's bus, the CLI or the simulator.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomlkit
from tomlkit.items import Item, Table

from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import parse_config

__all__ = ["edit_config", "edited_text"]


def _set(table: Table | Any, key: str, value: Any) -> None:
    """``table[key] = value``, keeping the old value's trailing comment in its column."""
    old = table.get(key)
    new: Item = tomlkit.item(value)
    if isinstance(old, Item) and old.trivia.comment:
        shift = len(new.as_string()) - len(old.as_string())
        new.trivia.comment_ws = " " * max(1, len(old.trivia.comment_ws) - shift)
        new.trivia.comment = old.trivia.comment
    table[key] = new


def edited_text(
    text: str,
    *,
    source: str = "<config>",
    bus: Mapping[str, Any] | None = None,
    joints: Mapping[str, Mapping[str, Any]] | None = None,
) -> str:
    """``text`` (a config file's contents) with ``bus`` keys set in ``[bus]`` and, per joint
    name in ``joints``, its keys set in that ``[[joint]]``; validated, not written.

    Raises :class:`ConfigError` (naming ``source`` and the key) for a joint that is not in the
    file or a result that is not a valid config.
    """
    try:
        doc = tomlkit.parse(text)
    except Exception as exc:  # tomlkit's parse errors have no common public base
        raise ConfigError(f"not valid TOML: {exc}", path=source) from None
    for key, value in (bus or {}).items():
        if "bus" not in doc:
            raise ConfigError("missing table", path=source, key="bus")
        _set(doc["bus"], key, value)
    tables = doc.get("joint", [])
    by_name = {t.get("name"): t for t in tables}
    for name, values in (joints or {}).items():
        table = by_name.get(name)
        if table is None:
            raise ConfigError(
                f"no [[joint]] named {name!r} (joints: {', '.join(map(str, by_name))})",
                path=source,
                key="joint",
            )
        for key, value in values.items():
            _set(table, key, value)
    out = tomlkit.dumps(doc)
    parse_config(tomllib.loads(out), source=source, env={})
    return out


def edit_config(
    path: str | Path,
    *,
    bus: Mapping[str, Any] | None = None,
    joints: Mapping[str, Mapping[str, Any]] | None = None,
) -> str:
    """Set values in the config file at ``path`` (see :func:`edited_text`) and replace the
    file atomically; returns the new text. A symbolic link is followed (its target is edited).
    """
    target = Path(os.path.realpath(path))
    try:
        text = target.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the file: {exc.strerror}", path=str(path)) from None
    out = edited_text(text, source=str(path), bus=bus, joints=joints)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(out)
        os.chmod(tmp, target.stat().st_mode & 0o7777)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return out
