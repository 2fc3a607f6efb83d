"""Doctor's checks of the host: the serial device, its permissions, who holds it, the USB
adapter's latency timer. Every OS fact comes through :class:`HostFacts`, so tests run them on a
temporary tree (``sysfs``, ``proc``) with injected group membership.

Each check is a :class:`Check`: a pass/fail line, and when it fails, the fix (or, for an item
gimbalctl writes at every connect, a pass that says so). Owns
:class:`Check`, :class:`HostFacts` and :func:`host_checks`. Imports nothing of the driver; must
not import the bus, the simulator or anything outside the standard library.
"""

from __future__ import annotations

import grp
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Check", "HostFacts", "host_checks", "is_device"]

_UDEV_RULE = 'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"'


@dataclass(frozen=True)
class Check:
    """One check: ``name``, whether it passed (``ok``), what was found (``detail``) and, for a
    failure, how to fix it (``fix``)."""

    name: str
    ok: bool
    detail: str
    fix: str = ""
    at_connect: bool = False

    @property
    def status(self) -> str:
        """``"pass"``, ``"fail"``, or ``"set at connect"`` (passes: differs from the config in
        an item gimbalctl writes at every connect, so nothing needs doing)."""
        if not self.ok:
            return "fail"
        return "set at connect" if self.at_connect else "pass"

    def line(self) -> str:
        """``PASS name: detail``, ``SET   name: detail`` or ``FAIL name: detail`` with
        ``  fix: ...`` on the next line."""
        tag = {"pass": "PASS", "fail": "FAIL", "set at connect": "SET "}[self.status]
        head = f"{tag}  {self.name}: {self.detail}"
        return head if self.ok or not self.fix else f"{head}\n      fix: {self.fix}"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {
            "name": self.name,
            "ok": self.ok,
            "status": self.status,
            "detail": self.detail,
            "fix": self.fix,
        }


def _user_groups() -> set[str]:
    names = set()
    for gid in {os.getgid(), *os.getgroups()}:
        try:
            names.add(grp.getgrgid(gid).gr_name)
        except KeyError:
            names.add(str(gid))
    return names


def _group_of(path: Path) -> str:
    gid = path.stat().st_gid
    try:
        return grp.getgrgid(gid).gr_name
    except KeyError:
        return str(gid)


@dataclass(frozen=True)
class HostFacts:
    """Where doctor reads the OS facts (injectable for tests).

    Attributes: ``sysfs`` (root of sysfs, normally ``/sys``), ``proc`` (``/proc``),
    ``user_groups()`` (group names of this user), ``group_of(path)`` (the group owning a
    device), ``can_read_write(path)``, ``own_pid`` (skipped when looking for holders).
    """

    sysfs: Path = Path("/sys")
    proc: Path = Path("/proc")
    user_groups: Callable[[], set[str]] = _user_groups
    group_of: Callable[[Path], str] = _group_of
    can_read_write: Callable[[Path], bool] = field(
        default=lambda p: os.access(p, os.R_OK | os.W_OK)
    )
    own_pid: int = field(default_factory=os.getpid)


def is_device(port: str) -> bool:
    """Whether ``port`` names a device path (not ``sim``, not a ``scheme://`` URL)."""
    return port != "sim" and "://" not in port


def host_checks(port: str, latency_ms: float, facts: HostFacts | None = None) -> list[Check]:
    """The host checks for ``port`` (a device path); ``latency_ms``: the config's latency
    timer, ms (the SDK's reply timeouts are computed from it)."""
    facts = facts or HostFacts()
    if not is_device(port):
        kind = "the in-process simulator" if port == "sim" else "a network port"
        return [Check("port", True, f"{port} is {kind}: no device to check")]
    path = Path(port)
    if not path.exists():
        return [
            Check(
                "port exists",
                False,
                f"{port} does not exist",
                "plug the USB adapter in; `ls /dev/ttyUSB* /dev/ttyACM*` lists the candidates "
                "(or `ls -l /dev/serial/by-id/`); then give it with --port or [bus].port",
            )
        ]
    checks = [Check("port exists", True, f"{port} -> {os.path.realpath(path)}")]
    checks.append(_access_check(path, facts))
    checks.append(_holders_check(path, facts))
    checks.append(_latency_check(path, latency_ms, facts))
    return checks


def _access_check(path: Path, facts: HostFacts) -> Check:
    group = facts.group_of(path)
    if facts.can_read_write(path):
        return Check("port access", True, f"readable and writable (group {group})")
    member = group in facts.user_groups()
    fix = (
        f"sudo usermod -aG {group} $USER, then log out and back in (or run `newgrp {group}`)"
        if not member
        else f'the group {group} lacks rw on {path}: check the udev rules (MODE="0660")'
    )
    return Check(
        "port access",
        False,
        f"{path} is not readable and writable by this user "
        f"({'in' if member else 'not in'} group {group})",
        fix,
    )


def _holders_check(path: Path, facts: HostFacts) -> Check:
    target = os.path.realpath(path)
    holders: list[str] = []
    servers: list[str] = []  # holders of the pty's master: the end that serves it
    pty = re.fullmatch(r"/dev/pts/(\d+)", target)
    pty_index = int(pty.group(1)) if pty else None
    try:
        pids = [p for p in facts.proc.iterdir() if p.name.isdigit()]
    except OSError:
        pids = []
    for pid_dir in pids:
        if int(pid_dir.name) == facts.own_pid:
            continue
        try:
            fds = list((pid_dir / "fd").iterdir())
        except OSError:
            continue  # another user's process, or gone
        if pty_index is not None and _serves_pty(pid_dir, fds, pty_index):
            # it holds this pty's master side: the simulator (or a bridge) serving the port
            comm = _comm(pid_dir)
            servers.append(f"{comm} (pid {pid_dir.name})")
            continue
        for fd in fds:
            try:
                if os.path.realpath(fd) == target:
                    holders.append(f"{_comm(pid_dir)} (pid {pid_dir.name})")
                    break
            except OSError:
                continue
    if not holders:
        if servers:
            return Check(
                "port free",
                True,
                f"served by {', '.join(servers)} from the pty's master side; no other process "
                "has it open",
            )
        return Check("port free", True, "no other process has it open")
    names = ", ".join(holders)
    if any(h.startswith("ModemManager") for h in holders):
        fix = (
            "sudo systemctl stop ModemManager (it probes new serial ports); to keep it away: "
            "sudo systemctl disable ModemManager, or a udev rule with "
            'ENV{ID_MM_DEVICE_IGNORE}="1"'
        )
    else:
        fix = f"close it first: {names} (e.g. Dynamixel Wizard, another gimbalctl, a terminal)"
    return Check("port free", False, f"held by {names}", fix)


def _comm(pid_dir: Path) -> str:
    try:
        return (pid_dir / "comm").read_text().strip() or "?"
    except OSError:
        return "?"


def _serves_pty(pid_dir: Path, fds: list[Path], index: int) -> bool:
    """Whether the process ``pid_dir`` holds the master side (``/dev/ptmx``) of pty ``index``
    (its fdinfo says ``tty-index: N``, Linux 4.7+)."""
    for fd in fds:
        try:
            if os.readlink(fd) != "/dev/ptmx":
                continue
            info = (pid_dir / "fdinfo" / fd.name).read_text()
        except OSError:
            continue
        if re.search(rf"^tty-index:\s*{index}$", info, re.MULTILINE):
            return True
    return False


def _latency_check(path: Path, latency_ms: float, facts: HostFacts) -> Check:
    name = os.path.basename(os.path.realpath(path))
    node = facts.sysfs / "bus" / "usb-serial" / "devices" / name / "latency_timer"
    try:
        value = int(node.read_text().strip())
    except FileNotFoundError:
        detail = f"{name} has none (not an FTDI usb-serial adapter): nothing to set"
        return Check("latency timer", True, detail)
    except (OSError, ValueError) as exc:
        return Check("latency timer", False, f"cannot read {node}: {exc}", f"check {node}")
    set_it = (
        f"echo 1 | sudo tee {node}; to keep it after replugging, put this line in "
        f"/etc/udev/rules.d/99-dynamixel.rules: {_UDEV_RULE}"
    )
    if value > 1:
        rate = 1000.0 / (2 * value)
        return Check(
            "latency timer",
            False,
            f"{value} ms: each round trip waits up to {2 * value} ms (about {rate:.0f} Hz at best)",
            set_it,
        )
    if latency_ms < value:
        return Check(
            "latency timer",
            False,
            f"{value} ms, but the config says {latency_ms:g} ms: reply timeouts are too short",
            f"set [bus].latency_timer_ms = {value}",
        )
    return Check("latency timer", True, f"{value} ms")
