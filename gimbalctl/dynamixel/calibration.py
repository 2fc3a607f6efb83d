"""Calibration measurements: zero ticks with torque off, and a small guided motion ("jog") per
servo that a person watches to confirm which way it turns.

::

    with Calibrator(port, [ServoSpec(1, "XM430-W350"), ...], baudrate=1_000_000) as cal:
        input("set the camera level and forward by hand, then press Enter")
        zeros = cal.zero_ticks()            # {1: 2082, 2: 2050, 3: 1990}
        moved = cal.jog(1, +64)             # torque on for servo 1 only, +64 ticks and back

On entry the servos are configured as for a move (Extended Position Mode for a multi-turn one;
the EEPROM position limits opened to the whole turn, since the old ones were set from a zero
tick that may be wrong), then torque goes off: the camera can be set by hand. Torque is on only
during :meth:`Calibrator.jog`, for the one servo; on exit every torque is off, and the Min/Max
Position Limit registers are written back: to the ranges of the new config when the caller gave
them (:meth:`Calibrator.set_limits`), else (an interrupted calibration) to the ranges it started
with, so no servo is left open at the whole turn.

Owns :class:`Calibrator` and the jog's defaults. Imports the bus and servos of this wing; must
not import formats, planning, the CLI or the simulator (a simulated port comes in as an object).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gimbalctl.clock import Clock
from gimbalctl.dynamixel.bus import DynamixelBus, ServoSpec
from gimbalctl.errors import GimbalError, InputError, ServoError

__all__ = ["JOG_SPEED_RAD_S", "JOG_TICKS", "Calibrator"]

JOG_TICKS = 64  # the guided motion, ticks (5.6 deg on the X series): visible, small
JOG_SPEED_RAD_S = 0.5  # its Profile Velocity, rad/s (29 deg/s)
_ARRIVED_TICKS = 3  # how close counts as arrived, ticks


class Calibrator:
    """Zero-tick and direction measurements on the servos ``servos`` (IDs and models; their
    tick limits are ignored: the limits are opened to the model's whole range).

    Parameters
    ----------
    port : str or port object
        As for :class:`DynamixelBus`.
    servos : sequence of ServoSpec
        The servos, with ``multi_turn`` for continuous joints.
    baudrate, protocol, latency_ms : int, float, float
        The bus (bps; 1.0/2.0; the adapter's latency timer, ms).
    clock : Clock or None
        For the pauses while a jog runs (default: the port's or the monotonic clock).
    """

    def __init__(
        self,
        port: str | Any,
        servos: Sequence[ServoSpec],
        *,
        baudrate: int,
        protocol: float = 2.0,
        latency_ms: float = 16.0,
        clock: Clock | None = None,
        limits: dict[int, tuple[int, int]] | None = None,
    ) -> None:
        self.limits = dict(limits or {})
        """Servo ID -> (Min, Max) Position Limit written on exit, ticks (see the module)."""
        specs = []
        for s in servos:
            m = s.servo_model
            whole: tuple[int | None, int | None] = (
                (None, None) if s.multi_turn else (m.tick_min, m.tick_max)
            )
            specs.append(
                ServoSpec(
                    s.servo_id,
                    m,
                    *whole,
                    profile_velocity_rad_s=JOG_SPEED_RAD_S if m.velocity_unit_rad_s else 0.0,
                    multi_turn=s.multi_turn,
                )
            )
        self.specs = tuple(specs)
        self._starts: dict[int, int] = {}  # servo ID -> where its last jog started, ticks
        self.bus = DynamixelBus(
            port, specs, baudrate=baudrate, protocol=protocol, latency_ms=latency_ms, clock=clock
        )

    def __enter__(self) -> Calibrator:
        try:
            self.bus.connect()
            self.bus.torque(False)
        except BaseException:
            self.bus.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        # both steps run whatever the other raised (a servo in alarm refuses nothing, but its
        # status reports the alarm): no servo is left open at the whole turn; the first error
        # is raised after them
        first: GimbalError | None = None
        try:
            for step in (lambda: self.bus.torque(False), self._write_limits):
                try:
                    step()
                except GimbalError as err:
                    first = first or err
        finally:
            self.bus.close()
        if first is not None:
            raise first

    def set_limits(self, limits: dict[int, tuple[int, int]]) -> None:
        """The ranges (servo ID -> (min, max) ticks) to leave in the Min/Max Position Limit
        registers on exit: the new config's, once it is written."""
        self.limits.update(limits)

    def _write_limits(self) -> None:
        """Write every servo's range back (each servo tried; the first error raised after)."""
        bus, first = self.bus, None
        for spec in self.specs:
            lo_hi = self.limits.get(spec.servo_id)
            if lo_hi is None or spec.multi_turn or not spec.servo_model.has("max_position_limit"):
                continue
            try:  # opened to the whole turn at entry: Min first keeps min <= max at every step
                bus.write(spec.servo_id, "min_position_limit", lo_hi[0], alert_ok=True)
                bus.write(spec.servo_id, "max_position_limit", lo_hi[1], alert_ok=True)
            except GimbalError as err:
                first = first or err
        if first is not None:
            raise first

    def present(self) -> dict[int, int]:
        """Present Position of every servo, ticks."""
        ticks = self.bus.read_positions().tolist()
        return dict(zip(self.bus.ids, ticks, strict=True))

    def zero_ticks(self) -> dict[int, int]:
        """The present positions as zero ticks: a multi-turn servo's reduced into one turn
        (a continuous joint's zero is only defined modulo a turn)."""
        out = {}
        for spec, tick in zip(self.specs, self.present().values(), strict=True):
            turn = round(spec.servo_model.ticks_per_turn)
            out[spec.servo_id] = tick % turn if spec.multi_turn else tick
        return out

    def jog_ticks(self, servo_id: int, ticks: int = JOG_TICKS) -> int:
        """``+ticks``, or ``-ticks`` when the servo is too close to the top of its range."""
        spec = self._spec(servo_id)
        lo, hi = spec.tick_range
        present = self.present()[servo_id]
        if present + ticks <= hi:
            return ticks
        if present - ticks >= lo:
            return -ticks
        raise InputError(f"servo ID {servo_id}: no room for a {ticks}-tick jog in [{lo}, {hi}]")

    def jog(self, servo_id: int, ticks: int, *, timeout_s: float = 5.0) -> int:
        """Turn servo ``servo_id`` by ``ticks`` (torque on for it alone), hold, and return the
        displacement measured there (ticks); :meth:`jog_back` returns it."""
        self._spec(servo_id)
        bus = self.bus
        start = self.present()[servo_id]
        self._starts[servo_id] = start
        bus.write(servo_id, "goal_position", start)
        bus.write(servo_id, "torque_enable", 1)
        self._wait(servo_id, start + ticks, timeout_s)
        return bus.read(servo_id, "present_position") - start

    def jog_back(self, servo_id: int, *, timeout_s: float = 5.0) -> None:
        """Return servo ``servo_id`` to where its :meth:`jog` started it, then torque off
        (InputError, nothing moved, when that servo was not jogged)."""
        self._spec(servo_id)
        start = self._starts.pop(servo_id, None)
        if start is None:
            raise InputError(f"servo ID {servo_id}: jog_back without a jog: nowhere to go back to")
        try:
            self._wait(servo_id, start, timeout_s)
        finally:
            self.bus.write(servo_id, "torque_enable", 0)

    def _wait(self, servo_id: int, goal: int, timeout_s: float) -> None:
        bus = self.bus
        bus.write(servo_id, "goal_position", goal)
        clock = bus.clock
        deadline = clock.now() + timeout_s
        while True:
            tick = bus.read(servo_id, "present_position")
            if abs(tick - goal) <= _ARRIVED_TICKS:
                return
            if clock.now() >= deadline:
                bus.write(servo_id, "torque_enable", 0)
                raise ServoError(
                    f"jog did not arrive within {timeout_s:g} s (at tick {tick}, goal {goal}): "
                    "is the joint blocked?",
                    servo_id=servo_id,
                )
            clock.sleep(0.02)

    def _spec(self, servo_id: int) -> ServoSpec:
        for s in self.specs:
            if s.servo_id == servo_id:
                return s
        raise InputError(f"servo ID {servo_id} is not being calibrated ({list(self.bus.ids)})")
