"""Every orientation flag's error text names the flag exactly as typed on the command line.

The flag name used to be rebuilt from the orientation kind (``kind.split('_deg')``), so
``--axis-angle`` errors said ``--axis_angle`` and ``--quat-wxyz`` errors ``--quat_wxyz``.
"""

import argparse
from pathlib import Path

import pytest

import simulator
from gimbalctl.cli import main
from gimbalctl.cli.parser import GLOBAL_OPTIONS, ORIENTATION_FLAGS, build_parser

ROOT = Path(__file__).resolve().parents[3]
SIM = str(ROOT / "config" / "sim.toml")

# (flag as typed, how many numbers it takes): the whole set of move's orientation flags
FLAGS = [("--ypr", 3), ("--quat", 4), ("--quat-wxyz", 4), ("--axis-angle", 4), ("--look-at", 3)]


def run(capsys, *argv):
    code = main(list(argv), clock=simulator.VirtualClock())
    out, err = capsys.readouterr()
    return code, out, err


def _move_options() -> set[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    move = sub.choices["move"]
    every = {s for a in move._actions for s in a.option_strings} - {"-h", "--help"}
    return every - {s for flags, _ in GLOBAL_OPTIONS for s in flags}


def test_the_flag_list_is_every_orientation_option_of_move():
    assert {flag for flag, _ in FLAGS} == {o.flag for o in ORIENTATION_FLAGS}
    others = {"--duration", "--speed", "--relative", "--dry-run", "--record", "--live-view"}
    assert _move_options() == {flag for flag, _ in FLAGS} | others
    assert {(o.flag, o.count) for o in ORIENTATION_FLAGS} == set(FLAGS)


@pytest.mark.parametrize(("flag", "count"), FLAGS)
def test_too_few_numbers_names_the_flag(capsys, flag, count):
    code, _, err = run(capsys, "--config", SIM, "move", flag, "1,2")
    assert code == 2
    assert f"error: {flag} '1,2': expected {count} numbers, got 2" in err


@pytest.mark.parametrize(("flag", "count"), FLAGS)
def test_not_a_number_names_the_flag(capsys, flag, count):
    value = ",".join(["x"] * count)
    code, _, err = run(capsys, "--config", SIM, "move", flag, value)
    assert code == 2
    assert f"error: {flag} {value!r}: expected {count} comma-separated numbers" in err


@pytest.mark.parametrize(("flag", "count"), FLAGS)
def test_a_non_finite_number_names_the_flag(capsys, flag, count):
    value = ",".join(["1"] * (count - 1) + ["inf"])
    code, _, err = run(capsys, "--config", SIM, "move", flag, value)
    assert code == 2
    assert f"error: {flag} {value!r}: numbers must be finite" in err


@pytest.mark.parametrize(
    ("flag", "value", "words"),
    [
        ("--quat", "0,0,0,0", "zero quaternion"),
        ("--quat-wxyz", "0,0,0,0", "zero quaternion"),
        ("--axis-angle", "0,0,0,30", "the axis [0.0, 0.0, 0.0] has zero length"),
        ("--look-at", "0,0,0", "is the origin"),
        # negative first numbers go through the FLAG=VALUE rewrite
        ("--axis-angle", "-0,0,0,-30", "has zero length"),
        ("--look-at", "-0,-0,-0", "is the origin"),
    ],
)
def test_a_value_that_is_no_orientation_names_the_flag(capsys, flag, value, words):
    code, _, err = run(capsys, "--config", SIM, "move", flag, value)
    assert code == 2
    assert err.startswith(f"error: {flag}: ")
    assert words in err


@pytest.mark.parametrize("flag", [flag for flag, _ in FLAGS])
def test_no_message_spells_a_flag_with_an_underscore(capsys, flag):
    count = dict(FLAGS)[flag]
    for value in ("1,2", ",".join(["0"] * count)):
        _, _, err = run(capsys, "--config", SIM, "move", flag, value)
        assert "--quat_wxyz" not in err and "--axis_angle" not in err and "--look_at" not in err


def test_two_orientation_flags_name_every_flag(capsys):
    code, _, err = run(capsys, "--config", SIM, "move", "--ypr", "1,2,3", "--quat", "0,0,0,1")
    assert code == 2
    assert "exactly one of --ypr, --quat, --quat-wxyz, --axis-angle, --look-at" in err


def test_move_help_lists_every_flag_as_typed(capsys):
    code, out, _ = run(capsys, "move", "--help")
    assert code == 0
    for flag, _ in FLAGS:
        assert flag in out


def test_a_waypoint_file_still_names_file_and_key(capsys, tmp_path):
    tour = tmp_path / "tour.toml"
    tour.write_text("[[waypoint]]\nlook_at = [0, 0, 0]\n")
    code, _, err = run(capsys, "--config", SIM, "run", str(tour))
    assert code == 2
    assert f"error: {tour}: waypoint[0].look_at: look_at target" in err
    assert err.count("look_at target") == 1
