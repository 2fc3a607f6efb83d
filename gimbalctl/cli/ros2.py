"""``gimbalctl ros2``: run the gimbal as ROS 2 node ``/gimbal`` until Ctrl-C/SIGTERM.

Owns :func:`add_parser` (the subcommand and its flags for the common ``[ros2]`` keys) and
:func:`cmd_ros2`. The ``[ros2]`` section is validated and the backend made before anything
moves; on Ctrl-C/SIGTERM live control brakes and holds, the node leaves the graph, the port is
released and the dispatcher exits 130/143. Imports only the standard library at module level
(the parser imports this module, and ``gimbalctl --help`` must stay cheap); the handler uses
the public API (``gimbalctl``, :mod:`gimbalctl.formats`).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from gimbalctl.cli.record import add_record_option, recording

__all__ = ["add_parser", "cmd_ros2"]


def add_parser(sub: Any) -> None:
    """Add the ``ros2`` subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "ros2", help="run as ROS 2 node /gimbal (joint_states, tf, targets, rates, trajectories)"
    )
    add_record_option(p)
    p.add_argument("--backend", choices=("auto", "rclpy", "dds"),
                   help="rclpy (a ROS 2 install) or dds (cyclonedds); default [ros2].backend, auto")
    p.add_argument("--domain", type=int, metavar="ID",
                   help="DDS domain 0..232 (default [ros2].domain_id, else ROS_DOMAIN_ID, else 0)")
    p.add_argument("--node-name", metavar="NAME", help="node name (default gimbal)")
    p.add_argument("--namespace", metavar="NS", help="node namespace, e.g. /robot (default /)")
    p.add_argument("--state-rate", type=float, metavar="HZ",
                   help="/joint_states and /tf rate, Hz (default 50)")


def cmd_ros2(args: argparse.Namespace) -> int:
    """Serve until interrupted; prints one line when serving starts."""
    import gimbalctl
    from gimbalctl.cli.session import open_gimbal
    from gimbalctl.formats.config import default_config_path
    from gimbalctl.formats.ros2config import ros2_config

    path = default_config_path() if args.config is None else gimbalctl.find_config(args.config)
    config = gimbalctl.load_config(path, port=args.port)
    overrides = {
        "backend": args.backend,
        "domain_id": args.domain,
        "node_name": args.node_name,
        "namespace": args.namespace,
        "state_rate_hz": args.state_rate,
    }
    settings = ros2_config(config, overrides)

    def ready(node: Any, backend: Any) -> None:
        ns = settings.namespace.rstrip("/")
        print(
            f"ros2: node {ns}/{settings.node_name} ({backend.name}) publishing "
            f"{settings.topic('joint_states_topic')} and {settings.topic('tf_topic')} at "
            f"{settings.state_rate_hz:g} Hz; Ctrl-C to stop",
            flush=True,
        )

    with open_gimbal(args, torque_on=True, live=True) as gimbal, recording(args, gimbal):
        node = gimbal.serve_ros2(settings=settings, ready=ready)
    if node.fault is not None:
        print(f"ros2: last fault: {node.fault}", file=sys.stderr)
    return 0

