"""The gimbal a CLI command works on: ``--config`` / ``--port`` (a path or a packaged name), or
the built-in simulated gimbal, which remembers its servos between runs (:mod:`simstate`).
Every command that touches servos opens it here, so the planned and the live commands see the
same gimbal. Uses the public API only."""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Iterator
from contextlib import contextmanager

import gimbalctl
from gimbalctl import Gimbal
from gimbalctl.cli import simstate
from gimbalctl.cli.output import note
from gimbalctl.formats.config import default_config_path

__all__ = ["open_gimbal"]


def _config(args: argparse.Namespace) -> gimbalctl.GimbalConfig:
    path = default_config_path() if args.config is None else gimbalctl.find_config(args.config)
    return gimbalctl.load_config(path, port=args.port)


def _remembers(args: argparse.Namespace, config: gimbalctl.GimbalConfig) -> bool:
    """Whether this is the built-in simulated gimbal, which remembers its servos."""
    return args.config is None and config.bus.port == "sim"


@contextmanager
def open_gimbal(
    args: argparse.Namespace, *, connect: bool = True, torque_on: bool = False, live: bool = False
) -> Iterator[Gimbal]:
    """The gimbal that ``--config``/``--port`` name (the built-in simulator by default),
    released afterwards.

    ``live``: the command runs live control (track, jog, mavlink), which may be moving
    whenever a Ctrl-C/SIGTERM comes; the interrupt then carries ``stopped_at`` (the status
    after the brake, or None when the bus cannot say) for the dispatcher's message.

    The built-in simulator starts where the last command left its servos (positions and
    torque) and is saved again afterwards, also after a fault or Ctrl-C. Hardware and other
    simulators keep their torque as found at connect (``torque_on``: switched on, for the
    live modes, which move at once); a fresh in-process one starts with torque on.
    """
    config = _config(args)
    remember = _remembers(args, config)
    # one process owns the remembered simulator (PortInUseError otherwise); kept while it runs
    owner = simstate.claim() if remember and connect else contextlib.nullcontext()
    with owner, _remembered(args, config, remember, connect, torque_on, live) as gimbal:
        yield gimbal


@contextmanager
def _remembered(
    args: argparse.Namespace,
    config: gimbalctl.GimbalConfig,
    remember: bool,
    connect: bool,
    torque_on: bool,
    live: bool,
) -> Iterator[Gimbal]:
    state = None
    if remember:
        limits = Gimbal(config).tick_limits
        state, warning = simstate.load(config, limits)
        if warning:
            note(args, f"warning: {warning}")
        if state is not None:
            config = simstate.with_positions(config, state.positions)
    args.remembered = state
    gimbal = gimbalctl.open(config, clock=args.clock, connect=False)
    try:
        if connect:
            started = time.perf_counter()
            fresh_sim = config.bus.port == "sim" and state is None
            gimbal.connect(torque=True if fresh_sim or torque_on else None)
            if state is not None and all(state.torque.values()):
                gimbal.torque(True)  # as it was left
            note(args, f"connected in {time.perf_counter() - started:.3f} s", verbose=1)
        saver = simstate.Autosave(gimbal) if remember and connect else contextlib.nullcontext()
        try:
            with saver:  # the pose saved during a move, so a kill loses at most ~0.5 s of it
                yield gimbal
        except KeyboardInterrupt as exc:  # live control has braked and held by now
            if live and connect and not hasattr(exc, "stopped_at"):
                try:
                    exc.stopped_at = gimbal.status().as_dict()  # type: ignore[attr-defined]
                except gimbalctl.GimbalError:
                    exc.stopped_at = None  # type: ignore[attr-defined]
            raise
    finally:
        try:
            if remember and connect:
                simstate.save(gimbal)
        except OSError as exc:  # the move happened; only the memory of it is lost
            note(args, f"warning: cannot save the simulator state: {exc}")
        finally:
            gimbal.close()
