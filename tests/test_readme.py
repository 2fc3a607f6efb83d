"""The README's Python example runs, on the simulator's virtual clock, from a directory that
is not the repository (it names its config by the packaged name)."""

import functools
import re
from pathlib import Path

import gimbalctl
import simulator

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(monkeypatch, capsys, tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has no Python example"
    opened = []

    def open_on_virtual_clock(*args, **kwargs):
        gimbal = real_open(*args, clock=simulator.VirtualClock(), **kwargs)
        opened.append(gimbal)
        return gimbal

    real_open = gimbalctl.open
    monkeypatch.setattr(gimbalctl, "open", functools.wraps(real_open)(open_on_virtual_clock))
    monkeypatch.chdir(tmp_path)  # no config/ here
    exec(compile(blocks[0], str(README), "exec"), {})
    assert "yaw" in capsys.readouterr().out
    assert opened and opened[0].simulator is not None
    assert [opened[0].simulator.servo(i).present_position for i in (1, 2, 3)] == [2048] * 3
