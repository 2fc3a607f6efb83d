"""The configs and waypoint files shipped inside the package (``gimbalctl/data/``), found by name
(``"sim"``, ``"gimbal"``, ``"tour"``, ``"zenith"``) as well as by path, so scripts and the CLI
work from any directory. Imports nothing of gimbalctl."""

from __future__ import annotations

from pathlib import Path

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
    that name (``"sim"`` or ``"sim.toml"`` -> ``gimbalctl/data/sim.toml``). A name that is
    neither is returned as given, so reading it reports the missing file."""
    path = Path(name)
    if path.exists() or len(path.parts) != 1:
        return path
    packaged = _PACKAGED / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    return packaged if packaged.is_file() else path
