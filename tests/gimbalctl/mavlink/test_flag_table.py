"""Every GIMBAL_DEVICE_FLAGS lock combination x vehicle attitudes, end to end (issue 26).

A GIMBAL_DEVICE_SET_ATTITUDE with each combination of ROLL_LOCK, PITCH_LOCK and YAW_LOCK (alone
and combined), with neither, YAW_IN_VEHICLE_FRAME or YAW_IN_EARTH_FRAME, is sent as real
MAVLink 2 bytes to the device, which drives the real live control of a gimbal on the
in-process simulator (virtual clock); the vehicle (AUTOPILOT_STATE_FOR_GIMBAL_DEVICE) is
yawed, tilted, or both.

Truth: the simulator's servos (Present Position -> joint angles by docs/conventions.md's tick
formula -> the camera's rotation relative to the base, ZYX from SciPy) and an independent
SciPy computation of the camera's earth orientation, written in MAVLink's own frames
(FRD body, NED earth), not through ``gimbalctl.mavlink.frames`` or ``setpoint``:

- yaw is relative to north with YAW_IN_EARTH_FRAME, or with YAW_LOCK when neither YAW_IN_*
  flag is set (older managers); otherwise relative to the vehicle's heading; setting both
  YAW_IN_* flags is not allowed (the message is refused, nothing moves);
- the *horizon* attitude of the setpoint S is Rz(ψ₀)·S (ψ₀ the vehicle's heading for a
  vehicle-frame yaw, 0 for north); the *follow* attitude is V·S (V·Rz(ψᵥ)⁻¹·S for a north
  yaw): the setpoint taken relative to the vehicle's body;
- roll and pitch both locked: the horizon attitude; neither: the follow attitude; one: the
  ZYX angles yaw and the locked one from the horizon attitude, the other from follow.

The status the device sends back (GIMBAL_DEVICE_ATTITUDE_STATUS) is checked too: its quaternion
is the camera's attitude in the earth frame with yaw relative to north (YAW_IN_EARTH_FRAME in
its flags) or to the vehicle's heading (YAW_IN_VEHICLE_FRAME).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink import GimbalDevice
from gimbalctl.rotation.quaternion import Quaternion

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
F = mav
ROLL, PITCH, YAW = (
    F.GIMBAL_DEVICE_FLAGS_ROLL_LOCK,
    F.GIMBAL_DEVICE_FLAGS_PITCH_LOCK,
    F.GIMBAL_DEVICE_FLAGS_YAW_LOCK,
)
IN_VEHICLE, IN_EARTH = (
    F.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME,
    F.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME,
)
TICKS_PER_RAD = 4096 / (2 * math.pi)
C = Rotation.from_rotvec([math.pi, 0.0, 0.0])  # FRD <-> REP 103 (x kept, y and z flipped)

SETPOINT_FRD = (25.0, -20.0, 8.0)  # yaw right 25°, pitch down 20°, roll right 8° (ZYX, deg)
VEHICLES = {
    "yawed": (50.0, 0.0, 0.0),
    "tilted": (0.0, 12.0, -15.0),
    "yawed_and_tilted": (-70.0, -10.0, 18.0),
}
LOCKS = [sum(c) for n in range(4) for c in itertools.combinations((ROLL, PITCH, YAW), n)]
FRAMES = {"no_frame_flag": 0, "in_vehicle": IN_VEHICLE, "in_earth": IN_EARTH}


def name(flags):
    parts = [n for n, f in (("roll", ROLL), ("pitch", PITCH), ("yaw", YAW)) if flags & f]
    return "+".join(parts) or "no_lock"


def wxyz(rotation):
    x, y, z, w = rotation.as_quat()
    return [float(w), float(x), float(y), float(z)]


def expected_earth(flags, vehicle_ypr, setpoint_ypr):
    """The camera's earth attitude (FRD body -> NED) that ``flags`` ask for, by the rules of
    the module docstring, in SciPy in MAVLink's frames."""
    V = Rotation.from_euler("ZYX", vehicle_ypr, degrees=True)
    S = Rotation.from_euler("ZYX", setpoint_ypr, degrees=True)
    heading = V.as_euler("ZYX", degrees=True)[0]
    north = bool(flags & IN_EARTH) or (not flags & (IN_VEHICLE | IN_EARTH) and bool(flags & YAW))
    Rz = Rotation.from_euler("z", 0.0 if north else heading, degrees=True)
    horizon = Rz * S
    follow = V * Rotation.from_euler("z", -heading, degrees=True) * S if north else V * S
    roll_lock, pitch_lock = bool(flags & ROLL), bool(flags & PITCH)
    if roll_lock and pitch_lock:
        return horizon, north
    if not (roll_lock or pitch_lock):
        return follow, north
    h, f = horizon.as_euler("ZYX"), follow.as_euler("ZYX")
    ypr = [h[0], h[1] if pitch_lock else f[1], h[2] if roll_lock else f[2]]
    return Rotation.from_euler("ZYX", ypr), north


def camera_in_body_frd(g):
    """The camera relative to the vehicle body (FRD), from the simulator's Present Position."""
    ticks = [g.simulator.servo(i).present_position for i in (1, 2, 3)]
    joints = [(t - 2048) / TICKS_PER_RAD for t in ticks]  # zero 2048, direction +1
    return C * Rotation.from_euler("ZYX", joints) * C


class Wire:
    """Real MAVLink 2 bytes: a ground station (system 1) -> the device, and back."""

    def __init__(self):
        self.gcs = mav.MAVLink(None, srcSystem=1, srcComponent=190)
        self.gcs.robust_parsing = True
        self.device_in = mav.MAVLink(None, srcSystem=1, srcComponent=154)
        self.device_out = mav.MAVLink(None, srcSystem=1, srcComponent=154)
        self.received = []

    def to_device(self, message):
        (parsed,) = self.device_in.parse_buffer(message.pack(self.gcs))
        return parsed

    def send(self, message):
        (parsed,) = self.gcs.parse_buffer(message.pack(self.device_out))
        self.received.append(parsed)


@pytest.fixture(scope="module")
def rig():
    """A gimbal (config/sim.toml) on the simulator, in stepped live control, for the table."""
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock())
    live = g.live(thread=False)
    yield g, live
    live.close()
    g.close()


def run_case(rig, flags, vehicle_ypr):
    g, live = rig
    wire = Wire()
    device = GimbalDevice(
        live,
        g.geometry,
        MavlinkConfig(attitude_timeout_s=600.0),
        servo_ids=(1, 2, 3),
        home=Quaternion.identity(),
        clock=g.clock,
        send=wire.send,
    )
    vehicle = Rotation.from_euler("ZYX", vehicle_ypr, degrees=True)
    attitude = mav.MAVLink_autopilot_state_for_gimbal_device_message(
        1, 154, 0, wxyz(vehicle), 0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    setpoint = Rotation.from_euler("ZYX", SETPOINT_FRD, degrees=True)
    nan = float("nan")
    command = mav.MAVLink_gimbal_device_set_attitude_message(
        1, 154, flags, wxyz(setpoint), nan, nan, nan
    )
    device.handle(wire.to_device(attitude))
    device.handle(wire.to_device(command))
    assert live.wait(5.0)
    for _ in range(5):
        live.step()
    return device, wire


@pytest.mark.parametrize("vehicle", list(VEHICLES))
@pytest.mark.parametrize("frame", list(FRAMES))
@pytest.mark.parametrize("locks", LOCKS, ids=name)
def test_every_lock_combination_points_the_camera_where_the_flags_say(rig, locks, frame, vehicle):
    """Catches a lock flag ignored or applied to the wrong angle, a yaw frame rule broken
    (the old-manager YAW_LOCK rule, a frame flag ignored), the vehicle's attitude applied
    the wrong way round, and a status reported in the wrong frame or with the wrong flags."""
    flags = locks | FRAMES[frame]
    vehicle_ypr = VEHICLES[vehicle]
    device, wire = run_case(rig, flags, vehicle_ypr)
    want, north = expected_earth(flags, vehicle_ypr, SETPOINT_FRD)
    V = Rotation.from_euler("ZYX", vehicle_ypr, degrees=True)
    got = V * camera_in_body_frd(rig[0])
    error = math.degrees((got.inv() * want).magnitude())
    assert error < 0.3, f"camera {error:.2f} deg from the orientation the flags ask for"
    # the status a ground station reads back: in the earth frame, yaw to north or heading
    status = device.status()
    (parsed,) = wire.gcs.parse_buffer(status.pack(wire.device_out))
    w, x, y, z = parsed.q
    reported = Rotation.from_quat([x, y, z, w])
    heading = V.as_euler("ZYX", degrees=True)[0]
    frame_of_status = (
        Rotation.identity() if north else Rotation.from_euler("z", -heading, degrees=True)
    )
    assert math.degrees((reported.inv() * frame_of_status * got).magnitude()) < 0.3
    assert bool(parsed.flags & IN_EARTH) == north
    assert bool(parsed.flags & IN_VEHICLE) == (not north)
    for lock in (ROLL, PITCH):
        assert bool(parsed.flags & lock) == bool(flags & lock)
    assert bool(parsed.flags & YAW) == north


@pytest.mark.parametrize("locks", LOCKS, ids=name)
def test_both_yaw_frame_flags_at_once_are_refused_and_nothing_moves(rig, locks):
    """The protocol forbids YAW_IN_VEHICLE_FRAME and YAW_IN_EARTH_FRAME together. Catches a
    device that obeys such a setpoint (with whichever of the two it reads first)."""
    g, live = rig
    before = [g.simulator.servo(i).item_value("Goal Position") for i in (1, 2, 3)]
    flags = locks | IN_VEHICLE | IN_EARTH
    device, _ = run_case_refused(rig, flags)
    assert device.counters["invalid"] == 1
    for _ in range(20):
        live.step()
    assert [g.simulator.servo(i).item_value("Goal Position") for i in (1, 2, 3)] == before


def run_case_refused(rig, flags):
    g, live = rig
    assert live.wait(5.0)
    wire = Wire()
    device = GimbalDevice(
        live,
        g.geometry,
        MavlinkConfig(attitude_timeout_s=600.0),
        servo_ids=(1, 2, 3),
        home=Quaternion.identity(),
        clock=g.clock,
        send=wire.send,
    )
    vehicle = Rotation.from_euler("ZYX", VEHICLES["yawed_and_tilted"], degrees=True)
    device.handle(
        wire.to_device(
            mav.MAVLink_autopilot_state_for_gimbal_device_message(
                1, 154, 0, wxyz(vehicle), 0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
    )
    nan = float("nan")
    device.handle(
        wire.to_device(
            mav.MAVLink_gimbal_device_set_attitude_message(
                1, 154, flags, wxyz(Rotation.from_euler("z", 90, degrees=True)), nan, nan, nan
            )
        )
    )
    return device, wire


def test_the_table_tells_the_flag_rules_apart():
    """The attitudes and the setpoint are chosen so that every rule gives a different
    camera orientation where it should (a table whose cases coincide could not fail):
    follow vs horizon differ on a tilted vehicle, north vs heading on a yawed one, and each
    single lock differs from both."""
    for vehicle in ("tilted", "yawed_and_tilted"):
        ypr = VEHICLES[vehicle]
        results = {
            locks: expected_earth(locks | IN_VEHICLE, ypr, SETPOINT_FRD)[0]
            for locks in (0, ROLL, PITCH, ROLL | PITCH)
        }
        for a, b in itertools.combinations(results.values(), 2):
            assert math.degrees((a.inv() * b).magnitude()) > 3.0
    for vehicle in ("yawed", "yawed_and_tilted"):
        ypr = VEHICLES[vehicle]
        for locks in LOCKS:
            a = expected_earth(locks | IN_VEHICLE, ypr, SETPOINT_FRD)[0]
            b = expected_earth(locks | IN_EARTH, ypr, SETPOINT_FRD)[0]
            assert math.degrees((a.inv() * b).magnitude()) > 3.0
