"""refusals_unread: inside it a refused orientation's LimitError is short (the path choice's
discarded options), outside it the full message names the joint and the orientation; and the
planner's refusals a user sees keep their full text."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalctl import LimitError, Waypoint
from gimbalctl.planning.kinematics import no_solution_error, refusals_unread
from gimbalctl.planning.planner import plan

from .conftest import ypr


def test_short_inside_full_outside(geom) -> None:  # type: ignore[no-untyped-def]
    q = ypr(175.0, 0.0, 0.0).as_xyzw()  # yaw past its ±170 deg range
    full = no_solution_error(geom, q, np.zeros(3), "along the path: ")
    assert "no admissible joint solution for orientation" in str(full) and full.joint == "yaw"
    with refusals_unread():
        short = no_solution_error(geom, q, np.zeros(3), "along the path: ")
        with refusals_unread():
            pass
        assert "details not kept" in str(no_solution_error(geom, q, np.zeros(3)))
    assert "details not kept" in str(short) and isinstance(short, LimitError)
    again = no_solution_error(geom, q, np.zeros(3), "along the path: ")
    assert str(again) == str(full)


def test_a_duration_too_short_keeps_its_message(geom) -> None:  # type: ignore[no-untyped-def]
    # every option fails on the duration: the joint line's full error is the one raised
    wp = Waypoint(ypr(150.0, 30.0, -80.0), duration=0.05)
    with pytest.raises(LimitError, match="shortest feasible duration"):
        plan(geom, np.zeros(3), [wp])
