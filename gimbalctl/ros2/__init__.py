"""The ROS 2 wing: the gimbal as ROS 2 node ``/gimbal``, with or without a ROS install.

- :mod:`.msgs` the messages, as plain dataclasses, and their RIHS01 type hashes;
- :mod:`.jointtraj` a JointTrajectory -> a planned move (checked before anything moves);
- :mod:`.node` the node's logic (:class:`GimbalNode`): messages -> live control, snapshot ->
  messages; no ROS import, runs in tests on a virtual clock;
- :mod:`.backend` the interface of a backend and the choice between them;
- :mod:`.rclpy_backend` rclpy (a robot with ROS 2 installed): topics, services, parameters;
- :mod:`.ddstypes`, :mod:`.dds_backend` Cyclone DDS (``pip install "gimbalctl[ros2]"``):
  the same topics, listed in the ROS 2 graph as a node;
- :mod:`.serve` runs the node on a connected gimbal until stopped.

Use :meth:`gimbalctl.Gimbal.serve_ros2` (or ``gimbalctl ros2``). The backends are imported only
when chosen; nothing here imports the gimbal façade, the driver's bus or the CLI.
"""

from __future__ import annotations

from gimbalctl.ros2.node import GimbalNode, NodeHooks

__all__ = ["GimbalNode", "NodeHooks"]
