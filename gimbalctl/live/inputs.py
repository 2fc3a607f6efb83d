"""Joint rates of an angular velocity, for live control's rate mode.

:func:`joint_rates` turns an angular velocity at given joints into joint rates, scaled down
uniformly (direction kept) so that no joint exceeds its speed limit: a joystick at full
deflection turns at the fastest speed the joints allow. :data:`FRAMES` are the frames an
angular velocity may be given in.

The checks of what a caller hands live control (orientations, angular velocities) live in the
input boundary, :mod:`gimbalctl.rotation.inputs`.

Owns :func:`joint_rates` and :data:`FRAMES`. Imports the planning geometry, kinematics and
Jacobian; no bus, no clock.
"""

from __future__ import annotations

import numpy as np

from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.kinematics import fk
from gimbalctl.rotation.arrays import FloatArray

# re-exported until the control wing imports them directly
from gimbalctl.rotation.inputs import angular_velocity, as_quaternion, as_xyzw

__all__ = ["FRAMES", "angular_velocity", "as_quaternion", "as_xyzw", "joint_rates"]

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
