"""``gimbalctl doctor``: check the port, the USB adapter and the servos; each check one pass/fail
line, each failure with its fix; ``--json`` for one document. Nothing is written to a servo.

Owns the subcommand's arguments (:func:`add_parser`) and :func:`cmd_doctor`. Goes through the
public API only (:meth:`gimbalctl.Gimbal.doctor`); imports nothing heavy at import time.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import gimbalctl

__all__ = ["EXIT_CHECKS_FAILED", "add_parser", "cmd_doctor"]

EXIT_CHECKS_FAILED = 4  # EXIT_FAULT of gimbalctl.cli.dispatch: something needs fixing


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``doctor`` to the subcommands ``sub``."""
    p: argparse.ArgumentParser = sub.add_parser(
        "doctor", help="check port, adapter and servos; every failure with its fix"
    )
    p.add_argument("--sysfs-root", metavar="DIR", help="where sysfs is mounted (default /sys)")
    p.add_argument("--proc-root", metavar="DIR", help="where procfs is mounted (default /proc)")
    return p


def cmd_doctor(args: argparse.Namespace) -> int:
    """Run every check; exit 0 when all pass, 4 when one fails."""
    g = gimbalctl.open(args.config, port=args.port, clock=args.clock, connect=False)
    try:
        report = g.doctor(sysfs=args.sysfs_root, proc=args.proc_root)
    finally:
        g.close()
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print("\n".join(report.lines()))
        failed = sum(not c.ok for c in report.checks)
        pending = sum(c.at_connect for c in report.checks)
        total = len(report.checks)
        summary = f"all {total} checks passed" if not failed else f"{failed} of {total} failed"
        if pending:
            summary += f" ({pending} settings will be written at the next connect)"
        print(summary)
    return 0 if report.ok else EXIT_CHECKS_FAILED
