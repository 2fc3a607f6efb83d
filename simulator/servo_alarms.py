"""An emulated servo's health: the host-set environment (temperature, voltage, load), the alarms
it raises (Shutdown / Hardware Error Status, Protocol 1.0 ERR bits) and the Bus Watchdog.

Owns: :class:`ServoAlarms`, a part of :class:`simulator.servo.EmulatedServo` (a mixin without
state of its own; the servo holds every slot). Must not import the servo, the bus or anything
above them: it imports only the shared numbers, errors and the profile maths.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from simulator import profile as prof
from simulator.errors import SimulatorConfigError
from simulator.registers import (
    AX_OVERHEAT,
    AX_OVERLOAD,
    AX_VOLTAGE,
    HW_OVERHEAT,
    HW_OVERLOAD,
    HW_VOLTAGE,
)

__all__ = ["ServoAlarms"]


if TYPE_CHECKING:
    from simulator.servo_state import ServoState
else:
    ServoState = object  # typing only: the servo's slots and the other parts' methods


class ServoAlarms(ServoState):
    """Environment, alarms and Bus Watchdog of :class:`simulator.servo.EmulatedServo`."""

    __slots__ = ()

    @property
    def temperature(self) -> float:
        """Present Temperature, °C (settable, for overheating tests)."""
        return self._temperature

    @temperature.setter
    def temperature(self, celsius: float) -> None:
        if not -40.0 <= celsius <= 255.0:
            raise SimulatorConfigError(f"temperature {celsius} °C is not plausible")
        self._temperature = float(celsius)
        self._check_alarms()

    @property
    def voltage(self) -> float:
        """Present Input Voltage, volts (settable, for voltage alarms)."""
        return self._voltage

    @voltage.setter
    def voltage(self, volts: float) -> None:
        if not 0.0 <= volts <= 25.5:
            raise SimulatorConfigError(f"voltage {volts} V is not plausible")
        self._voltage = float(volts)
        self._check_alarms()

    @property
    def load(self) -> float:
        """Present Load, percent of maximum torque, signed (settable; reported, no dynamics)."""
        return self._load

    @load.setter
    def load(self, percent: float) -> None:
        if not -100.0 <= percent <= 100.0:
            raise SimulatorConfigError(f"load {percent} % is outside -100..100")
        self._load = float(percent)

    def inject_hardware_error(self, bits: int) -> None:
        """Force Hardware Error Status ``bits`` (X: Shutdown layout; AX: P1.0 ERR layout).

        The alarm latches (and shuts the servo down) only for bits enabled in Shutdown; it
        stays injected until :meth:`clear_injected_errors`; on X series only Reboot clears the
        latched status.
        """
        self._injected_hw |= bits
        self._check_alarms()

    def clear_injected_errors(self) -> None:
        """Withdraw every injected hardware condition (latched status stays until Reboot)."""
        self._injected_hw = 0
        self._check_alarms()

    # ------------------------------------------------------------------ time
    def sync(self, t: float) -> None:
        """Bring the servo to bus time ``t`` (s): Bus Watchdog, then motion is evaluated there."""
        if t > self.t:
            self.t = t
        mem = self.mem
        if self.is_x and mem[98] and not self.watchdog_tripped and mem[64] == 1:
            t_trip = self.last_heard + self.mem[98] * 0.020
            if self.t > t_trip:
                self._trip_watchdog(t_trip)

    def heard(self, t: float) -> None:
        """An instruction for this servo arrived at ``t`` (s): restart the Bus Watchdog."""
        self.last_heard = t

    def _trip_watchdog(self, t_trip: float) -> None:
        p, _v, _done = self._profile.at(t_trip * 1000.0)
        self._m = p
        self._profile = prof.still(t_trip * 1000.0, p)
        self._step_goal = None
        self.watchdog_tripped = True
        self.watchdog_trip_time = t_trip
        self.mem[98] = 0xFF  # reads -1
        self._cache_t = -1.0

    # ------------------------------------------------------------------ alarms
    def _conditions(self) -> int:
        """Hardware conditions present now (X: Shutdown bit layout; AX: P1.0 ERR layout)."""
        if self.is_x:
            bits = self._injected_hw
            vmax, vmin = self._u(32, 2), self._u(34, 2)
            v10 = round(self._voltage * 10)
            if v10 > vmax or v10 < vmin:
                bits |= HW_VOLTAGE
            if self._temperature > self.mem[31]:
                bits |= HW_OVERHEAT
            return bits
        bits = self._injected_hw
        v10 = round(self._voltage * 10)
        if v10 > self.mem[13] or v10 < self.mem[12]:
            bits |= AX_VOLTAGE
        if self._temperature > self.mem[11]:
            bits |= AX_OVERHEAT
        return bits

    def _check_alarms(self) -> None:
        cond = self._conditions()
        if self.is_x:
            new = cond & self.mem[63] & ~self.hw_error
            if new:
                self.hw_error |= new
                self.mem[70] = self.hw_error
                self._torque_off()
        else:
            self.hw_error = cond
            if cond & self.mem[18] and self.mem[24]:
                self._torque_off()

    def alert(self) -> bool:
        """Whether status packets carry the Alert bit (X series: a latched hardware error)."""
        return self.is_x and self.hw_error != 0

    def p1_alarm_bits(self) -> int:
        """Protocol 1.0 ERR bits for the conditions present now."""
        if self.is_x:
            c = self._conditions()
            return ((AX_VOLTAGE if c & HW_VOLTAGE else 0) | (AX_OVERHEAT if c & HW_OVERHEAT else 0)
                    | (AX_OVERLOAD if c & HW_OVERLOAD else 0))
        return self.hw_error & 0x7F
