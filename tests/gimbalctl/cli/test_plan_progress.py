"""The progress display of a long plan: nothing for the first second, then a bar on a terminal
or a plain line every few seconds elsewhere, on stderr only; the planner reports every
waypoint. The clock is injected (a fake one advanced by the calls), nothing sleeps."""

import io

import numpy as np

import gimbalctl
from gimbalctl.cli.progress import DELAY_S, LINE_EVERY_S, PlanProgress


class Ticking:
    """A clock that advances ``step`` s at every read."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_the_planner_reports_every_waypoint():
    calls = []
    g = gimbalctl.open("sim", connect=False)
    rng = np.random.default_rng(3)
    waypoints = [
        gimbalctl.Quaternion.from_euler("ZYX", [rng.uniform(-90, 90), rng.uniform(-45, 45), 0],
                                        degrees=True)
        for _ in range(6)
    ]
    traj = g.plan(waypoints, progress=lambda done, total: calls.append((done, total)))
    plain = g.plan(waypoints)
    assert calls[-6:] == [(i, 6) for i in range(1, 7)]
    np.testing.assert_array_equal(traj.joints, plain.joints)  # the callback changes nothing


def test_a_short_plan_shows_nothing():
    out = io.StringIO()
    progress = PlanProgress(out, clock=Ticking(DELAY_S / 100))
    for done in range(1, 50):
        progress(done, 50)
    progress.close()
    assert out.getvalue() == "" and not progress.shown


def test_a_long_plan_without_a_terminal_prints_a_line_every_few_seconds():
    out = io.StringIO()
    progress = PlanProgress(out, clock=Ticking(0.5))
    for done in range(1, 41):  # 20 s of planning
        progress(done, 40)
    lines = out.getvalue().splitlines()
    assert progress.shown and lines[0].startswith("planning: 2 of 40 waypoints")
    assert 20 / LINE_EVERY_S - 1 <= len(lines) <= 20 / LINE_EVERY_S + 1


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_long_plan_on_a_terminal_shows_a_bar_and_removes_it():
    out = Terminal()
    with PlanProgress(out, clock=Ticking(0.5)) as progress:
        for done in range(1, 11):
            progress(done, 10)
        assert progress._bar is not None
    assert progress._bar is None and "waypoints" in out.getvalue()
