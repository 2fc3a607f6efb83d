"""The simulator's own exceptions (it must not import gimbalctl, so it cannot use its tree).

Emulated servos never raise on bad bus input: they answer as the e-Manual says (an error status or
silence). Only the host-side API raises: a bad config file or mapping, or a bad argument to
:class:`simulator.SimulatedBus`, ``bus.servo(...)`` or ``bus.faults``.

Owns: the exception tree. Imports nothing.
"""

from __future__ import annotations

__all__ = ["SimulatorConfigError", "SimulatorError"]


class SimulatorError(Exception):
    """Root of every error the simulator raises on purpose (host-side misuse only)."""


class SimulatorConfigError(SimulatorError, ValueError):
    """A simulator config file or mapping (or an API argument) is invalid.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : str or None
        The file (or ``source`` name) that holds the bad value.
    key : str or None
        The dotted key of the bad value, e.g. ``joint[1].model``.
    """

    def __init__(self, message: str, *, path: str | None = None, key: str | None = None) -> None:
        self.path = path
        self.key = key
        where = ": ".join(part for part in (path, key) if part)
        super().__init__(f"{where}: {message}" if where else message)
