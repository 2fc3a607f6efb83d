"""The interface of a ROS 2 backend, and the choice between rclpy and Cyclone DDS.

A backend moves the node's messages: :meth:`Backend.start` creates the publishers,
subscriptions (and, with rclpy, services and parameters) for a :class:`~.node.GimbalNode`,
:meth:`Backend.publish` sends one of its messages, :meth:`Backend.spin` delivers what arrived
(calling the node's ``on_*`` handlers in the caller's thread) for at most ``timeout_s``.

``auto`` takes rclpy when ``import rclpy`` works (a robot with ROS 2 installed and sourced, or
the ``ros-jazzy-*`` wheels), else Cyclone DDS (``pip install "gimbalctl[ros2]"``).

Owns :class:`Backend`, :func:`choose` and :func:`make_backend`. Imports the config type of
``[ros2]`` and the error tree; the backends lazily.
"""

from __future__ import annotations

import importlib.util
from typing import TYPE_CHECKING, Any, Protocol

from gimbalctl.errors import InputError
from gimbalctl.formats.ros2config import Ros2Config

if TYPE_CHECKING:
    from gimbalctl.ros2.node import GimbalNode

__all__ = ["Backend", "choose", "make_backend"]


class Backend(Protocol):
    """What :mod:`.serve` needs of a backend."""

    name: str

    def start(self, node: GimbalNode) -> None: ...
    def publish(self, key: str, message: Any) -> None: ...
    def spin(self, timeout_s: float) -> None: ...
    def close(self) -> None: ...


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def choose(kind: str) -> str:
    """``rclpy`` or ``dds`` for the configured ``kind`` (``auto``, ``rclpy``, ``dds``);
    InputError naming what to install when the asked-for one cannot be had."""
    if kind == "auto":
        if _importable("rclpy"):
            return "rclpy"
        if _importable("cyclonedds"):
            return "dds"
        raise InputError(
            "ros2: neither rclpy (a ROS 2 install) nor cyclonedds imports: "
            'pip install "gimbalctl[ros2]", or source a ROS 2 setup'
        )
    if kind == "rclpy" and not _importable("rclpy"):
        raise InputError("ros2.backend = 'rclpy': rclpy does not import (source a ROS 2 setup)")
    if kind == "dds" and not _importable("cyclonedds"):
        raise InputError(
            "ros2.backend = 'dds': cyclonedds does not import (pip install \"gimbalctl[ros2]\")"
        )
    if kind not in ("rclpy", "dds"):
        raise InputError(f"ros2.backend: {kind!r} is not one of 'auto', 'rclpy', 'dds'")
    return kind


def make_backend(settings: Ros2Config, kind: str | None = None) -> Backend:
    """A new backend of ``kind`` (default: :func:`choose` of ``settings.backend``), its
    DDS participant created (so a bad domain fails before anything moves)."""
    chosen = choose(kind or settings.backend)
    if chosen == "rclpy":
        from gimbalctl.ros2.rclpy_backend import RclpyBackend

        return RclpyBackend(settings)
    from gimbalctl.ros2.dds_backend import DdsBackend

    return DdsBackend(settings)
