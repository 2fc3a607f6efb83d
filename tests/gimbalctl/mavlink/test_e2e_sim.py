"""End to end in one process: a pymavlink ground station on UDP 127.0.0.1 drives the device
on the real live control (``Gimbal.live(thread=False)``) of the in-process simulator, on its
virtual clock.

Truth is independent of gimbalctl: the servos' positions are read from the simulator's control
table and turned into angles by docs/conventions.md's formula (tick = 2048 + angle·4096/2π for
config/sim.toml), the camera's attitude from them by SciPy (intrinsic ZYX in REP 103, then
conjugated by the 180° turn about x into FRD), the vehicle's by SciPy from the numbers sent.
The figures (errors, rates, latency) are printed; ``pytest -s`` shows them.
"""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from scipy.spatial.transform import Rotation

import gimbalctl
import simulator
from gimbalctl.control import DEAD_MAN_S
from gimbalctl.errors import GimbalError
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.mavlink import GimbalDevice, MavlinkLink

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"
NAN = math.nan
C = np.diag([1.0, -1.0, -1.0])
HORIZON = mav.GIMBAL_DEVICE_FLAGS_ROLL_LOCK | mav.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
EARTH = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
VEHICLE = mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
KEY = bytes(range(7, 39))


def wxyz(ypr_deg):
    x, y, z, w = Rotation.from_euler("ZYX", ypr_deg, degrees=True).as_quat()
    return [w, x, y, z]


def ypr_of_q(q):
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)


class Harness:
    def __init__(self, settings, key=None):
        self.clock = simulator.VirtualClock()
        self.gimbal = gimbalctl.open(SIM, clock=self.clock)
        self.live = self.gimbal.live(thread=False)
        self.link = MavlinkLink(
            "udpin:127.0.0.1:0",
            system_id=settings.system_id,
            component_id=settings.component_id,
            signing_key=key,
        )
        self.port = self.link.conn.port.getsockname()[1]
        self.device = GimbalDevice(
            self.live,
            self.gimbal.geometry,
            settings,
            servo_ids=self.gimbal.config.servo_ids,
            home=self.gimbal.home_orientation,
            clock=self.clock,
            send=self.link.send,
            model="XM430-W350 gimbal",
        )
        self.loop_fault = None

    def pump(self, seconds, each=None):
        """Serve for ``seconds`` of virtual time, one control cycle per pass."""
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            if each is not None:
                each(self.clock.now())
            for message, peer in self.link.receive_from(0.0):
                if self.device.accepts(message):
                    self.link.accept(peer)
                self.device.handle(message)
            self.device.tick()
            try:
                self.live.step()
            except GimbalError as exc:  # the loop stopped on a fault (a thread would just end)
                self.loop_fault = exc
                self.clock.sleep(0.01)

    def present_joints(self):
        """Joint angles (rad) of the simulator's Present Positions (docs/conventions.md)."""
        ticks = [self.gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]
        return (np.array(ticks, dtype=float) - 2048) * 2 * math.pi / 4096

    def camera_frd(self):
        """The camera relative to the base, FRD, as a SciPy rotation (from the servos)."""
        r = Rotation.from_euler("ZYX", self.present_joints()).as_matrix()
        return Rotation.from_matrix(C @ r @ C)

    def close(self):
        self.live.close()
        self.link.close()
        self.gimbal.close()


@pytest.fixture
def harness():
    made = []

    def make(settings=None, key=None):
        h = Harness(settings or MavlinkConfig(), key=key)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def setpoint(q=(NAN,) * 4, flags=VEHICLE, rates=(NAN, NAN, NAN)):
    return mav.MAVLink_gimbal_device_set_attitude_message(1, 154, flags, list(q), *rates)


def status_of(gcs):
    return gcs.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")[-1]


def test_discovery_and_information(harness, udp_gcs):
    h = harness()
    gcs = udp_gcs(h.port)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    h.pump(0.05)
    gcs.receive(1.5)
    beat = gcs.of_type("HEARTBEAT")[0]
    assert (beat.type, beat.autopilot, beat.get_srcComponent()) == (26, 8, 154)
    gcs.send(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    h.pump(0.02)
    gcs.receive(1.0)
    info = gcs.of_type("GIMBAL_DEVICE_INFORMATION")[0]
    assert (info.vendor_name, info.model_name) == ("gimbalctl", "XM430-W350 gimbal")
    assert math.degrees(info.yaw_max) == pytest.approx(170, abs=1e-4)


@pytest.mark.parametrize(
    "ypr",
    [(0, -30, 0), (45, 0, 0), (0, 0, 10), (45, -30, 10)],
    ids=["30 down", "45 right", "rolled 10", "all three"],
)
def test_attitude_setpoints_reach_the_servos(harness, udp_gcs, ypr):
    h = harness()
    gcs = udp_gcs(h.port)
    h.pump(0.05)
    sent_at = h.clock.now()
    gcs.send(setpoint(wxyz(ypr)))
    commanded_at = None
    while commanded_at is None and h.clock.now() - sent_at < 0.1:
        h.pump(0.01)
        if np.any(h.live.state().velocities != 0):
            commanded_at = h.clock.now()
    h.pump(3.0)
    gcs.receive(1.0)
    reported = ypr_of_q(status_of(gcs).q)
    truth = Rotation.from_euler("ZYX", ypr, degrees=True)
    servo_error = math.degrees((h.camera_frd() * truth.inv()).magnitude())
    status_error = math.degrees(
        (Rotation.from_euler("ZYX", reported, degrees=True) * truth.inv()).magnitude()
    )
    expected_joints = np.radians([-ypr[0], -ypr[1], ypr[2]])  # ZYX joints in REP 103
    expected_ticks = np.round(2048 + expected_joints * 4096 / (2 * math.pi))
    ticks = [h.gimbal.simulator.servo(i).present_position for i in (1, 2, 3)]
    goals = list(h.gimbal.simulator.recorder.goals)
    first = next(g for g in goals if g.t > sent_at and g.position != 2048)
    print(
        f"\n{ypr}: status error {status_error:.3f} deg, servos {servo_error:.3f} deg, "
        f"ticks {ticks} vs {expected_ticks.tolist()}; motion commanded "
        f"{commanded_at - sent_at:.3f} s, first goal tick change {first.t - sent_at:.3f} s "
        "(virtual) after the setpoint"
    )
    assert status_error < 0.5 and servo_error < 0.5
    assert np.abs(np.array(ticks) - expected_ticks).max() <= 6  # 0.5° is 5.7 ticks
    assert commanded_at - sent_at <= 0.011  # the next control cycle (100 Hz)
    assert first.t - sent_at <= 0.06  # a jerk-limited start moves a tick within 4-5 cycles


def test_rates_turn_and_stop_on_the_dead_man(harness, udp_gcs):
    h = harness()  # rate_timeout_s absent: live control's own dead-man time
    gcs = udp_gcs(h.port)
    h.pump(0.05)
    start = h.clock.now()

    def feed(t):
        if t - start < 1.0 - 1e-9 and round((t - start) * 100) % 2 == 0:  # 50 Hz for 1 s
            gcs.send(setpoint(rates=(NAN, NAN, 0.5)))

    h.pump(0.5, each=feed)
    at_half = math.degrees(-h.present_joints()[0])
    h.pump(0.5, each=feed)
    last_rate = start + 0.98
    turned = math.degrees(-h.present_joints()[0])
    steady_rate = math.radians(turned - at_half) / (h.clock.now() - start - 0.5)
    h.pump(1.0)
    total = math.degrees(-h.present_joints()[0])
    state = h.live.state()
    positions = [(g.t, g.position) for g in h.gimbal.simulator.recorder.goals if g.servo_id == 1]
    moving_until = max(t for (t, p), (_, q) in itertools.pairwise(positions) if p != q)
    dead_man = DEAD_MAN_S
    print(
        f"\nyaw right 0.5 rad/s for 1 s: steady {steady_rate:.4f} rad/s, "
        f"{turned:.2f} deg when the rates stop (ideal 28.65), "
        f"{total:.2f} deg at rest; last goal change {moving_until - last_rate:.3f} s after "
        f"the last rate message (dead-man {dead_man} s)"
    )
    assert steady_rate == pytest.approx(0.5, rel=0.02)
    assert 28.65 - 3.0 <= turned <= 28.65  # less the jerk-limited start and the servo's lag
    assert state.mode == "idle" and not state.moving
    # braking starts within the dead-man time; the jerk-limited brake from 0.5 rad/s follows
    assert moving_until - last_rate <= dead_man + 0.2
    assert total - turned <= math.degrees(0.5 * (dead_man + 0.2))


def sweep(points, t):
    """Piecewise-linear value at ``t`` of ``points`` [(t, value), ...]."""
    for (t0, v0), (t1, v1) in itertools.pairwise(points):
        if t0 <= t <= t1:
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    return points[-1][1]


def test_yaw_lock_holds_north_while_the_vehicle_turns(harness, udp_gcs):
    h = harness()
    gcs = udp_gcs(h.port)
    h.pump(0.05)
    yaw_plan = [(0, 0), (1, 0), (3, 60), (4, 60), (7, -30), (9, -30)]
    gcs.send(setpoint(wxyz((0, -20, 0)), flags=HORIZON | EARTH))
    start, errors = h.clock.now(), []
    vehicle = {"r": Rotation.identity()}

    def feed(t):
        k = round((t - start) * 100)
        if k % 2 == 0:  # 50 Hz
            yaw = sweep(yaw_plan, t - start)
            vehicle["r"] = Rotation.from_euler("ZYX", [yaw, 0, 0], degrees=True)
            x, y, z, w = vehicle["r"].as_quat()
            gcs.send(
                mav.MAVLink_autopilot_state_for_gimbal_device_message(
                    1, 154, 0, [w, x, y, z], 0, 0, 0, 0, 0, 0, 0, 0, 0
                )
            )
        if t - start > 0.5:
            earth = vehicle["r"] * h.camera_frd()
            errors.append((t - start, earth.as_euler("ZYX", degrees=True)[0]))

    h.pump(9.0, each=feed)
    worst = max(abs(e) for _, e in errors)
    steady = [abs(e) for t, e in errors if t > 8.0]
    print(
        f"\nyaw lock: worst earth-yaw error {worst:.2f} deg during the sweep, "
        f"{max(steady):.3f} deg steady"
    )
    assert max(steady) < 2.0
    gcs.receive(1.0)
    assert status_of(gcs).flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME


def test_horizon_lock_holds_the_horizon_while_the_vehicle_tilts(harness, udp_gcs):
    h = harness()
    gcs = udp_gcs(h.port)
    h.pump(0.05)
    roll_plan = [(0, 0), (1, 0), (2, 15), (3, 15), (5, -15), (6, -15), (7, 0), (8, 0)]
    pitch_plan = [(0, 0), (1, 0), (2, -15), (3, -15), (5, 15), (6, 15), (7, 0), (8, 0)]
    gcs.send(setpoint(wxyz((0, -30, 0)), flags=HORIZON | VEHICLE))
    start, errors = h.clock.now(), []
    vehicle = {"r": Rotation.identity()}

    def feed(t):
        s = t - start
        if round(s * 100) % 2 == 0:
            ypr = [10.0, sweep(pitch_plan, s), sweep(roll_plan, s)]
            vehicle["r"] = Rotation.from_euler("ZYX", ypr, degrees=True)
            x, y, z, w = vehicle["r"].as_quat()
            gcs.send(
                mav.MAVLink_autopilot_state_for_gimbal_device_message(
                    1, 154, 0, [w, x, y, z], 0, 0, 0, 0, 0, 0, 0, 0, 0
                )
            )
        if s > 0.5:
            _, pitch, roll = (vehicle["r"] * h.camera_frd()).as_euler("ZYX", degrees=True)
            errors.append((s, max(abs(pitch + 30), abs(roll))))

    h.pump(8.0, each=feed)
    worst = max(e for _, e in errors)
    held = [e for s, e in errors if 2.8 < s < 3.0 or 5.8 < s < 6.0 or s > 7.8]
    print(
        f"\nhorizon lock: worst pitch/roll error {worst:.2f} deg during the tilts, "
        f"{max(held):.3f} deg while held"
    )
    assert max(held) < 2.0


def test_status_rate_and_set_message_interval(harness, udp_gcs):
    h = harness()
    gcs = udp_gcs(h.port)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    h.pump(0.1)
    gcs.receive(0.5)
    gcs.received.clear()
    h.pump(5.0, each=lambda t: gcs.receive(0.0))
    rate = len(gcs.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) / 5.0
    gcs.send(mav.MAVLink_command_long_message(1, 154, 511, 0, 285, 20_000, 0, 0, 0, 0, 0))
    h.pump(0.1)
    gcs.receive(0.5)
    gcs.received.clear()
    h.pump(5.0, each=lambda t: gcs.receive(0.0))
    fast = len(gcs.of_type("GIMBAL_DEVICE_ATTITUDE_STATUS")) / 5.0
    print(
        f"\nstatus {rate:.1f} Hz (20 configured), after SET_MESSAGE_INTERVAL {fast:.1f} Hz (20 ms)"
    )
    assert rate == pytest.approx(20, rel=0.1)
    assert fast == pytest.approx(50, rel=0.1)


def test_foreign_systems_and_unsigned_setpoints_move_nothing(harness, udp_gcs):
    h = harness(key=KEY)
    stranger = udp_gcs(h.port, system=42, key=KEY)
    unsigned = udp_gcs(h.port)
    h.pump(0.05)
    before = h.present_joints()
    stranger.send(setpoint(wxyz((45, 0, 0))))
    unsigned.send(setpoint(wxyz((45, 0, 0))))
    h.pump(1.0)
    assert np.array_equal(h.present_joints(), before)
    assert h.device.counters["foreign_system"] == 1 and h.device.counters["bad_data"] == 1
    udp_gcs(h.port, key=KEY).send(setpoint(wxyz((45, 0, 0))))
    h.pump(1.5)
    assert math.degrees(h.present_joints()[0]) == pytest.approx(-45, abs=0.5)


def test_fuzz_on_the_real_loop_no_crash_still_answering(harness, udp_gcs):
    import random

    h = harness()
    gcs = udp_gcs(h.port)
    rng = random.Random(7)
    good = setpoint(wxyz((20, -10, 0))).pack(gcs.mav)
    for i in range(10_000):
        data = bytearray(good)
        if i % 3 == 0:
            data = data[: rng.randrange(1, len(data))]
        elif i % 3 == 1:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        else:
            data = bytearray(rng.randrange(256) for _ in range(rng.randint(1, 280)))
        gcs.send_raw(bytes(data))
        if i % 25 == 0:
            h.pump(0.01)
    h.pump(0.1)
    gcs.receive(0.5)
    gcs.received.clear()
    gcs.send(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    h.pump(0.05)
    gcs.receive(1.0)
    assert gcs.of_type("GIMBAL_DEVICE_INFORMATION")
    assert h.live.state().fault is None and h.device.fault is None
    assert h.device.counters["bad_data"] > 3000


@pytest.mark.parametrize(
    ("inject", "flag"),
    [
        (lambda f: f.overheat(1), mav.GIMBAL_DEVICE_ERROR_FLAGS_MOTOR_ERROR),
        (lambda f: f.set_absent(2), mav.GIMBAL_DEVICE_ERROR_FLAGS_COMMS_ERROR),
    ],
    ids=["overheating", "silent servo"],
)
def test_servo_faults_become_failure_flags_and_the_device_keeps_answering(
    harness, udp_gcs, inject, flag
):
    h = harness()
    gcs = udp_gcs(h.port)
    gcs.send(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    h.pump(0.5)
    gcs.receive(0.5)
    assert status_of(gcs).failure_flags & flag == 0
    inject(h.gimbal.simulator.faults)
    h.pump(1.5)
    gcs.receive(0.5)
    status = status_of(gcs)
    print(f"\nfailure flags 0x{status.failure_flags:x}, device fault: {h.device.fault!r}")
    assert status.failure_flags & flag
    assert not status.failure_flags & mav.GIMBAL_DEVICE_ERROR_FLAGS_SOFTWARE_ERROR
    assert gcs.of_type("HEARTBEAT")[-1].system_status == mav.MAV_STATE_CRITICAL
    gcs.received.clear()
    gcs.send(mav.MAVLink_command_long_message(1, 154, 512, 0, 283, 0, 0, 0, 0, 0, 0))
    h.pump(0.05)
    gcs.receive(1.0)
    assert gcs.of_type("GIMBAL_DEVICE_INFORMATION")
