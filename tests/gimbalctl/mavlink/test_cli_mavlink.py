"""``gimbalctl mavlink`` refuses bad input before anything moves (exit codes of dispatch.py)."""

import socket
import tomllib
from pathlib import Path

import pytest

import simulator
from gimbalctl.cli import main
from gimbalctl.cli.mavlink import DEFAULT_URL
from gimbalctl.mavlink import DEFAULT_URL as WING_DEFAULT_URL

SIM = Path(__file__).resolve().parents[3] / "config" / "sim.toml"


def write_config(tmp_path, extra):
    path = tmp_path / "g.toml"
    path.write_text(SIM.read_text() + "\n" + extra)
    tomllib.loads(path.read_text())
    return path


def test_the_cli_default_url_is_the_wings():
    assert DEFAULT_URL == WING_DEFAULT_URL == "udpin:127.0.0.1:14560"


def test_a_bad_mavlink_section_exits_2_naming_file_and_key(tmp_path, capsys):
    path = write_config(tmp_path, "[mavlink]\nsystem_id = 0\n")
    assert main(["--config", str(path), "mavlink"], clock=simulator.VirtualClock()) == 2
    err = capsys.readouterr().err
    assert "g.toml" in err and "mavlink.system_id" in err


def test_a_bad_url_exits_2(capsys):
    assert main(["mavlink", "--url", "bogus:thing"], clock=simulator.VirtualClock()) == 2
    assert "--url 'bogus:thing'" in capsys.readouterr().err


def test_a_busy_address_exits_4(capsys):
    holder = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        code = main(["mavlink", "--url", f"tcpin:127.0.0.1:{port}"], clock=simulator.VirtualClock())
    finally:
        holder.close()
    assert code == 4
    assert "in use" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["mavlink", "--help"]])
def test_help_lists_the_url(argv, capsys):
    assert main(argv) == 0
    assert "udpin:127.0.0.1:14560" in capsys.readouterr().out
