"""The README's live-control example runs as written, on the simulator's virtual clock, and
does what its comments say."""

import functools
import re
from pathlib import Path

import numpy as np

import gimbalctl
import simulator

README = Path(__file__).resolve().parents[3] / "README.md"


def test_readme_live_control_example_runs(monkeypatch, capsys):
    section = README.read_text().split("## Live control", 1)[1]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S)
    assert block, "the README's live-control section has no Python example"
    opened = []
    real_open = gimbalctl.open

    def open_on_virtual_clock(*args, **kwargs):
        gimbal = real_open(*args, clock=simulator.VirtualClock(), **kwargs)
        opened.append(gimbal)
        return gimbal

    monkeypatch.setattr(gimbalctl, "open", functools.wraps(real_open)(open_on_virtual_clock))
    monkeypatch.chdir(README.parent)
    exec(compile(block[1], str(README), "exec"), {})
    assert capsys.readouterr().out.startswith("idle")
    g = opened[0]
    held = [g.simulator.servo(i).present_position for i in (1, 2, 3)]
    assert np.allclose(held, [2048 + 10 * 4096 / 360, 2048, 2048], atol=1)  # move_to(10°)
