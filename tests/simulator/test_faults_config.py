"""Fault injection (API and TOML) and config loading, with the stock SDK as the client."""

from __future__ import annotations

import re
import tomllib

import dynamixel_sdk as sdk
import pytest

import simulator

OK, TIMEOUT, CORRUPT = sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT


def pings(ph, port, n, servo_id=1):
    return [ph.ping(port, servo_id)[1] for _ in range(n)]


def test_drop_the_nth_reply(bus, port, ph):
    bus.faults.drop_reply(nth=2)
    assert pings(ph, port, 4) == [OK, TIMEOUT, OK, OK]


def test_corrupt_and_truncate(bus, port, ph):
    bus.faults.corrupt_reply(nth=1)
    bus.faults.truncate_reply(nth=2, keep=6)
    assert pings(ph, port, 3) == [CORRUPT, CORRUPT, OK]


def test_delay_beyond_the_timeout_and_the_stale_reply(bus, port, ph, monkeypatch):
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 1)  # 4 ms budget
    bus.faults.delay_reply(0.010, nth=1)
    t0 = bus.clock.now()
    assert ph.read1ByteTxRx(port, 1, 65)[1] == TIMEOUT
    # 14-byte READ, then the SDK's budget: 12 bytes + 2 × 1 ms + 2 ms
    assert bus.clock.now() - t0 == pytest.approx(14e-5 + 12e-5 + 0.004, abs=1e-6)
    assert port.getBytesAvailable() == 0  # the late reply is still on its way
    bus.clock.advance(0.02)
    assert port.getBytesAvailable() == 12  # the whole 12-byte status, late
    assert ph.read1ByteTxRx(port, 1, 65) == (0, OK, 0)  # clearPort() discarded it


def test_small_delay_is_just_slower(bus, port, ph):
    bus.faults.delay_reply(0.002, nth=1)
    t0 = bus.clock.now()
    assert ph.ping(port, 1)[1] == OK
    assert bus.clock.now() - t0 == pytest.approx(24e-5 + 500e-6 + 0.002, abs=1e-9)


def test_rate_faults_are_reproducible(make_bus, open_port, ph):
    def run(seed):
        bus = make_bus(seed=seed)
        bus.faults.drop_reply(rate=0.3)
        port = open_port(bus)
        return pings(ph, port, 30)

    first = run(7)
    assert first == run(7)
    assert 0 < first.count(TIMEOUT) < 30


def test_rule_for_one_servo_only(bus, port, ph):
    bus.faults.drop_reply(rate=1.0, servo_id=2)
    assert [ph.ping(port, i)[1] for i in (1, 2, 3)] == [OK, TIMEOUT, OK]


def test_silent_servo_still_executes(bus, port, ph):
    bus.faults.silence(3, packets=2)
    assert ph.write1ByteTxRx(port, 3, 65, 1)[0] == TIMEOUT
    assert ph.ping(port, 3)[1] == TIMEOUT
    assert ph.read1ByteTxRx(port, 3, 65) == (1, OK, 0)


def test_fault_api_rejects_bad_arguments(bus):
    with pytest.raises(simulator.SimulatorConfigError, match="exactly one of nth= or rate="):
        bus.faults.drop_reply()
    with pytest.raises(simulator.SimulatorConfigError, match=r"rate=1\.5"):
        bus.faults.drop_reply(rate=1.5)
    with pytest.raises(simulator.SimulatorConfigError, match="ID 9"):
        bus.faults.set_absent(9)


def test_fast_read_missing_silent(make_bus, open_port, ph):
    bus = make_bus(fast_read_missing="silent")
    port = open_port(bus)
    bus.faults.set_absent(3)
    gr = sdk.GroupSyncRead(port, ph, 132, 4)
    for i in (1, 2, 3):
        gr.addParam(i)
    assert gr.fastSyncRead() == TIMEOUT


# ---------------------------------------------------------------- config
def test_sim_toml_builds_the_gimbal(ph):
    bus = simulator.SimulatedBus.from_toml("config/sim.toml")
    assert isinstance(bus.clock, simulator.VirtualClock)
    assert [(s.id, s.model.name) for s in bus.servos] == [(1, "XM430-W350"), (2, "XM430-W350"),
                                                          (3, "XM430-W350")]
    assert bus.baudrate == 1_000_000 and bus.protocol == 2.0 and bus.wire_timing
    assert [bus.servo(i).present_position for i in (1, 2, 3)] == [2048] * 3  # zero_tick
    port = simulator.InProcessPort(bus)
    port.openPort()
    assert ph.ping(port, 2) == (1020, OK, 0)


def base_config() -> dict:
    with open("config/sim.toml", "rb") as fh:
        return tomllib.load(fh)


def test_faults_from_the_simulator_section(ph):
    data = base_config()
    data["simulator"]["faults"] = [{"kind": "drop", "nth": 1, "servo_id": 2},
                                   {"kind": "absent", "servo_id": 3}]
    data["simulator"]["initial_position"] = {"1": 100}
    bus = simulator.SimulatedBus.from_mapping(data, source="test.toml")
    port = simulator.InProcessPort(bus)
    port.openPort()
    assert [ph.ping(port, i)[1] for i in (1, 2, 2, 3)] == [OK, TIMEOUT, OK, TIMEOUT]
    assert bus.servo(1).present_position == 100


@pytest.mark.parametrize(("edit", "key"), [
    (lambda d: d.pop("bus"), "bus"),
    (lambda d: d["bus"].pop("baudrate"), "bus.baudrate"),
    (lambda d: d["bus"].update(baudrate="fast"), "bus.baudrate"),
    (lambda d: d["bus"].update(protocol=3.0), "bus.protocol"),
    (lambda d: d["bus"].update(baudrate=123456), "bus.baudrate"),
    (lambda d: d["joint"][1].update(model="XM999"), "joint[1].model"),
    (lambda d: d["joint"][2].update(id=1), "joint[2].id"),
    (lambda d: d["joint"][0].update(id=300), "joint[0].id"),
    (lambda d: d["joint"][0].pop("model"), "joint[0].model"),
    (lambda d: d["joint"][0].update(model="AX-12A"), "joint[0].model"),
    (lambda d: d["simulator"].update(wire_timing="yes"), "simulator.wire_timing"),
    (lambda d: d["simulator"].update(goal_limit="ignore"), "simulator.goal_limit"),
    (lambda d: d["simulator"].update(colour="red"), "simulator.colour"),
    (lambda d: d["simulator"].update(faults=[{"kind": "melt"}]), "simulator.faults[0].kind"),
    (lambda d: d["simulator"].update(faults=[{"kind": "drop"}]), "simulator.faults[0]"),
    (lambda d: d["simulator"].update(faults=[{"kind": "drop", "nth": 1, "servo_id": 7}]),
     "simulator.faults[0].servo_id"),
    (lambda d: d["simulator"].update(initial_position={"9": 1}),
     "simulator.initial_position.9"),
])
def test_bad_config_names_the_source_and_key(edit, key):
    data = base_config()
    edit(data)
    with pytest.raises(
        simulator.SimulatorConfigError, match=re.escape(f"gimbal.toml: {key}: ")
    ) as info:
        simulator.SimulatedBus.from_mapping(data, source="gimbal.toml")
    assert info.value.path == "gimbal.toml"
    assert info.value.key == key
    assert str(info.value).startswith(f"gimbal.toml: {key}: ")


def test_bad_files(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(simulator.SimulatorConfigError, match=r"nope\.toml: cannot read"):
        simulator.SimulatedBus.from_toml(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text("[bus\nbaudrate = 1\n")
    with pytest.raises(simulator.SimulatorConfigError, match=r"broken\.toml: not valid TOML"):
        simulator.SimulatedBus.from_toml(broken)
