"""Run the ROS 2 node on a connected gimbal until stopped (``Gimbal.serve_ros2``).

The backend is made first (a missing library or a bad domain moves nothing), then live control
starts and one loop in the caller's thread delivers messages (:meth:`Backend.spin`) and
publishes what is due (:meth:`GimbalNode.tick`). A joint trajectory runs as a planned move
through the gimbal's ``run`` in a worker thread (``run`` waits for the move; the live thread
plays it; a newer target or rate replaces it). On ``should_stop()``, Ctrl-C or SIGTERM (the
CLI turns it into a KeyboardInterrupt): live control brakes to rest and holds, then the
backend is closed and the interrupt goes on to the caller.

Owns :func:`serve_gimbal` and :class:`TrajectoryRunner`. Imports the ROS 2 wing's node and
backend, the config type of ``[ros2]``, the error tree; the gimbal comes in as an argument
(duck-typed: ``live``, ``run``, ``torque``, ``home_orientation``, ...), never imported.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping
from typing import Any

from gimbalctl.errors import GimbalError
from gimbalctl.formats.ros2config import Ros2Config
from gimbalctl.ros2.backend import Backend, make_backend
from gimbalctl.ros2.node import GimbalNode, NodeHooks

__all__ = ["TORQUE_OFF_WAIT_S", "TrajectoryRunner", "serve_gimbal"]

log = logging.getLogger(__name__)

TORQUE_OFF_WAIT_S = 3.0  # set_torque(false) waits this long at most for the brake to rest, s


class TrajectoryRunner:
    """Plays planned moves through ``run(traj)`` (blocking) in a worker thread each; a refusal
    or fault of a move is handed to ``failed(text)``."""

    def __init__(self, run: Callable[[Any], Any], failed: Callable[[str], None]) -> None:
        self._run, self._failed = run, failed
        self._threads: list[threading.Thread] = []

    def start(self, traj: Any) -> None:
        """Start playing ``traj``; returns at once."""
        self._threads = [t for t in self._threads if t.is_alive()]
        thread = threading.Thread(target=self._play, args=(traj,), name="ros2-trajectory",
                                  daemon=True)
        self._threads.append(thread)
        thread.start()

    def _play(self, traj: Any) -> None:
        try:
            self._run(traj)
        except GimbalError as exc:
            self._failed(str(exc))

    def join(self, timeout_s: float) -> None:
        """Wait for the worker threads (they end once live control closes)."""
        for thread in self._threads:
            thread.join(timeout_s)


def serve_gimbal(
    gimbal: Any,
    settings: Ros2Config,
    *,
    backend: str | Backend | None = None,
    ready: Callable[[GimbalNode, Backend], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    counters: Callable[[], Mapping[str, int]] = lambda: {},
) -> GimbalNode:
    """Serve ``gimbal`` (a connected :class:`~gimbalctl.Gimbal`) as a ROS 2 node until
    ``should_stop()`` or Ctrl-C/SIGTERM; returns the node (its counters, last refusal)."""
    be = backend if backend is not None and not isinstance(backend, str) else (
        make_backend(settings, backend)
    )
    try:
        live = gimbal.live()
        runner: TrajectoryRunner | None = None
        try:
            node: GimbalNode

            def failed(text: str) -> None:
                node.refuse_async("trajectory_topic", text)

            runner = TrajectoryRunner(gimbal.run, failed)
            node = GimbalNode(
                live,
                gimbal.geometry,
                settings,
                joint_names=gimbal.servo_map.names,
                servo_ids=gimbal.config.servo_ids,
                rate_hz=gimbal.settings.loop.rate_hz,
                clock=gimbal.clock,
                publish=be.publish,
                hooks=NodeHooks(
                    run_trajectory=runner.start,
                    home=lambda: live.set_target(gimbal.home_orientation),
                    torque=lambda on: _torque(gimbal, live, on),
                    counters=counters,
                ),
            )
            be.start(node)
            if ready is not None:
                ready(node, be)
            while not should_stop():
                be.spin(max(0.0, min(0.05, node.next_due() - gimbal.clock.now())))
                node.tick()
            return node
        finally:
            live.close()
            if runner is not None:
                runner.join(1.0)
    finally:
        be.close()


def _torque(gimbal: Any, live: Any, on: bool) -> None:
    """Torque off: brake to rest first, then free the servos; on: hold where they are."""
    if on:
        gimbal.torque(True)
        live.set_joint_target(live.state().joints)
        return
    live.stop()
    live.cycle_until(lambda: not live.state().moving, TORQUE_OFF_WAIT_S)
    gimbal.torque(False)
