"""Servo models: ticks <-> radians per docs/conventions.md, control-table facts from the
e-Manual."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl.dynamixel.models import (
    AX_12A,
    XL430_W250,
    XM430_W350,
    get_model,
    model_by_number,
)
from gimbalctl.errors import InputError, LimitError


def test_model_numbers_and_protocols_match_the_emanual():
    assert (XM430_W350.model_number, XM430_W350.protocol) == (1020, 2.0)
    assert (XL430_W250.model_number, XL430_W250.protocol) == (1060, 2.0)
    assert (AX_12A.model_number, AX_12A.protocol) == (12, 1.0)
    assert model_by_number(1020) is XM430_W350 and model_by_number(9999) is None
    assert get_model("xm430-w350") is XM430_W350


def test_x_series_addresses_used_by_the_driver():
    m = XM430_W350
    expect = {
        "goal_position": (116, 4),
        "present_position": (132, 4),
        "torque_enable": (64, 1),
        "hardware_error_status": (70, 1),
        "return_delay_time": (9, 1),
        "min_position_limit": (52, 4),
        "max_position_limit": (48, 4),
        "bus_watchdog": (98, 1),
        "present_input_voltage": (144, 2),
        "present_temperature": (146, 1),
        "profile_velocity": (112, 4),
        "profile_acceleration": (108, 4),
    }
    for name, (addr, size) in expect.items():
        assert (m.item(name).address, m.item(name).size) == (addr, size), name
    assert AX_12A.item("goal_position").address == 30
    assert AX_12A.item("present_position").address == 36


def test_x_series_ticks_follow_design_formula():
    # tick = zero + direction * angle * 4096 / 2pi: 90 deg is 1024 ticks.
    assert XM430_W350.to_ticks(math.pi / 2, 2048, 1) == 3072
    assert XM430_W350.to_ticks(math.pi / 2, 2048, -1) == 1024
    assert XM430_W350.to_ticks(math.radians(0.088), 2048, 1) == 2049  # e-Manual: 0.088 deg/tick


def test_ticks_per_turn():
    assert XM430_W350.ticks_per_turn == pytest.approx(4096)
    assert AX_12A.ticks_per_turn == pytest.approx(1024 * 360 / 300)


def test_ax12_ticks_are_1024_over_300_degrees():
    assert AX_12A.to_ticks(math.radians(150.0), 0, 1) == 512
    assert AX_12A.to_ticks(math.radians(-150.0), 512, 1) == 0
    with pytest.raises(
        LimitError, match=r"AX-12A: tick 1027 \(angle 151\.000 deg\) outside \[0, 1023\]"
    ):
        AX_12A.to_ticks(math.radians(151.0), 512, 1)


def test_vectorised_with_per_joint_zero_and_direction():
    angles = np.radians([[0.0, 10.0, -20.0], [45.0, 0.0, 90.0]])
    zero = np.array([2048, 1000, 3000])
    direction = np.array([1, -1, 1])
    ticks = XM430_W350.to_ticks(angles, zero, direction)
    expect = np.rint(zero + direction * angles * 4096 / (2 * np.pi)).astype(int)
    assert ticks.dtype == np.int64 and np.array_equal(ticks, expect)
    back = XM430_W350.to_rad(ticks, zero, direction)
    assert np.allclose(back, angles, atol=math.pi / 4096)


@settings(max_examples=100)
@given(
    st.floats(-math.pi * 0.99, math.pi * 0.99),
    st.sampled_from([1, -1]),
)
def test_round_trip_within_half_a_tick(angle, direction):
    tick = XM430_W350.to_ticks(angle, 2048, direction)
    back = float(XM430_W350.to_rad(tick, 2048, direction))
    assert abs(back - angle) <= math.pi / 4096 + 1e-12


def test_out_of_range_raises_limit_error_naming_the_value_not_clamping():
    with pytest.raises(LimitError, match=r"tick 4096 .*outside \[0, 4095\]") as info:
        XM430_W350.to_ticks(math.pi, 2048, 1, what="yaw")
    assert info.value.joint == "yaw"
    with pytest.raises(LimitError, match=r"index \(1,\)"):
        XM430_W350.to_ticks([0.0, 2.0], 2048, 1, tick_min=1000, tick_max=3000)


def test_bad_direction_and_nan_are_input_errors():
    with pytest.raises(InputError, match="direction"):
        XM430_W350.to_ticks(0.0, 2048, 0)
    with pytest.raises(InputError, match="non-finite"):
        XM430_W350.to_ticks(float("nan"), 2048, 1)
    with pytest.raises(InputError, match="unknown servo model 'MX-99'"):
        get_model("MX-99")


def test_velocity_and_acceleration_units_from_the_emanual():
    # 0.229 rev/min per unit: 60 rev/min (1 rev/s) is 262 units.
    assert XM430_W350.velocity_to_units(2 * math.pi) == round(60 / 0.229)
    # 214.577 rev/min^2 per unit.
    assert XM430_W350.accel_to_units(2 * math.pi * 214.577 / 3600) == 1
    with pytest.raises(InputError, match=r"speed must be finite and >= 0 rad/s, got -1\.0"):
        XM430_W350.velocity_to_units(-1.0)


def test_hardware_error_bits_are_named():
    assert XM430_W350.hardware_error_names(0x24) == ["overheating error", "overload error"]
    assert AX_12A.hardware_error_names(0x04) == ["overheating error"]
    assert XM430_W350.hardware_error_names(0x02) == ["unknown bits 0x02"]


def test_signed_items_convert_twos_complement():
    assert XM430_W350.item("present_position").to_signed(0xFFFFFFFF) == -1
    assert XM430_W350.item("bus_watchdog").to_signed(0xFF) == -1
    assert XM430_W350.item("torque_enable").to_signed(0xFF) == 255
