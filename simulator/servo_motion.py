"""An emulated servo's motion: the profile it follows, evaluated at bus time, and every way a goal
starts a new one (Goal Position, Goal Velocity, step moves, AX-12A Moving Speed).

Holds the hot path of every controller cycle: :meth:`ServoMotion.write_goal` (a Sync Write of
Goal Position, re-planned inline) and :meth:`ServoMotion.present_position_bytes` (a Sync Read
of Present Position, evaluated inline); see simulator/README.md, Speed, before changing them.

Owns: :class:`ServoMotion`, a part of :class:`simulator.servo.EmulatedServo` (a mixin without
state of its own; the servo holds every slot). Must not import the servo, the bus or anything
above them: it imports only the shared numbers and the profile maths.
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

from simulator import profile as prof
from simulator.registers import (
    AX_SPEED_UNIT,
    LIMIT,
    OK,
    ONE_TURN,
    POSITION_MODES,
    RANGE,
)

__all__ = ["ServoMotion"]

# Struct layouts are module-local, never imported: Python 3.11 compiles a method call on an
# imported name (I32.pack) without LOAD_METHOD, which costs ~80 ns per call on the hot path.
_I32 = struct.Struct("<i")  # a 4-byte signed register
# from address 10: Drive Mode, Operating Mode, Homing Offset (20), Velocity Limit (44), Torque
# Enable (64), Profile Acceleration (108), Profile Velocity (112): what a new goal depends on
_GOAL_REGS = struct.Struct("<BB8xi20xI16xB43xII")
# the same and Max / Min Position Limit (48, 52): what a goal write checks too
_GOAL_WRITE_REGS = struct.Struct("<BB8xi20xIii8xB43xII")


if TYPE_CHECKING:
    from simulator.servo_state import ServoState
else:
    ServoState = object  # typing only: the servo's slots and the other parts' methods


class ServoMotion(ServoState):
    """Motion of :class:`simulator.servo.EmulatedServo` (ticks, with times in ms inside)."""

    __slots__ = ()

    def _dir(self) -> int:
        return -1 if self.is_x and self.mem[10] & 1 else 1

    def _offset(self) -> int:
        """Homing Offset in effect: in Position Control Mode only -1024..1024 count, any other
        value is ignored (e-Manual, Homing Offset note)."""
        if not self.is_x:
            return 0
        off = _I32.unpack_from(self.mem, 20)[0]
        if self.mem[11] == 3 and not -1024 <= off <= 1024:
            return 0
        return off

    def _eval(self) -> None:
        t = self.t
        if self._cache_t == t:
            return
        profile = self._profile
        t_ms = t * 1000.0
        if t_ms >= profile.t_end:  # arrived (the common case between goals)
            self._pos, self._vel, self._done = profile.goal, 0.0, True
            self._step_goal = None
        else:
            # inside the first segment (the common case mid-move): Profile.at's sums, inline
            tau = t_ms - profile.t0
            dur, v0, a = profile.segments[0]
            if 0.0 < tau < dur:
                self._pos = profile.p0 + v0 * tau + 0.5 * a * tau * tau
                self._vel = v0 + a * tau
                self._done = False
            else:
                self._pos, self._vel, self._done = profile.at(t_ms)
        self._cache_t = t

    def _freeze(self) -> None:
        """Stop the motor where it is now (torque off, watchdog, mode change)."""
        self._eval()
        self._m = self._pos
        self._profile = prof.still(self.t * 1000.0, self._pos)
        self._step_goal = None
        self._cache_t = -1.0

    def _torque_off(self) -> None:
        if self.mem[self._torque_addr]:
            self._freeze()
            self.mem[self._torque_addr] = 0

    def _present_from_phys(self, m: float) -> float:
        return self._dir() * m + self._offset()

    def _reset_turn(self, *, always: bool = False) -> None:
        """Reduce Present Position (without Homing Offset) into one rotation [0, 4096): in
        Position Control Mode, or in every mode (``always``: at reboot / power-on, when the
        multi-turn count is lost; e-Manual, Operating Mode note)."""
        if not self.is_x or (self.mem[11] != 3 and not always):
            return
        self._freeze()
        raw = self._dir() * self._m
        self._m = self._dir() * (raw % ONE_TURN)
        self._profile = prof.still(self.t * 1000.0, self._m)
        self._cache_t = -1.0

    def present_position_bytes(self) -> bytes:
        """``bus_read(132, 4)``'s data on an X servo (never an error): Present Position at the
        last sync time, also stored in ``mem`` (the Sync Read hot path, without the checks;
        the profile evaluated inline as in :meth:`_eval`, without storing the evaluation)."""
        t = self.t
        if self._cache_t == t:
            pos = self._pos
        else:
            profile = self._profile
            t_ms = t * 1000.0
            if t_ms >= profile.t_end:
                pos = profile.goal
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    pos = profile.p0 + v * tau + 0.5 * a * tau * tau
                else:
                    pos = profile.at(t_ms)[0]
        mem = self.mem
        off = _I32.unpack_from(mem, 20)[0]
        if off and mem[11] == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        data = _I32.pack(round((-pos if mem[10] & 1 else pos) + off))
        mem[132:136] = data
        return data

    def write_goal(self, value: int) -> int:
        """The hot path: a 4-byte WRITE of Goal Position (same rules as the general path;
        the caller reports the accepted goal to ``on_goal``). Every Sync Write re-plans each
        servo here, so the common re-plan (torque on, a position mode, velocity-based
        rectangular profile: Profile Velocity set, Profile Acceleration 0) is done inline, as
        :meth:`_goal_position` would do it: one register unpack, the profile evaluated as in
        :meth:`_eval` without storing the evaluation."""
        if self.watchdog_tripped:
            return RANGE
        mem = self.mem
        (drive, mode, off, vlimit, pmax, pmin, torque, areg,
         vreg) = _GOAL_WRITE_REGS.unpack_from(mem, 10)
        if mode == 3:
            if not pmin <= value <= pmax:
                if self.goal_limit != "clamp":
                    return LIMIT
                value = pmin if value < pmin else pmax
        elif not -1048575 <= value <= 1048575:
            return RANGE
        _I32.pack_into(mem, 116, value)
        if not torque or areg or not vreg or drive & 0x04 or mode not in POSITION_MODES:
            if not torque and drive & 0x08:
                mem[64] = 1
                self._freeze()
            self._goal_position(value)  # the general re-plan
            return OK
        t = self.t
        t_ms = t * 1000.0
        if self._cache_t == t:
            p0 = self._pos
        else:
            profile = self._profile
            if t_ms >= profile.t_end:
                p0 = profile.goal
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    p0 = profile.p0 + v * tau + 0.5 * a * tau * tau
                else:
                    p0 = profile.at(t_ms)[0]
        if off and mode == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        goal = -(value - off) if drive & 1 else value - off
        self._step_goal = None
        self._cache_t = -1.0
        if vlimit and vreg > vlimit:
            vreg = vlimit
        vmax = vreg * prof.VELOCITY_UNIT
        d = goal - p0
        if d:  # rectangular: constant velocity, no planning
            self._profile = prof.rectangular(t_ms, p0, abs(d) / vmax, vmax if d > 0 else -vmax,
                                             goal)
        else:
            self._profile = prof.still(t_ms, goal)
        return OK

    def _mode_reset(self) -> None:
        """Operating Mode changed: profiles to 0, goals to their limits (e-Manual)."""
        self._set(108, 4, 0)
        self._set(112, 4, 0)
        self._set(100, 2, self._u(36, 2))
        if "Goal Current" in self.model.by_name:
            self._set(102, 2, self._u(38, 2))
        self._set(104, 4, 0)

    def _goal_position(self, goal_present: int) -> None:
        """Re-plan for a new Goal Position (ticks, Present Position frame) from where the motor
        is now and how fast it moves (the hot path of every Sync Write: one register unpack, the
        profile evaluated inline as in :meth:`_eval`, without storing the evaluation)."""
        drive, mode, off, vlimit, torque, areg, vreg = _GOAL_REGS.unpack_from(self.mem, 10)
        if not torque or mode not in POSITION_MODES:
            return
        t = self.t
        t_ms = t * 1000.0
        if self._cache_t == t:
            p0, v0 = self._pos, self._vel
        else:
            profile = self._profile
            if t_ms >= profile.t_end:
                p0, v0 = profile.goal, 0.0
            else:
                tau = t_ms - profile.t0
                dur, v, a = profile.segments[0]
                if 0.0 < tau < dur:
                    p0, v0 = profile.p0 + v * tau + 0.5 * a * tau * tau, v + a * tau
                else:
                    p0, v0, _done = profile.at(t_ms)
        if off and mode == 3 and not -1024 <= off <= 1024:
            off = 0  # ignored in Position Control Mode (see _offset)
        goal = -(goal_present - off) if drive & 1 else goal_present - off
        self._step_goal = None
        self._cache_t = -1.0
        if vreg == 0:
            self._step(t_ms, p0, goal, vlimit)
        elif drive & 0x04:  # time-based
            self._profile = prof.plan_time_based(t_ms, p0, v0, goal, float(vreg), float(areg))
        else:
            if vlimit and vreg > vlimit:
                vreg = vlimit
            if areg == 0 and goal != p0:  # rectangular: constant velocity, no planning
                vmax = vreg * prof.VELOCITY_UNIT
                d = goal - p0
                self._profile = prof.rectangular(t_ms, p0, abs(d) / vmax,
                                                 vmax if d > 0 else -vmax, goal)
            else:
                self._profile = prof.plan_velocity_based(
                    t_ms, p0, v0, goal, vreg * prof.VELOCITY_UNIT, areg * prof.ACCEL_UNIT)

    def _step(self, t_ms: float, p0: float, goal: float, vlimit: int) -> None:
        """Profile Velocity 0: the trajectory steps to the goal; the motor follows at the
        Velocity Limit (instantly when the limit is 0)."""
        if vlimit == 0 or goal == p0:
            self._m = goal
            self._profile = prof.still(t_ms, goal)
        else:
            p = prof.plan_velocity_based(t_ms, p0, 0.0, goal, vlimit * prof.VELOCITY_UNIT, 0.0)
            self._profile = prof.Profile(p.t0, p.p0, p.segments, p.goal, prof.NONE)
            self._step_goal = goal
        self._cache_t = -1.0

    def _goal_velocity(self, goal_vel: int) -> None:
        if not self.mem[64] or self.mem[11] != 1:
            return
        self._eval()
        t_ms = self.t * 1000.0
        v_target = self._dir() * goal_vel * prof.VELOCITY_UNIT
        acc = self._u(108, 4) * prof.ACCEL_UNIT
        v0 = self._vel
        segs: list[tuple[float, float, float]] = []
        if acc > 0.0 and v_target != v0:
            dur = abs(v_target - v0) / acc
            segs.append((dur, v0, math.copysign(acc, v_target - v0)))
        segs.append((math.inf, v_target, 0.0))
        self._profile = prof.Profile(t_ms, self._pos, tuple(segs), math.nan, prof.NONE)
        self._cache_t = -1.0

    def _ax_move(self) -> None:
        if not self.mem[24]:
            return
        self._eval()
        t_ms = self.t * 1000.0
        goal = float(self._u(30, 2))
        speed = self._u(32, 2) & 0x3FF
        v = (speed if speed else 1023) * AX_SPEED_UNIT
        if goal == self._pos:
            self._profile = prof.still(t_ms, goal)
        else:
            self._profile = prof.plan_velocity_based(t_ms, self._pos, 0.0, goal, v, 0.0)
        self._cache_t = -1.0
