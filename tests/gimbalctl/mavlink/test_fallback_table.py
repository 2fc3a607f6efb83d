"""A setpoint without a recent vehicle attitude, for every GIMBAL_DEVICE_FLAGS combination
(issue 26: single locks survived mutation): it is followed relative to the base (the
setpoint itself), in the vehicle frame, and ``fallback`` says so exactly when the flags asked
for something that needs the vehicle's attitude: a roll or pitch lock (each alone too), or a
yaw relative to north.

Truth: the MAVLink common message set's GIMBAL_DEVICE_FLAGS (docs/mavlink.md): YAW_IN_EARTH_FRAME
or YAW_IN_VEHICLE_FRAME say the yaw frame; with neither, YAW_LOCK means earth frame.
"""

from __future__ import annotations

import itertools

import pytest
from pymavlink.dialects.v20 import common as mav

from gimbalctl.mavlink.setpoint import resolve
from gimbalctl.rotation.quaternion import Quaternion

LOCKS = {
    "roll": mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK,
    "pitch": mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK,
    "yaw": mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK,
}
FRAMES = {
    "no_frame_flag": 0,
    "in_vehicle": mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
    "in_earth": mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME,
}
COMBOS = [
    combo for n in range(4) for combo in itertools.combinations(LOCKS, n)
]  # every subset of the three locks, the empty one too


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("locks", COMBOS, ids=lambda c: "+".join(c) or "none")
def test_without_a_vehicle_attitude_the_setpoint_is_followed_and_fallback_says_if_locks_were_lost(
    locks, frame
):
    setpoint = Quaternion.from_euler("ZYX", [0.5, -0.3, 0.2])
    flags = FRAMES[frame]
    for name in locks:
        flags |= LOCKS[name]
    earth_yaw = frame == "in_earth" or (frame == "no_frame_flag" and "yaw" in locks)
    needs_vehicle = earth_yaw or "roll" in locks or "pitch" in locks
    r = resolve(setpoint, flags, None)
    assert r.fallback is needs_vehicle
    assert r.flags == mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    assert r.body.angle_to(setpoint) < 1e-12
