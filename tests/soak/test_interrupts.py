"""Ctrl-C at any point of a move: the servos brake and stop, the port is free, the next
connection works at once.

The interrupt is raised from inside the port (on the Nth write or read the SDK makes), so it
lands between a packet's transmission and its reply as well as between control steps: the
case that leaves the SDK's ``is_using`` flag set and wedges the port in other controllers.
Runs on the in-process simulator's virtual clock; the real-signal cases are in
tests/gimbalctl/cli/test_cli_pty.py.
"""

from pathlib import Path

import numpy as np
import pytest

import gimbalctl
import simulator

SIM = Path(__file__).resolve().parents[2] / "config" / "sim.toml"
IDS = (1, 2, 3)
POINTS = 60


class InterruptingPort(simulator.InProcessPort):
    """An in-process port that raises KeyboardInterrupt on its ``n``-th write or read."""

    def __init__(self, bus, n):
        super().__init__(bus)
        self.calls, self.n = 0, n

    def _tick(self):
        self.calls += 1
        if self.calls == self.n:
            raise KeyboardInterrupt("interrupted by the test port")

    def writePort(self, packet):
        self._tick()
        return super().writePort(packet)

    def readPort(self, length):
        self._tick()
        return super().readPort(length)


def interrupted_move(n):
    g = gimbalctl.open(SIM, clock=simulator.VirtualClock(), connect=False)
    g.connect()
    traj = g.plan([gimbalctl.Quaternion.from_euler("ZYX", [120.0, -40.0, 30.0], degrees=True)])
    port = InterruptingPort(g.simulator, n)
    port.openPort()
    g.bus.link.port = port  # the same bus, now through the interrupting port
    return g, traj, port


@pytest.fixture(scope="module")
def port_calls_in_a_full_move():
    g, traj, port = interrupted_move(n=0)
    g.run(traj)
    assert port.calls > 200
    return port.calls


@pytest.mark.parametrize("fraction", np.linspace(0.0, 0.97, POINTS).round(4).tolist())
def test_ctrl_c_anywhere_in_a_move_stops_and_frees_the_port(fraction, port_calls_in_a_full_move):
    g, traj, port = interrupted_move(n=1 + int(fraction * port_calls_in_a_full_move))
    with pytest.raises(KeyboardInterrupt, match="interrupted by the test port"):
        g.run(traj)
    sim = g.simulator
    g.clock.sleep(1.0)  # the brake takes at most max speed / max accel = 0.25 s
    assert not any(sim.servo(i).moving for i in IDS)
    held = [sim.servo(i).present_position for i in IDS]
    g.clock.sleep(1.0)
    assert [sim.servo(i).present_position for i in IDS] == held
    assert port.is_using is False  # not wedged: the next packet can go out
    lo, hi = g.servo_map.tick_min, g.servo_map.tick_max
    assert all(lo[k] <= held[k] <= hi[k] for k in range(3))
    g.bus.read_positions()  # the same connection still works
    g.close()
    g.connect()  # and a new one connects at once
    assert g.connect_report is not None and not g.connect_report.watchdog_cleared
    g.close()
