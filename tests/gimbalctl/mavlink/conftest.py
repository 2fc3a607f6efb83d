"""Helpers of the MAVLink tests, handed out by fixtures (``--import-mode=importlib``).

- ``FakeLive``: a stand-in for ``Gimbal.live()`` (the LiveControl contract) on a virtual
  clock: joints move toward the goal at their speed limit, rates are integrated through the
  joint axes, a rate's dead-man timeout stops it, health and faults are settable;
- ``Wire``: a ground station's MAVLink 2 encoder/decoder and the device's, so every message
  in a unit test goes through real bytes (pymavlink packs and parses them);
- ``make_device``: a :class:`GimbalDevice` of ``config/sim.toml`` on a FakeLive and a Wire;
- ``LiveServer``: the built-in simulator on the wall clock, live control in its thread and the
  device (built-in manager on) served in another on UDP 127.0.0.1, for the real clients'
  tests (MAVSDK, MAVProxy); truth from its servo ticks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

import simulator
from gimbalctl.dynamixel.health import ServoHealth
from gimbalctl.formats.config import load_config
from gimbalctl.formats.mavlinkconfig import MavlinkConfig
from gimbalctl.gimbal import geometry_from_config
from gimbalctl.mavlink import GimbalDevice
from gimbalctl.planning.jacobian import axes
from gimbalctl.planning.kinematics import fk
from gimbalctl.rotation.quaternion import Quaternion

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"


@dataclass(frozen=True)
class FakeState:
    t: float
    joints: np.ndarray
    velocities: np.ndarray
    goal: np.ndarray
    orientation: Quaternion
    moving: bool
    mode: str
    at_limit: tuple[bool, bool, bool]
    health: dict[int, ServoHealth]
    fault: str | None


@dataclass
class FakeLive:
    geometry: object
    clock: object
    servo_ids: tuple[int, ...]
    joints: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocities: np.ndarray = field(default_factory=lambda: np.zeros(3))
    goal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mode: str = "idle"
    rate: np.ndarray | None = None
    rate_deadline: float = math.inf
    fault: str | None = None
    raise_next: Exception | None = None
    calls: list = field(default_factory=list)
    closed: bool = False

    def __post_init__(self):
        self.health = {sid: ServoHealth(sid, 0, (), 40.0, 12.0) for sid in self.servo_ids}

    def _check(self):
        if self.raise_next is not None:
            exc, self.raise_next = self.raise_next, None
            raise exc

    def set_target(self, orientation, *, degrees=False):
        self._check()
        self.calls.append(("set_target", orientation))

    def set_joint_target(self, joints_rad):
        self._check()
        self.calls.append(("set_joint_target", np.array(joints_rad, dtype=float)))
        self.goal, self.mode, self.rate = np.array(joints_rad, dtype=float), "target", None

    def set_rate(self, angular_velocity, *, frame="camera", degrees=False, timeout_s=None):
        self._check()
        omega = np.array(angular_velocity, dtype=float)
        self.calls.append(("set_rate", omega, frame, timeout_s))
        assert frame == "base"
        self.rate, self.mode = omega, "rate"
        self.rate_deadline = self.clock.now() + (timeout_s if timeout_s is not None else 0.5)

    def stop(self):
        self.calls.append(("stop",))
        self.goal, self.mode, self.rate = self.joints.copy(), "stopping", None

    def state(self):
        self._check()
        lower, upper = self.geometry.lower, self.geometry.upper
        at_limit = tuple(
            bool(j <= lo + 1e-9 or j >= hi - 1e-9)
            for j, lo, hi in zip(self.joints, lower, upper, strict=True)
        )
        return FakeState(
            self.clock.now(),
            self.joints.copy(),
            self.velocities.copy(),
            self.goal.copy(),
            fk(self.geometry, self.joints),
            bool(np.any(self.velocities)),
            self.mode,
            at_limit,
            dict(self.health),
            self.fault,
        )

    def step(self, dt=0.01):
        """One control cycle of dt s: advance the clock, move the joints."""
        self.clock.sleep(dt)
        speeds = self.geometry.max_speeds
        if self.mode == "rate" and self.rate is not None:
            if self.clock.now() > self.rate_deadline:
                self.stop()
            else:
                qdot = np.linalg.solve(axes(self.geometry, self.joints), self.rate)
                qdot = np.clip(qdot, -speeds, speeds)
                new = np.clip(self.joints + qdot * dt, self.geometry.lower, self.geometry.upper)
                self.velocities, self.joints = (new - self.joints) / dt, new
                self.goal = self.joints.copy()
                return
        step = np.clip(self.goal - self.joints, -speeds * dt, speeds * dt)
        self.velocities, self.joints = step / dt, self.joints + step

    def close(self):
        self.closed = True


class Wire:
    """Real MAVLink 2 bytes between a ground station (system ``gcs_system``) and the device."""

    def __init__(self, gcs_system=1, gcs_component=190, device=(1, 154), key=None):
        self.gcs = mav.MAVLink(None, srcSystem=gcs_system, srcComponent=gcs_component)
        self.gcs.robust_parsing = True
        self.device_out = mav.MAVLink(None, srcSystem=device[0], srcComponent=device[1])
        self.device_in = mav.MAVLink(None, srcSystem=device[0], srcComponent=device[1])
        self.device_in.robust_parsing = True
        if key is not None:
            for m in (self.gcs, self.device_out, self.device_in):
                m.signing.secret_key = key
            self.gcs.signing.sign_outgoing = self.device_out.signing.sign_outgoing = True
        self.received = []

    def to_device(self, message, mav_from=None):
        """``message`` packed by the ground station and parsed by the device's parser."""
        sender = mav_from or self.gcs
        buf = message.pack(sender)
        sender.seq = (sender.seq + 1) % 256
        out = self.device_in.parse_buffer(buf)
        assert out and len(out) == 1
        return out[0]

    def send(self, message):
        """The device's ``send``: packed as the device, parsed by the ground station."""
        buf = message.pack(self.device_out)
        self.device_out.seq = (self.device_out.seq + 1) % 256
        out = self.gcs.parse_buffer(buf)
        assert out and len(out) == 1 and out[0].get_type() != "BAD_DATA", out
        self.received.append(out[0])

    def of_type(self, kind):
        return [m for m in self.received if m.get_type() == kind]


@dataclass
class Rig:
    device: GimbalDevice
    live: FakeLive
    wire: Wire
    clock: object
    geometry: object

    def deliver(self, message, mav_from=None):
        self.device.handle(self.wire.to_device(message, mav_from))

    def run(self, seconds, dt=0.01, each=None):
        """Step live control and tick the device for ``seconds`` s of virtual time."""
        for _ in range(round(seconds / dt)):
            if each is not None:
                each(self.clock.now())
            self.live.step(dt)
            self.device.tick()


@pytest.fixture
def make_rig():
    def make(settings=None, *, gcs_system=1, key=None):
        config = load_config(SIM, env={})
        geometry = geometry_from_config(config)
        clock = simulator.VirtualClock()
        live = FakeLive(geometry, clock, config.servo_ids)
        settings = settings or MavlinkConfig()
        wire = Wire(
            gcs_system=gcs_system, device=(settings.system_id, settings.component_id), key=key
        )
        device = GimbalDevice(
            live,
            geometry,
            settings,
            servo_ids=config.servo_ids,
            home=Quaternion.identity(),
            clock=clock,
            send=wire.send,
            model="XM430-W350 gimbal",
            version="0.1.0",
        )
        return Rig(device, live, wire, clock, geometry)

    return make


KEY = bytes(range(1, 33))  # the signing key of the UDP tests


def linked(rig, settings=None, key=None, state=None):
    """A MavlinkLink on an ephemeral port of 127.0.0.1 feeding ``rig.device`` (its ``send``
    rewired to the link), signed with ``key`` and persisting to ``state`` when given; returns
    (link, port). The caller closes the link."""
    from gimbalctl.mavlink import MavlinkLink

    settings = settings or rig.device.settings
    link = MavlinkLink(
        "udpin:127.0.0.1:0",
        system_id=settings.system_id,
        component_id=settings.component_id,
        signing_key=key,
        signing_state=state,
    )
    rig.device.send = link.send
    return link, link.conn.port.getsockname()[1]


def pump(rig, link, seconds, dt=0.01):
    """Serve ``rig.device`` on ``link`` for ``seconds`` of the rig's virtual clock in steps of
    ``dt`` s, as :func:`gimbalctl.mavlink.serve` does (accept the peer, handle, tick), the link
    polled without waiting (a loopback datagram is queued before ``sendto`` returns)."""
    for _ in range(round(seconds / dt)):
        for message, peer in link.receive_from(0.0):
            if rig.device.accepts(message):
                link.accept(peer)
            rig.device.handle(message)
        rig.device.tick()
        rig.live.step(dt)


class UdpGcs:
    """A pymavlink ground station on a UDP socket of 127.0.0.1, talking to ``port``.

    ``send`` packs with its own MAVLink 2 encoder (signed when ``key`` is given); ``receive``
    parses what arrives within a bounded wait."""

    def __init__(self, port, *, system=1, component=190, key=None, timestamp=None):
        import socket
        import time

        from gimbalctl.mavlink.transport import signing_timestamp

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.addr = ("127.0.0.1", port)
        self.mav = mav.MAVLink(None, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = (
                signing_timestamp(time.time()) if timestamp is None else timestamp
            )
        self.received = []

    def send(self, message):
        buf = message.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, self.addr)

    def send_raw(self, data):
        self.sock.sendto(data, self.addr)

    def receive(self, timeout=0.0):
        """Every message that arrived (waiting at most ``timeout`` s for the first)."""
        import select

        out = []
        if select.select([self.sock], [], [], timeout)[0]:
            while True:
                try:
                    data, _ = self.sock.recvfrom(65536)
                except BlockingIOError:
                    break
                out += self.mav.parse_buffer(data) or []
        self.received += out
        return out

    def of_type(self, kind):
        return [m for m in self.received if m.get_type() == kind]

    def close(self):
        self.sock.close()


@pytest.fixture
def udp_gcs():
    made = []

    def make(port, **kwargs):
        gcs = UdpGcs(port, **kwargs)
        made.append(gcs)
        return gcs

    yield make
    for gcs in made:
        gcs.close()


TICK_DEG = 360 / 4096


SERVERS: list = []  # the LiveServers open now (their state goes into a wait's failure)


def wait_until(predicate, timeout, what, poll=0.02):
    """Poll ``predicate`` until it is truthy (returns it) or fail after ``timeout`` s, saying
    what the open LiveServers' live control and device looked like."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    pytest.fail(f"{what}: not within {timeout} s; " + "; ".join(s.describe() for s in SERVERS))


class LiveServer:
    """config/sim.toml on the wall clock, served as a MAVLink gimbal with its own manager."""

    def __init__(self, settings=None):
        import threading

        import gimbalctl
        from gimbalctl.mavlink import MavlinkLink, serve

        self.gimbal = gimbalctl.open(SIM)
        self.live = self.gimbal.live(thread=True)
        self.settings = settings or MavlinkConfig(manager=True, accept_system_ids=(1, 245, 255))
        self.link = MavlinkLink("udpin:127.0.0.1:0", system_id=1, component_id=154)
        self.port = self.link.conn.port.getsockname()[1]
        self.device = GimbalDevice(
            self.live,
            self.gimbal.geometry,
            self.settings,
            servo_ids=self.gimbal.config.servo_ids,
            home=self.gimbal.home_orientation,
            clock=self.gimbal.clock,
            send=self.link.send,
            model="XM430-W350 gimbal",
        )
        self.stop = threading.Event()
        self.server = threading.Thread(
            target=serve,
            args=(self.device, self.link, self.gimbal.clock),
            kwargs={"should_stop": self.stop.is_set},
        )
        self.server.start()
        SERVERS.append(self)

    def frd_deg(self):
        """(roll, pitch, yaw) deg in FRD from the simulator's present positions
        (docs/conventions.md: tick = 2048 + angle·4096/2π; the ZYX joints in REP 103 are
        yaw = -j1, pitch = -j2, roll = j3 in FRD)."""
        sim = self.gimbal.simulator
        j = [(sim.servo(i).present_position - 2048) * TICK_DEG for i in (1, 2, 3)]
        return (j[2], -j[1], -j[0])

    def arrived(self, frd_deg, tol_deg=0.01):
        """True once live control has finished the move to ``frd_deg`` (roll, pitch, yaw deg,
        FRD): its commanded goal is that pose, it reports the motion over and settled, and
        the servos then stay still (:meth:`at_rest`). The servos' stillness alone is not
        enough: a control thread stalled mid-move under load leaves them still short of
        the goal (the simulator stops at the last Goal Position written)."""
        st = self.live.state()
        j = [math.degrees(a) for a in st.goal]
        goal = (j[2], -j[1], -j[0])  # the ZYX joints as FRD, as in frd_deg
        if st.moving or max(abs(a - b) for a, b in zip(goal, frd_deg, strict=True)) > tol_deg:
            return False
        return self.at_rest()

    def yaw_turn(self, t0, t1):
        """The FRD yaw rate (deg/s) that live control commanded between ``time.monotonic``
        times ``t0`` and ``t1``, per control period: the change of the Goal Positions the
        simulator received for the yaw servo (ID 1; FRD yaw = -joint 1) over the number of
        Sync Writes. It is the wall-clock rate while the host keeps 100 Hz; on a host too
        loaded for that, the cycle steps one period per cycle however late it runs, and
        wall-clock time no longer measures what MAVLink asked for. Also returns the time of
        the last change of that goal (the turn still going on at ``t1``, or not)."""
        writes = [g for g in self.gimbal.simulator.recorder.goals if g.servo_id == 1]
        window = [g for g in writes if t0 <= g.t <= t1]
        changes = [b.t for a, b in itertools.pairwise(window) if a.position != b.position]
        turned = -(window[-1].position - window[0].position) * TICK_DEG
        rate = turned / ((len(window) - 1) * self.live.cycle.period)
        return rate, max(changes, default=-math.inf)

    def at_rest(self, seconds=0.3):
        """True once no servo has moved more than one tick for ``seconds`` s (polls
        meanwhile; one tick of dither at a target, seen under heavy load, is rest)."""
        import time

        first, start = self.frd_deg(), time.monotonic()
        while time.monotonic() - start < seconds:
            if max(abs(a - b) for a, b in zip(self.frd_deg(), first, strict=True)) > TICK_DEG:
                return False
            time.sleep(0.02)
        return True

    def describe(self):
        """One line: live control's mode, fault and cycle count, the device's counters, the
        threads of this process."""
        import threading

        try:
            st = self.live.state()
            live = f"mode {st.mode}, fault {st.fault}, {st.cycles} cycles"
        except Exception as exc:  # the loop's fault, raised
            live = f"live control raised {exc!r}"
        threads = [t.name for t in threading.enumerate()]
        pose = ", ".join(f"{a:.2f}" for a in self.frd_deg())
        return (
            f"{live}; FRD ({pose}) deg; device {dict(self.device.counters)}, fault "
            f"{self.device.fault!r}; threads {threads}"
        )

    def close(self):
        SERVERS.remove(self)
        self.stop.set()
        self.server.join(5)
        self.live.close()
        self.link.close()
        self.gimbal.close()


@pytest.fixture(scope="session")
def clients_kit():
    """``LiveServer`` and ``wait_until`` for the real clients' tests."""
    from types import SimpleNamespace

    return SimpleNamespace(LiveServer=LiveServer, wait_until=wait_until)
