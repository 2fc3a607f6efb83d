"""Continuous (multi-turn) joints in calibration, over the whole Extended Position range
(issue 26): a servo resting in any half turn, at negative turns, at the range's ends.

Truth: docs/dynamixel.md §3.1 (the e-Manual): in Extended Position Mode (Operating Mode 4)
Present Position is a signed multi-turn count within ±1,048,575 ticks, 4,096 ticks a turn; the
simulator's servos (their control table and where their motor is) through the real
dynamixel-sdk; a continuous joint's zero tick is only defined modulo a turn, so the zero the
calibration measures is the rest tick reduced into [0, 4096) (Python's floor modulo, which is
the mathematical one also for negative ticks).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gimbalctl
import simulator
from gimbalctl.dynamixel.bus import ServoSpec
from gimbalctl.dynamixel.calibration import JOG_TICKS, Calibrator
from gimbalctl.formats.configedit import edit_config

XM = "XM430-W350"
TURN = 4096
LIMIT = 1_048_575  # Extended Position Mode's Goal Position range, ticks (±)
TORQUE_ENABLE = 64
SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"

# every half turn of the range is reachable; the ends and the turn boundaries explicitly
REST = st.one_of(
    st.integers(-LIMIT, LIMIT),
    st.sampled_from([-LIMIT, -LIMIT + 1, LIMIT - 1, LIMIT, -1, 0, 1, TURN - 1, TURN, -TURN]),
    st.builds(
        lambda k, r: k * TURN + r,
        st.integers(-255, 255),
        st.sampled_from([0, 2047, 2048, 2049, 4095]),
    ),
).filter(lambda p: -LIMIT <= p <= LIMIT)


def calibrator_at(rest: int, *, multi_turn: bool = True):
    """A Calibrator of one XM430 resting (moved by hand) at motor tick ``rest``."""
    sim = simulator.SimulatedBus({1: XM}, baudrate=1_000_000, positions={1: rest})
    port = simulator.InProcessPort(sim)
    spec = ServoSpec(1, XM, multi_turn=multi_turn)
    return sim, Calibrator(port, [spec], baudrate=1_000_000, latency_ms=1, clock=sim.clock)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(REST)
def test_the_zero_tick_of_a_multi_turn_servo_is_its_rest_reduced_into_one_turn(rest):
    """Catches a zero that keeps the turn count, reduces with C's remainder (negative for a
    negative turn), rounds to the nearest turn (a rest in the upper half turn then gives a
    negative zero), or reads Present Position unsigned."""
    sim, cal = calibrator_at(rest)
    with cal:
        assert sim.servo(1).item_value("Operating Mode") == 4
        assert cal.present() == {1: rest}
        zero = cal.zero_ticks()[1]
        assert 0 <= zero < TURN
        assert (rest - zero) % TURN == 0
        assert zero == rest - TURN * math.floor(rest / TURN)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(REST)
def test_the_jog_of_a_multi_turn_servo_turns_and_comes_back_anywhere_in_the_range(rest):
    """+64 ticks unless that would pass +1,048,575 (then -64), measured by the servo, then
    back to the rest and torque off. Catches a jog sized against one turn's ticks (refused or
    reversed beyond tick 4095 or below 0), a displacement measured against the reduced zero,
    and a jog back that stops a turn away."""
    sim, cal = calibrator_at(rest)
    servo = sim.servo(1)
    with cal:
        ticks = cal.jog_ticks(1)
        assert ticks == (JOG_TICKS if rest + JOG_TICKS <= LIMIT else -JOG_TICKS)
        moved = cal.jog(1, ticks)
        assert abs(moved - ticks) <= 3
        assert abs(servo.present_position - (rest + ticks)) <= 3
        assert servo.read(TORQUE_ENABLE, 1) == 1
        cal.jog_back(1)
        assert abs(servo.present_position - rest) <= 3
        assert servo.read(TORQUE_ENABLE, 1) == 0


@pytest.mark.parametrize("rest", [0, 100, 4095, 2047, 2049])
def test_a_single_turn_servo_keeps_its_rest_tick_as_its_zero(rest):
    """The other side of the rule: a servo in Position Mode reports one turn, and its zero is
    the rest tick itself (no reduction). Catches the reduction applied to every servo."""
    sim, cal = calibrator_at(rest, multi_turn=False)
    with cal:
        assert sim.servo(1).item_value("Operating Mode") == 3
        assert cal.zero_ticks() == {1: rest}


def slip_ring_config(tmp_path: Path) -> Path:
    """config/sim.toml with yaw continuous (a slip ring), as a user's file to calibrate."""
    text = SIM.read_text(encoding="utf-8")
    text = text.replace("continuous = false", "continuous = true", 1)
    assert text.count("continuous = true") == 1
    path = tmp_path / "slip.toml"
    path.write_text(text, encoding="utf-8")
    return path


def calibrate_and_move(tmp_path: Path, rest: int) -> tuple[int, int]:
    """Calibrate a slip-ring gimbal whose yaw servo rests at ``rest`` (the others at 2048),
    write the zeros to the config, open the gimbal from that file and move yaw +30°: (the
    zero written, the yaw servo's Present Position after the move)."""
    path = slip_ring_config(tmp_path)
    g = gimbalctl.open(path, clock=simulator.VirtualClock(), connect=False)
    sim = g.simulator
    yaw = sim.servo(1)
    sim.detach(yaw)
    sim.attach(XM, 1, baudrate=1_000_000, position=rest)
    with g.calibrator() as cal:
        zeros = cal.zero_ticks()
    g.close()
    edit_config(path, joints={"yaw": {"zero_tick": zeros[1]}})
    with gimbalctl.open(path, clock=simulator.VirtualClock(), connect=False) as g2:
        g2.simulator.detach(g2.simulator.servo(1))
        g2.simulator.attach(XM, 1, baudrate=1_000_000, position=rest)
        g2.connect()
        assert g2.joints()[0] == pytest.approx(2 * math.pi * round((rest - zeros[1]) / TURN))
        g2.move_to((30.0, 0.0, 0.0), degrees=True)
        return zeros[1], g2.simulator.servo(1).present_position


def expected_after_30_deg(rest: int) -> int:
    return rest + round(math.radians(30.0) * TURN / (2 * math.pi))


@pytest.mark.parametrize("rest", [2048, 2048 + 3 * TURN, 2048 - 5 * TURN, 1990 - 2 * TURN])
def test_a_slip_ring_yaw_calibrated_near_mid_turn_moves_from_where_it_rests(tmp_path, rest):
    """End to end (Calibrator -> config file -> a new gimbal on it): after calibration the
    joint reads a whole number of turns, and +30° moves the servo 341 ticks from its rest
    (the shortest way), whatever turn it rests in. Catches a reduced zero that a move then
    unwinds (the servo travelling whole turns back towards tick 0)."""
    zero, after = calibrate_and_move(tmp_path, rest)
    assert zero == rest % TURN
    assert abs(after - expected_after_30_deg(rest)) <= 2


@pytest.mark.parametrize("rest", [500, 3500, 4095 + 7 * TURN, -1, 100 - 9 * TURN])
def test_a_slip_ring_yaw_calibrated_in_any_half_turn_moves_from_where_it_rests(tmp_path, rest):
    """As above, for a rest in the lower or upper quarter of a turn (negative turns too)."""
    zero, after = calibrate_and_move(tmp_path, rest)
    assert zero == rest % TURN
    assert abs(after - expected_after_30_deg(rest)) <= 2


class CountingClock:
    """The simulator's clock, counting the sleeps taken on it."""

    def __init__(self, clock):
        self.clock, self.sleeps = clock, 0

    def now(self):
        return self.clock.now()

    def sleep(self, seconds):
        self.sleeps += 1
        self.clock.sleep(seconds)


@pytest.mark.parametrize("rest", [2048, -3 * TURN + 100])
def test_a_jog_that_cannot_arrive_times_out_on_the_given_clock_naming_the_servo(rest):
    """The servo held to 0.229 rev/min (Profile Velocity 1, poked after connect) cannot turn
    400 ticks in the default 5 s: ServoError naming servo 1 after 5 s on the clock handed to
    the Calibrator, torque off. Catches the clock not handed to the bus, another timeout, a
    torque left on, or the error without its servo."""
    sim = simulator.SimulatedBus({1: XM}, baudrate=1_000_000, positions={1: rest})
    clock = CountingClock(sim.clock)
    port = simulator.InProcessPort(sim)
    spec = ServoSpec(1, XM, multi_turn=True)
    with Calibrator(port, [spec], baudrate=1_000_000, latency_ms=1, clock=clock) as cal:
        sim.servo(1).poke(112, 4, 1)
        t0 = sim.clock.now()
        with pytest.raises(gimbalctl.ServoError, match="within 5 s") as info:
            cal.jog(1, 400)
        assert info.value.servo_id == 1
        assert 5.0 <= sim.clock.now() - t0 < 5.1
        assert clock.sleeps > 100
        assert sim.servo(1).read(TORQUE_ENABLE, 1) == 0


def test_a_jog_of_a_servo_not_being_calibrated_is_refused_naming_it():
    _, cal = calibrator_at(2048)
    with cal, pytest.raises(gimbalctl.InputError, match=r"servo ID 9 is not being calibrated"):
        cal.jog(9, 64)


def test_a_jog_as_wide_as_the_room_below_turns_back_and_a_wider_one_is_refused():
    """A single-turn servo at 3000 in [0, 4095]: a 3000-tick jog has no room above but just
    enough below (to tick 0), so it turns back; from 2048 neither way has room: InputError
    naming the servo, the jog and the range."""
    _, cal = calibrator_at(3000, multi_turn=False)
    with cal:
        assert cal.jog_ticks(1, 3000) == -3000
    _, cal = calibrator_at(2048, multi_turn=False)
    with (
        cal,
        pytest.raises(
            gimbalctl.InputError, match=r"servo ID 1: no room for a 3000-tick jog in \[0, 4095\]"
        ),
    ):
        cal.jog_ticks(1, 3000)


def test_a_protocol_1_servo_is_calibrated_over_protocol_1():
    """An AX-12A (Protocol 1.0, 1024 ticks over 300°) at rest at 700: zero 700, and a jog that
    turns it. Catches the protocol not handed to the bus (Protocol 2.0 packets: no reply)."""
    sim = simulator.SimulatedBus(
        {1: "AX-12A"}, baudrate=1_000_000, protocol=1.0, positions={1: 700}
    )
    port = simulator.InProcessPort(sim)
    spec = ServoSpec(1, "AX-12A")
    with Calibrator(
        port, [spec], baudrate=1_000_000, protocol=1.0, latency_ms=1, clock=sim.clock
    ) as cal:
        assert cal.zero_ticks() == {1: 700}
        assert abs(cal.jog(1, 20) - 20) <= 3
        cal.jog_back(1)
