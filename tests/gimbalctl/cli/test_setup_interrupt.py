"""An interactive ``gimbalctl setup`` interrupted at each of its prompts (end of input, a real
SIGINT, a real SIGTERM), or failing at a later joint, leaves the config and the servos
consistent (issue 22): every servo that was set up is where the config says, every other is as
it came out of the box. In-process on the factory-fresh simulator (virtual clock); the servos
outlive the command as real ones do (one prepared gimbal is handed to the CLI)."""

from __future__ import annotations

import os
import shutil
import signal
import tomllib
from pathlib import Path

import pytest

import gimbalctl
import simulator
from gimbalctl.cli import main
from gimbalctl.cli import setup as setup_cli
from gimbalctl.formats import configedit

ROOT = Path(__file__).resolve().parents[3]
IDS = {"yaw": 11, "pitch": 12, "roll": 13}
TARGET_BAUD = 2_000_000  # not the config's 1,000,000: a stranded servo would show
JOINTS = list(IDS)


@pytest.fixture
def config(tmp_path) -> Path:
    path = tmp_path / "gimbal.toml"
    shutil.copy(ROOT / "config" / "sim.toml", path)
    text = path.read_text()
    for name, sid in IDS.items():
        text = text.replace(f'name = "{name}"\nid = {sid - 10}', f'name = "{name}"\nid = {sid}')
    path.write_text(text)
    assert [j["id"] for j in tomllib.loads(text)["joint"]] == list(IDS.values())
    return path


@pytest.fixture
def box(config, monkeypatch):
    """The gimbal every command of the test gets; its servos factory-fresh, in the box."""
    g = gimbalctl.open(config, clock=simulator.VirtualClock(), connect=False)
    g.simulator.factory_fresh()

    def open_shared(path=None, port=None, *, clock=None, connect=True):
        g.reload_config(path)
        return g

    monkeypatch.setattr(gimbalctl, "open", open_shared)
    return g


def interrupt_at(k: int, how: str):
    """An ``ask`` that answers Enter until prompt ``k`` (0: yaw), then interrupts there."""
    asked = []

    def ask(question: str) -> str:
        asked.append(question)
        if len(asked) - 1 < k:
            return ""
        if how == "eof":
            raise EOFError
        os.kill(os.getpid(), signal.SIGINT if how == "sigint" else signal.SIGTERM)
        for _ in range(10_000_000):  # the handler raises at the next bytecode
            pass
        raise AssertionError(f"{how} was not delivered")

    return ask


def assert_consistent(g, config: Path, set_up: int) -> None:
    doc = tomllib.loads(config.read_text())
    expected_baud = TARGET_BAUD if set_up else 1_000_000
    assert doc["bus"]["baudrate"] == expected_baud
    ids = [j["id"] for j in doc["joint"]]
    assert ids == list(IDS.values())  # the config's IDs stay; set-up servos took them
    servos = [(s.id, s.baudrate) for s in g.simulator.servos]
    done = [(IDS[n], TARGET_BAUD) for n in JOINTS[:set_up]]
    assert servos[:set_up] == done  # where the config says
    assert all(where == (1, 57_600) for where in servos[set_up:])  # untouched, fresh
    assert len(servos) in (set_up, set_up + 1)


@pytest.mark.parametrize("how", ["eof", "sigint", "sigterm"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_an_interrupted_setup_strands_no_servo(box, config, monkeypatch, capsys, k, how):
    monkeypatch.setattr(setup_cli, "ask", interrupt_at(k, how))
    code = main(["--config", str(config), "setup", "--baud", str(TARGET_BAUD)],
                clock=simulator.VirtualClock())
    _out, err = capsys.readouterr()
    assert code == {"eof": 2, "sigint": 130, "sigterm": 143}[how], err
    assert "Traceback" not in err
    if k:
        assert f"has what was done ({', '.join(JOINTS[:k])})" in err
    assert_consistent(box, config, k)
    # and a second run finishes the job from there
    monkeypatch.setattr(setup_cli, "ask", lambda question: "")
    code = main(["--config", str(config), "setup", "--baud", str(TARGET_BAUD)],
                clock=simulator.VirtualClock())
    _out, err = capsys.readouterr()
    assert code == 0, err
    assert_consistent(box, config, 3)


def test_a_config_that_cannot_be_written_puts_the_servo_back(box, config, monkeypatch, capsys):
    monkeypatch.setattr(setup_cli, "ask", lambda question: "")
    real = configedit.edit_config
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # pitch's write
            raise OSError(28, "No space left on device")
        return real(*args, **kwargs)

    monkeypatch.setattr(configedit, "edit_config", failing)
    code = main(["--config", str(config), "setup", "--baud", str(TARGET_BAUD)],
                clock=simulator.VirtualClock())
    _out, err = capsys.readouterr()
    assert code != 0 and "No space left on device" in err
    assert "put the servo back: ID 1 XM430-W350" in err
    assert_consistent(box, config, 1)  # yaw written; pitch back in its factory state
