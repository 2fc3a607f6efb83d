"""``gimbalctl setup``: give factory-fresh servos (all ID 1 at 57,600 bps) their joint's ID and
the bus's baud rate, one servo connected at a time, and write what changed (IDs, models, the
baud rate) into the config file, keeping its comments and layout.

::

    gimbalctl --config my.toml setup                     # asks: connect only the yaw servo ...
    gimbalctl --config my.toml setup --assign yaw=1 --baud 1000000   # one servo, for scripts
    gimbalctl --config my.toml setup --scan              # every servo, every rate and protocol

Servos already set up may stay connected: a servo at the target rate with another joint's ID is
left out of the search. Owns the subcommand's arguments (:func:`add_parser`) and
:func:`cmd_setup`. Goes through the public API only (:meth:`gimbalctl.Gimbal.servo_setup`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Callable, Iterator
from typing import Any

import gimbalctl
from gimbalctl.cli.calibrate import refuse_packaged
from gimbalctl.errors import ConfigError, UsageError

__all__ = ["add_parser", "ask", "cmd_setup"]

Progress = Callable[[int, int, float, int], None]
"""A scan's progress callback: (steps done, steps in all, protocol, baud rate)."""

ask: Callable[[str], str] = input
"""How a question is put to the person (tests replace it)."""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``setup`` to the subcommands ``sub``."""
    p: argparse.ArgumentParser = sub.add_parser(
        "setup", help="give new servos their IDs and baud rate, one at a time; write --config"
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--scan", action="store_true", help="list every servo at every rate")
    what.add_argument(
        "--assign",
        metavar="JOINT[=ID]",
        help="set up the one servo connected as JOINT (ID: default the config's)",
    )
    p.add_argument("--baud", type=int, metavar="BPS", help="target baud rate (default [bus])")
    p.add_argument(
        "--protocol", type=float, choices=[1.0, 2.0], help="scan this protocol only (default both)"
    )
    return p


def _protocols(args: argparse.Namespace, configured: float) -> tuple[float, ...]:
    """``--protocol``, else the configured one first, then the other."""
    if args.protocol:
        return (args.protocol,)
    return (configured, 1.0 if configured == 2.0 else 2.0)


def cmd_setup(args: argparse.Namespace) -> int:
    """Scan, or set up one servo (``--assign``) or every joint's in turn (asking)."""
    g = gimbalctl.open(args.config, port=args.port, clock=args.clock, connect=False)
    try:
        setup = g.servo_setup()
        if args.scan:
            with _progress(args, "scanning") as progress:
                servos = setup.scan(
                    protocols=_protocols(args, g.config.bus.protocol), progress=progress
                )
            text = "\n".join(f.describe() for f in servos) or "no servo answers"
            document: dict[str, Any] = {"servos": [f.as_dict() for f in servos]}
            print(json.dumps(document, indent=2) if args.json else text)
            return 0
        if args.config is None:
            raise UsageError("setup writes the IDs and baud rate into the config: give --config")
        refuse_packaged(args.config)
        baud = args.baud or g.config.bus.baudrate
        by_name = {j.name: j for j in g.config.joints}
        if args.assign:
            name, _, given = args.assign.partition("=")
            if name not in by_name:
                raise UsageError(f"--assign: no joint {name!r} (joints: {', '.join(by_name)})")
            try:
                ids = {name: int(given) if given else by_name[name].servo_id}
            except ValueError:
                raise UsageError(f"--assign: {given!r} is not a servo ID") from None
            order = [name]
        else:
            ids = {j.name: j.servo_id for j in g.config.joints}
            order = list(ids)
        done: list[dict[str, Any]] = []
        try:
            for name in order:
                step = _one_joint(args, g, setup, name, ids, baud, done)
                done.append(step)
                if not args.json:
                    print(step["line"])
        except BaseException:  # EOF, Ctrl-C, SIGTERM, a later joint's failure: say what holds
            if done and not args.json:
                left = [n for n in order if n not in {d["joint"] for d in done}]
                print(
                    f"setup stopped; {args.config} has what was done "
                    f"({', '.join(d['joint'] for d in done)}); run setup again for "
                    f"{', '.join(left)}",
                    file=sys.stderr,
                )
            raise
        if args.json:
            print(json.dumps({"servos": done, "written": str(args.config)}, indent=2))
        else:
            print(f"wrote {args.config}")
        return 0
    finally:
        g.close()


@contextlib.contextmanager
def _progress(args: argparse.Namespace, what: str) -> Iterator[Progress]:
    """A scan's progress on stderr: a rich progress bar on a terminal, else one line per
    (protocol, baud rate) step; nothing with ``--json``."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
    from rich.progress import Progress as Bar

    console = Console(stderr=True)

    def step_text(protocol: float, baudrate: int) -> str:
        return f"{what}: {baudrate} bps, Protocol {protocol}"

    if args.json or not console.is_terminal:

        def lines(done: int, total: int, protocol: float, baudrate: int) -> None:
            if done < total and not args.json:
                print(f"{step_text(protocol, baudrate)} ({done + 1}/{total})", file=sys.stderr)

        yield lines
        return
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Bar(*columns, console=console, transient=True) as bar:
        task = bar.add_task(what, total=None)

        def show(done: int, total: int, protocol: float, baudrate: int) -> None:
            bar.update(task, completed=done, total=total, description=step_text(protocol, baudrate))

        yield show


def _one_joint(
    args: argparse.Namespace,
    g: Any,
    setup: Any,
    name: str,
    ids: dict[str, int],
    baud: int,
    done: list[dict[str, Any]],
) -> dict[str, Any]:
    """Set up the servo of joint ``name`` and write the config with it (and ``done``): the
    config is written atomically after each joint, or the servo is put back where it was
    found (on an interruption or a failure between the first EEPROM write and the config
    write), so no servo is ever where the config does not say."""
    others = [(baud, i) for n, i in ids.items() if n != name]
    others += [(baud, j.servo_id) for j in g.config.joints if j.name != name]
    if not args.assign:
        there = setup.scan([baud], (g.config.bus.protocol,), ids=[ids[name]])
        if there:  # set up before (a setup that was stopped): nothing to do
            line = f"{name}: already {there[0].describe()}"
            return {
                "joint": name,
                "was": there[0].as_dict(),
                "now": there[0].as_dict(),
                "line": line,
            }
        try:
            ask(f"Connect only the {name} servo (those set up may stay), press Enter ")
        except EOFError:
            raise UsageError(
                "setup asks questions: run it in a terminal, or use "
                "--assign JOINT=ID for one servo at a time"
            ) from None
    with _progress(args, f"looking for the {name} servo") as progress:
        found = setup.find_one(
            protocols=_protocols(args, g.config.bus.protocol), ignore=others, progress=progress
        )
    if found.protocol != g.config.bus.protocol:
        raise UsageError(
            f"{found.describe()} but [bus].protocol is {g.config.bus.protocol}: set "
            "[bus].protocol, or switch the servo's Protocol Type with Dynamixel Wizard"
        )
    planned = {"joint": name, "now": {**found.as_dict(), "id": ids[name]}}
    _write(args, g, [*done, planned], baud, dry_run=True)  # refused before any write
    try:
        now = setup.assign(found, ids[name], baud)
        line = f"{name}: {found.describe()} -> ID {now.servo_id} at {now.baudrate} bps"
        step = {"joint": name, "was": found.as_dict(), "now": now.as_dict(), "line": line}
        _write(args, g, [*done, step], baud, dry_run=False)
    except BaseException:
        _put_back(setup, found, ids[name], baud)
        raise
    return step


def _put_back(setup: Any, found: Any, servo_id: int, baud: int) -> None:
    """Best effort, never raising: the servo ``found`` (as it was found) moved back there
    from wherever a partial :meth:`assign` left it (the new ID at the new or the old rate)."""
    rates = list(dict.fromkeys([baud, found.baudrate]))
    try:
        for where in setup.scan(rates, (found.protocol,), ids=[servo_id]):
            if (where.servo_id, where.baudrate) != (found.servo_id, found.baudrate):
                setup.assign(where, found.servo_id, found.baudrate)
                print(f"put the servo back: {found.describe()}", file=sys.stderr)
            return
    except Exception as exc:  # the first error is the one to report
        print(
            f"could not put the servo back where it was ({found.describe()}): {exc}",
            file=sys.stderr,
        )


def _write(
    args: argparse.Namespace, g: Any, done: list[dict[str, Any]], baud: int, *, dry_run: bool
) -> None:
    """Write the IDs, models and baud rate of ``done`` into the config; ``dry_run``: only check
    that the result is a valid config (ConfigError naming the key otherwise)."""
    from pathlib import Path

    from gimbalctl.formats.configedit import edit_config, edited_text

    joints: dict[str, dict[str, Any]] = {}
    for step in done:
        config_joint = next(j for j in g.config.joints if j.name == step["joint"])
        change: dict[str, Any] = {}
        if step["now"]["id"] != config_joint.servo_id:
            change["id"] = step["now"]["id"]
        if step["now"]["model"] != config_joint.model:
            change["model"] = step["now"]["model"]
        if change:
            joints[step["joint"]] = change
    bus = {"baudrate": baud} if baud != g.config.bus.baudrate else {}
    if dry_run:
        text = Path(args.config).read_text(encoding="utf-8")
        edited_text(text, source=str(args.config), bus=bus, joints=joints)
    elif joints or bus:
        try:
            edit_config(args.config, bus=bus, joints=joints)
        except OSError as exc:
            raise ConfigError(f"cannot write {args.config}: {exc.strerror or exc}") from None
