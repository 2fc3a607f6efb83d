"""The configs and waypoint files shipped inside the package (``gimbalctl/data/``), found by name
(``"sim"``, ``"gimbal"``, ``"tour"``, ``"zenith"``) as well as by path, so scripts and the CLI
work from any directory. Imports only the error tree."""

from __future__ import annotations

import difflib
from pathlib import Path

from gimbalctl.errors import ConfigError

__all__ = ["find_config", "is_packaged", "packaged_configs"]

_PACKAGED = Path(__file__).parents[1] / "data"


def packaged_configs() -> list[str]:
    """The names of the configs shipped in the package (``gimbal``, ``sim``, ``tour``, ...)."""
    return sorted(p.stem for p in _PACKAGED.glob("*.toml"))


def is_packaged(path: str | Path) -> bool:
    """Whether ``path`` is (or links to) one of the shipped files: those are read-only
    examples (in a checkout they are symbolic links to ``config/``)."""
    target = Path(path).resolve()
    shipped = {p.resolve() for p in _PACKAGED.glob("*.toml")} | {_PACKAGED.resolve()}
    return target in shipped or _PACKAGED.resolve() in target.parents


def find_config(name: str | Path) -> Path:
    """The file ``name`` names: the path itself when it exists, else the packaged config of
    that name (``"sim"`` or ``"sim.toml"`` -> ``gimbalctl/data/sim.toml``). A path of more
    than one part that does not exist is returned as given, so reading it reports the missing
    file; a bare name that is neither a file here nor a packaged name is a
    :class:`~gimbalctl.errors.ConfigError` with the nearest packaged name ("did you mean")."""
    path = Path(name)
    try:
        if path.exists() or len(path.parts) != 1:
            return path
    except (OSError, ValueError):  # a NUL byte, a name too long: reading it says so
        return path
    stem = path.stem if path.suffix == ".toml" else path.name
    packaged = _PACKAGED / f"{stem}.toml"
    if packaged.is_file():
        return packaged
    names = packaged_configs()
    near = difflib.get_close_matches(stem, names, n=1, cutoff=0.6)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise ConfigError(
        f"no such file, nor a packaged name ({', '.join(names)}){hint}", path=str(name)
    )
