"""A recorded live session (``Gimbal.live``, stepped on the virtual clock): every cycle is on
the file with source "live", its goal ticks are those the simulator received, retargets and
the stop are events, and the report summarises it."""

import numpy as np
import pytest

import gimbalctl


def test_a_live_session_is_recorded_cycle_by_cycle(sim, tmp_path, decode):
    path = tmp_path / "live.mcap"
    start = len(sim.simulator.recorder.goals)
    read = []
    with sim.record(path), sim.live(thread=False) as live:
        live.set_target((30.0, -10.0, 0.0), degrees=True)
        for _ in range(60):
            live.step()
            read.append(live.state().joints)
        live.set_target((-20.0, 5.0, 5.0), degrees=True)  # a retarget mid-motion
        for _ in range(150):
            live.step()
            read.append(live.state().joints)
        steps = 210
    rec = gimbalctl.read_recording(path)
    live_rows = [i for i, s in enumerate(rec.source) if s == "live"]
    assert len(live_rows) >= steps  # close() may run braking cycles after the last step
    np.testing.assert_allclose(rec.present[live_rows[:steps]], np.array(read), atol=1e-12)
    received = list(sim.simulator.recorder.goals)[start:]
    for k, sid in enumerate(sim.config.servo_ids):
        sent = [r.position for r in received if r.servo_id == sid]
        assert rec.goal_ticks[live_rows, k].tolist() == sent[: len(live_rows)]
    kinds = [e["kind"] for e in rec.events]
    assert kinds.count("retarget") >= 2
    assert np.degrees(rec.goal[live_rows[steps - 1]]) == pytest.approx([-20.0, 5.0, 5.0], abs=0.05)
    assert len(decode(path, "/tf")) == len(rec.t)
    summary = gimbalctl.summarise_recording(rec)
    assert summary["cycles_by_source"]["live"] == len(live_rows)
    assert summary["peak_speed_deg_s"]["commanded"]["yaw"] <= 180.0 + 1e-6  # the joint limit
