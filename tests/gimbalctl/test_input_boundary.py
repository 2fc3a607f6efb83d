"""One input boundary for orientations: the API (gimbalctl.rotation.inputs, as live control
and Gimbal call it), a waypoint file key (gimbalctl.formats.waypoints) and a CLI flag value
(gimbalctl.cli.targets) refuse the same bad inputs with the boundary's own wording
(gimbalctl.rotation.inputs.numbers), each naming where: the argument, the file and key, the
flag as typed. Radians are given only through the API (files and flags take degrees), so only
the API refuses radians beyond one turn; the others are shown to accept the same numbers as
degrees."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from gimbalctl.cli.parser import build_parser, normalise_argv
from gimbalctl.cli.targets import move_waypoint
from gimbalctl.errors import ConfigError, InputError, UsageError
from gimbalctl.formats.waypoints import load_waypoints
from gimbalctl.rotation import inputs
from gimbalctl.rotation import inputs as live_inputs


def boundary(values: list[float], count: int = 3) -> str:
    """The boundary's message for ``values``, without its ``where``."""
    with pytest.raises(InputError, match=r"^W: ") as info:
        inputs.numbers(values, count, where="W")
    return str(info.value).removeprefix("W: ")


def api(values: list[float]) -> str:
    with pytest.raises(InputError, match=r"^move_to: orientation: ") as info:
        inputs.as_quaternion(values, where="move_to: orientation")
    fast = str(info.value)
    with pytest.raises(InputError, match=r"^move_to: orientation: ") as info:
        live_inputs.as_xyzw(values, where="move_to: orientation")
    assert str(info.value) == fast  # the live path (re-export) is the same function
    return fast


def waypoint_file(tmp_path: Path, key: str, text: str) -> str:
    path = tmp_path / "tour.toml"
    path.write_text(f"[[waypoint]]\n{key} = {text}\n")
    with pytest.raises(
        ConfigError, match=rf"^{re.escape(str(path))}: waypoint\[0\]\.{key}: "
    ) as info:
        load_waypoints(path)
    return str(info.value)


def flag(*argv: str) -> str:
    args = build_parser().parse_args(normalise_argv(["move", *argv]))
    with pytest.raises((UsageError, InputError), match=rf"^{argv[0]} ") as info:
        move_waypoint(args)
    return str(info.value)


def test_nan_is_refused_by_every_front_end_in_the_boundarys_words(tmp_path: Path) -> None:
    words = boundary([math.nan, 0.0, 0.0])
    assert words == "numbers must be finite, got [nan, 0.0, 0.0]"
    assert api([math.nan, 0.0, 0.0]) == f"move_to: orientation: {words}"
    path = tmp_path / "tour.toml"
    message = waypoint_file(tmp_path, "ypr_deg", "[nan, 0, 0]")
    assert message == f"{path}: waypoint[0].ypr_deg: {words}"
    assert flag("--ypr", "nan,0,0") == f"--ypr 'nan,0,0': {words}"
    # the other orientation kinds go through the same check
    assert waypoint_file(tmp_path, "look_at", "[nan, 0, 0]").endswith(f".look_at: {words}")
    assert flag("--look-at", "nan,0,0").endswith(f": {words}")
    quat = boundary([0.0, 0.0, 0.0, math.nan], 4)
    assert waypoint_file(tmp_path, "quat", "[0, 0, 0, nan]").endswith(f".quat: {quat}")
    assert flag("--quat", "0,0,0,nan") == f"--quat '0,0,0,nan': {quat}"


def test_a_wrong_count_is_refused_by_every_front_end_in_the_boundarys_words(
    tmp_path: Path,
) -> None:
    words = boundary([1.0, 2.0])
    assert words == "expected 3 numbers, got 2 numbers: [1.0, 2.0]"
    got = re.compile(r"expected .+, got 2 numbers: \[1(\.0)?, 2(\.0)?\]$")
    assert got.search(words)
    message = api([1.0, 2.0])
    assert message.startswith("move_to: orientation: expected a Quaternion or") and got.search(
        message
    )
    message = waypoint_file(tmp_path, "ypr_deg", "[1, 2]")
    assert message.startswith(f"{tmp_path / 'tour.toml'}: waypoint[0].ypr_deg: expected ")
    assert got.search(message)
    assert flag("--ypr", "1,2") == f"--ypr '1,2': {words}"
    quat = boundary([0.0, 0.0, 1.0], 4)
    assert waypoint_file(tmp_path, "quat", "[0.0, 0.0, 1.0]").endswith(f".quat: {quat}")
    assert flag("--quat", "0,0,1") == f"--quat '0,0,1': {quat}"


def test_radians_beyond_one_turn_are_refused_where_radians_are_given(tmp_path: Path) -> None:
    words = "(yaw, pitch, roll) = [0.0, 120.0, 0.0] rad is beyond one turn"
    assert api([0.0, 120.0, 0.0]).startswith(f"move_to: orientation: {words}")
    with pytest.raises(InputError, match=re.escape(f"f: {words}")):
        inputs.ypr((0, 120, 0), where="f")
    # files and flags give degrees: the same numbers are an orientation there
    path = tmp_path / "tour.toml"
    path.write_text("[[waypoint]]\nypr_deg = [0, 120, 0]\n")
    want = inputs.ypr((0, 120, 0), degrees=True).as_xyzw().tolist()
    assert load_waypoints(path).waypoints[0].orientation.as_xyzw().tolist() == want
    args = build_parser().parse_args(["move", "--ypr", "0,120,0"])
    assert move_waypoint(args).orientation.as_xyzw().tolist() == want
