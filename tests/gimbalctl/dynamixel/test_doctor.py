"""``doctor``: every check made to pass and to fail once. Host checks run on a temporary tree
standing in for /dev, /sys and /proc (the OS facts injected through HostFacts); bus checks on
the simulator through the real dynamixel-sdk."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.dynamixel.bus import ServoSpec
from gimbalctl.dynamixel.doctor import DoctorReport, run_doctor
from gimbalctl.dynamixel.doctor_host import HostFacts, host_checks
from gimbalctl.formats.config import default_config_path, parse_config
from gimbalctl.formats.tomlreader import read_toml

XM = "XM430-W350"


@pytest.fixture
def tree(tmp_path: Path):
    """A fake machine: /dev/ttyUSB0, its sysfs latency timer (16 ms, the FTDI default), an
    empty /proc; the user may read and write the device and is in dialout."""
    dev = tmp_path / "dev"
    dev.mkdir()
    device = dev / "ttyUSB0"
    device.write_text("")
    node = tmp_path / "sys/bus/usb-serial/devices/ttyUSB0"
    node.mkdir(parents=True)
    (node / "latency_timer").write_text("1\n")
    (tmp_path / "proc").mkdir()
    return tmp_path, device


def facts(root: Path, **kw) -> HostFacts:
    base = {
        "sysfs": root / "sys",
        "proc": root / "proc",
        "user_groups": lambda: {"me", "dialout"},
        "group_of": lambda _p: "dialout",
        "can_read_write": lambda _p: True,
        "own_pid": 1,
    }
    return HostFacts(**(base | kw))


def by_name(checks) -> dict[str, object]:
    return {c.name: c for c in checks}


# --- host ----------------------------------------------------------------------------------------


def test_every_host_check_passes_on_a_good_machine(tree):
    root, device = tree
    checks = host_checks(str(device), 1, facts(root))
    assert [(c.name, c.ok) for c in checks] == [
        ("port exists", True),
        ("port access", True),
        ("port free", True),
        ("latency timer", True),
    ]
    assert checks[-1].line() == "PASS  latency timer: 1 ms"


def test_a_missing_port_fails_and_says_how_to_find_the_adapter(tree):
    root, device = tree
    (check,) = host_checks(str(device.with_name("ttyUSB7")), 1, facts(root))
    assert not check.ok
    assert "does not exist" in check.detail and "/dev/serial/by-id/" in check.fix


def test_no_access_outside_the_group_says_usermod(tree):
    root, device = tree
    f = facts(root, can_read_write=lambda _p: False, user_groups=lambda: {"me"})
    check = by_name(host_checks(str(device), 1, f))["port access"]
    assert not check.ok
    assert check.detail.endswith("(not in group dialout)")
    assert check.fix.startswith("sudo usermod -aG dialout $USER")
    assert "FAIL  port access" in check.line() and "\n      fix: sudo usermod" in check.line()


def test_a_process_holding_the_port_is_named_and_modemmanager_gets_its_own_fix(tree):
    root, device = tree
    pid = root / "proc" / "4242"
    (pid / "fd").mkdir(parents=True)
    (pid / "comm").write_text("ModemManager\n")
    os.symlink(device, pid / "fd" / "7")
    other = root / "proc" / "99"
    (other / "fd").mkdir(parents=True)
    os.symlink(root / "dev", other / "fd" / "3")  # holds something else
    check = by_name(host_checks(str(device), 1, facts(root)))["port free"]
    assert (check.ok, check.detail) == (False, "held by ModemManager (pid 4242)")
    assert "systemctl stop ModemManager" in check.fix
    (pid / "comm").write_text("minicom\n")
    check = by_name(host_checks(str(device), 1, facts(root)))["port free"]
    assert check.fix.startswith("close it first: minicom (pid 4242)")
    # our own process is not a holder
    check = by_name(host_checks(str(device), 1, facts(root, own_pid=4242)))["port free"]
    assert check.ok


def test_a_16_ms_latency_timer_fails_with_the_sysfs_and_udev_fix(tree):
    root, device = tree
    node = root / "sys/bus/usb-serial/devices/ttyUSB0/latency_timer"
    node.write_text("16\n")
    check = by_name(host_checks(str(device), 16, facts(root)))["latency timer"]
    assert not check.ok
    assert check.detail.startswith("16 ms: each round trip waits up to 32 ms")
    assert check.fix.startswith(f"echo 1 | sudo tee {node}")
    assert 'ATTR{latency_timer}="1"' in check.fix


def test_a_config_latency_below_the_adapters_fails(tree):
    root, device = tree
    check = by_name(host_checks(str(device), 0, facts(root)))["latency timer"]
    assert not check.ok and check.fix == "set [bus].latency_timer_ms = 1"


def test_an_adapter_without_a_latency_timer_passes(tree):
    root, _device = tree
    acm = root / "dev" / "ttyACM0"
    acm.write_text("")
    check = by_name(host_checks(str(acm), 1, facts(root)))["latency timer"]
    assert check.ok and "not an FTDI" in check.detail


def test_the_simulator_and_urls_have_no_host_checks():
    assert [c.name for c in host_checks("sim", 1)] == ["port"]
    assert "network port" in host_checks("socket://127.0.0.1:5000", 1)[0].detail


# --- the bus -------------------------------------------------------------------------------------


def doctor(sim, specs=None, *, port_name="sim", host=None, **kw) -> DoctorReport:
    specs = specs or [ServoSpec(1, XM), ServoSpec(2, XM), ServoSpec(3, XM)]
    options = {
        "baudrate": 1_000_000,
        "protocol": 2.0,
        "latency_ms": 1,
        "return_delay_us": 250 * 2,
        "rate_hz": 100.0,
    } | kw
    return run_doctor(lambda: simulator.InProcessPort(sim), port_name, specs, host=host, **options)


@pytest.fixture
def sim():
    return simulator.SimulatedBus({1: XM, 2: XM, 3: XM}, baudrate=1_000_000)


def test_a_good_bus_passes_every_check(sim):
    report = doctor(sim)
    assert report.ok, report.lines()
    names = [c.name for c in report.checks]
    assert names[:3] == ["port", "servos found", "ID 1 model"]
    for sid in (1, 2, 3):
        for what in (
            "model",
            "Return Delay Time",
            "position",
            "position limits",
            "input voltage",
            "temperature",
            "Hardware Error Status",
        ):
            assert f"ID {sid} {what}" in names
    assert names[-1] == "Sync Read round trip"
    assert report.as_dict()["ok"] is True


def test_bus_checks_fail_one_by_one(sim):
    sim.servo(1).poke(6, 1, 44)  # firmware before Fast Sync Read
    sim.servo(2).voltage = 9.0
    sim.servo(3).temperature = 75.0  # limit 80
    sim.faults.overload(3)
    sim.servo(1).poke(20, 4, -1000)  # Homing Offset: Present Position reads 1048
    report = doctor(
        sim,
        [ServoSpec(1, XM, 1100, 3072), ServoSpec(2, XM), ServoSpec(3, XM)],
        return_delay_us=0,
        rate_hz=1000.0,
    )
    failed = {c.name: c for c in report.checks if not c.ok}
    assert "Dynamixel Wizard" in failed["ID 1 firmware"].fix
    assert failed["ID 1 position"].detail == "tick 1048, config range [1100, 3072]"
    assert failed["ID 2 input voltage"].detail == "9.0 V (XM430-W350: 10-14.8 V)"
    assert failed["ID 3 temperature"].detail == "75 °C (limit 80 °C)"
    assert "overload" in failed["ID 3 Hardware Error Status"].detail
    assert "reboot the servo" in failed["ID 3 Hardware Error Status"].fix
    assert "[control].rate_hz <=" in failed["Sync Read round trip"].fix
    assert not report.ok


def test_items_every_connect_writes_pass_as_set_at_connect(sim):
    specs = [ServoSpec(1, XM, 1024, 3072), ServoSpec(2, XM), ServoSpec(3, XM)]
    report = doctor(sim, specs, return_delay_us=0)
    assert report.ok
    checks = {c.name: c for c in report.checks}
    rdt, limits = checks["ID 1 Return Delay Time"], checks["ID 1 position limits"]
    assert (rdt.status, rdt.detail) == (
        "set at connect",
        "500 µs; the next connect writes the configured 0 µs",
    )
    assert rdt.line().startswith("SET   ID 1 Return Delay Time: 500 µs")
    assert limits.status == "set at connect"
    assert limits.detail.startswith("EEPROM [0, 4095] ticks, config [1024, 3072]")
    assert checks["ID 2 position limits"].status == "pass"
    assert report.as_dict()["checks"][2]["status"] == "pass"


def test_a_present_position_outside_the_range_fails(sim):
    report = doctor(sim, [ServoSpec(1, XM, 3000, 4000), ServoSpec(2, XM), ServoSpec(3, XM)])
    check = {c.name: c for c in report.checks}["ID 1 position"]
    assert (check.ok, check.detail) == (False, "tick 2048, config range [3000, 4000]")
    assert "torque on would be refused" in check.fix


def test_a_wrong_model_fails_and_names_the_servo_found(sim):
    report = doctor(sim, [ServoSpec(1, "XL430-W250"), ServoSpec(2, XM), ServoSpec(3, XM)])
    check = {c.name: c for c in report.checks}["ID 1 model"]
    assert not check.ok and check.fix.startswith('set model = "XM430-W350"')


def test_servos_at_another_baud_rate_are_found_where_they_are():
    sim = simulator.SimulatedBus({1: XM, 2: XM, 3: XM}, baudrate=57_600)
    report = doctor(sim)
    checks = {c.name: c for c in report.checks}
    assert not checks["servos found"].ok
    assert checks["servos found"].detail == "ID 1, 2, 3 do not answer at 1000000 bps, Protocol 2.0"
    elsewhere = checks["servos elsewhere"]
    assert not elsewhere.ok
    assert "ID 1 XM430-W350 (firmware 48) at 57600 bps, Protocol 2.0" in elsewhere.detail
    assert "gimbalctl setup" in elsewhere.fix


def test_no_servo_anywhere_says_check_power():
    sim = simulator.SimulatedBus({9: XM}, baudrate=57_600)
    sim.detach(sim.servos[0])
    checks = {c.name: c for c in doctor(sim).checks}
    assert "no servo answers at any other baud rate" in checks["servos elsewhere"].detail


def test_a_multi_turn_servo_is_checked_for_extended_position_mode(sim):
    specs = [ServoSpec(1, XM, multi_turn=True), ServoSpec(2, XM), ServoSpec(3, XM)]
    check = {c.name: c for c in doctor(sim, specs).checks}["ID 1 operating mode"]
    assert check.status == "set at connect" and check.detail.endswith("the next connect sets 4")
    sim.servo(1).poke(11, 1, 4)
    check = {c.name: c for c in doctor(sim, specs).checks}["ID 1 operating mode"]
    assert check.status == "pass"


def test_a_port_that_fails_the_host_checks_is_not_opened(tree, sim):
    root, device = tree
    host = facts(root, can_read_write=lambda _p: False)
    report = doctor(sim, port_name=str(device), host=host)
    assert [c.name for c in report.checks] == [
        "port exists",
        "port access",
        "port free",
        "latency timer",
    ]
    assert list(sim.recorder.instructions) == []  # nothing was sent


def test_gimbal_doctor_checks_the_configured_gimbal_and_a_connect_fixes_the_eeprom():
    data = read_toml(default_config_path())
    config = parse_config(data, source="sim")
    g = gimbalctl.open(config, clock=simulator.VirtualClock(), connect=False)
    report = g.doctor()
    assert report.ok
    pending = sorted(c.name for c in report.checks if c.at_connect)
    assert pending == [
        f"ID {i} {w}" for i in (1, 2, 3) for w in ("Return Delay Time", "position limits")
    ]
    g.connect()
    with pytest.raises(gimbalctl.InputError, match=r"doctor: close the gimbal first"):
        g.doctor()
    g.close()
    assert [c.status for c in g.doctor().checks] == ["pass"] * len(report.checks)


@pytest.mark.parametrize(("delay_register", "rate_hz"), [(250, 415), (0, 1099)])
def test_the_highest_rate_is_the_bus_physics_of_reference_6_3(delay_register, rate_hz):
    """docs/dynamixel.md §4.3 (wire time + Return Delay Time, 3 servos at 1 Mbps, 91 bytes
    a cycle): 415 Hz with the factory 500 µs, 1099 Hz with 0; the simulator's wire timing
    measured by doctor must give the same."""
    sim = simulator.SimulatedBus({1: XM, 2: XM, 3: XM}, baudrate=1_000_000)
    for sid in (1, 2, 3):
        sim.servo(sid).poke(9, 1, delay_register)
    check = {c.name: c for c in doctor(sim).checks}["Sync Read round trip"]
    assert f"up to {rate_hz} Hz with the goal Sync Write" in check.detail
