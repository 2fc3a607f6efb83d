"""The CLI's habits, each as a user met it broken (issue 25): one JSON document whatever
happens, a torque note said once, "did you mean" wherever a name can be misspelt, help that
shows the formats, no Python ``None`` in a message, an interrupt that says what was moving.
In-process on the simulator's virtual clock (the ``cli`` fixture, schema-validated JSON)."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"


def test_json_version_is_a_document(cli, validate):
    code, out, _ = cli("--json", "--version")
    doc = json.loads(out)
    validate(doc)
    assert code == 0 and doc["ok"] is True and doc["version"] == gimbalctl.__version__


@pytest.mark.parametrize(
    ("argv", "command", "words"),
    [
        (["--json", "move", "--sped", "10"], "move", "did you mean '--speed'?"),
        (["--json", "plan", "tour", "--cvs", "x"], "plan", "did you mean '--csv'?"),
        (["--json", "mvoe"], None, "did you mean 'move'?"),
        (["--json", "jog"], "jog", "--json does not apply"),
    ],
)
def test_usage_errors_are_a_document_naming_the_command(cli, validate, argv, command, words):
    code, out, err = cli(*argv)
    doc = json.loads(out)
    validate(doc)
    assert code == 2 and doc["ok"] is False and doc["command"] == command
    assert words in doc["error"] and words in err


def test_the_torque_note_is_printed_once(cli):
    cli("torque", "off")
    code, _, err = cli("move", "--ypr", "10,0,0")
    assert code == 0 and err.count("torque was off") == 1, err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["plan", "tuor"], "tuor: no such file, nor a packaged name (gimbal, sim, tour, zenith); "
         "did you mean 'tour'?"),
        (["--config", "nosuch", "status"], "nosuch: no such file, nor a packaged name"),
        (["--config", "simm", "status"], "did you mean 'sim'?"),
    ],
)
def test_did_you_mean_a_packaged_name(cli, argv, words):
    code, _, err = cli(*argv)
    assert code == 2 and words in err, err


def test_did_you_mean_a_waypoint_key_and_a_config_key(cli, tmp_path):
    waypoints = tmp_path / "w.toml"
    waypoints.write_text("[[waypoint]]\nypr = [10, 0, 0]\n")
    code, _, err = cli("--config", str(SIM), "plan", str(waypoints))
    assert code == 2
    assert f"{waypoints}: waypoint[0].ypr: unknown key; did you mean 'ypr_deg'?" in err
    config = tmp_path / "c.toml"
    config.write_text(SIM.read_text().replace('port = "sim"', 'prot = "sim"'))
    code, _, err = cli("--config", str(config), "status")
    assert code == 2 and f"{config}: bus.prot: unknown key: did you mean 'port'?" in err, err


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("latency_timer_ms = 1", "latency_timer_ms = 99", "[0, 16] ms"),
        ("retries = 2", "retries = 11", "[0, 10]"),
        ("settle_timeout_s = 2.0", "settle_timeout_s = -1", "(0, 60] s"),
    ],
)
def test_no_python_none_in_a_range_message(cli, tmp_path, old, new, words):
    config = tmp_path / "c.toml"
    config.write_text(SIM.read_text().replace(old, new))
    code, _, err = cli("--config", str(config), "status")
    assert code == 2 and words in err and "None" not in err, err


def test_track_help_shows_the_line_format_and_jog_help_the_keys(cli):
    code, out, _ = cli("track", "--help")
    assert code == 0
    for key in ('{"ypr_deg": [yaw, pitch, roll]}', '{"quat": [x, y, z, w]}', '"look_at"',
                '"rate_deg_s"', '"frame"'):
        assert key in out
    code, out, _ = cli("jog", "--help")
    assert code == 0 and "Shift+arrows" in out and "[ ]  roll" in out and "q quit" in out


class Bytes(io.BytesIO):
    def __init__(self, data: bytes, after: int) -> None:
        super().__init__(data)
        self.after = after  # readline calls before the Ctrl-C

    def readline(self, size=-1):
        if self.after == 0:
            raise KeyboardInterrupt
        self.after -= 1
        return super().readline(size)


class Stdin:
    def __init__(self, raw):
        self.buffer = raw


def test_an_interrupt_while_holding_still_does_not_say_braked(monkeypatch, capsys):
    """track with no input then Ctrl-C: the gimbal was holding still; right after a target
    line it was moving (braked)."""
    monkeypatch.setattr(sys, "stdin", Stdin(Bytes(b"", 0)))
    code = main(["--config", str(SIM), "track"], clock=simulator.VirtualClock())
    err = capsys.readouterr().err
    assert code == 130 and "interrupted: the gimbal was holding still and holds at yaw" in err
    assert "braked" not in err
    monkeypatch.setattr(sys, "stdin", Stdin(Bytes(b'{"ypr_deg": [60, 0, 0]}\n', 1)))
    code = main(["--config", str(SIM), "track"], clock=simulator.VirtualClock())
    err = capsys.readouterr().err
    assert code == 130 and "interrupted: the move was braked and stopped at yaw" in err
