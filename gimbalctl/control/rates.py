"""Joint rates of a camera angular velocity, for rate mode.

Owns :func:`joint_rates` and :data:`FRAMES`. Imports numpy, the planning geometry, forward
kinematics and Jacobian; no bus, no clock.
"""

from __future__ import annotations

import numpy as np

from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.kinematics import fk
from gimbalctl.rotation.arrays import FloatArray

__all__ = ["FRAMES", "joint_rates"]

FRAMES = ("camera", "base")
"""The frames an angular velocity may be given in."""


def joint_rates(
    geometry: GimbalGeometry, joints: FloatArray, omega: FloatArray, frame: str
) -> FloatArray:
    """Joint rates (rad/s, (3,)) that turn the camera at ``omega`` (rad/s, (3,)) in ``frame``
    (``"camera"`` or ``"base"``) at ``joints`` (rad), scaled down uniformly to the joints'
    speed limits. At gimbal lock the least-squares rates are used."""
    world = fk(geometry, joints).as_matrix() @ omega if frame == "camera" else omega
    a = axes(geometry, joints)
    if abs(np.linalg.det(a)) > 1e-9:
        rates = np.linalg.solve(a, world)
    else:
        rates = np.linalg.lstsq(a, world, rcond=1e-9)[0]
    scale = float(np.max(np.abs(rates) / geometry.max_speeds))
    return np.asarray(rates / scale if scale > 1.0 else rates, dtype=np.float64)
