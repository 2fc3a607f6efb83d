"""Every example marked ``<!-- example -->`` in the README and in ``docs/*.md`` runs, from a
temporary directory (not the clone: the examples name the packaged configs), and its own
assertions hold.

A marked block is the fenced block right after the marker line. ``python`` blocks run
in-process with :func:`gimbalctl.open` on the simulator's virtual clock (a 10 s move takes
milliseconds); ``bash`` blocks run in ``bash -euo pipefail`` with the installed ``gimbalctl``
first on ``PATH``, a deadline, and must exit 0 without a traceback. Documents added later by
other wings are picked up by the glob; an unmarked block is not run (a server that waits for
Ctrl-C, a hardware port).
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import gimbalctl
import simulator

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARKED = re.compile(r"^<!-- example -->\n```(\w+)\n(.*?)^```", flags=re.M | re.S)


def _examples() -> list[tuple[str, str, str]]:
    """(document:line, language, code) of every marked block."""
    found = []
    for doc in DOCUMENTS:
        text = doc.read_text(encoding="utf-8")
        for match in MARKED.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            found.append((f"{doc.relative_to(ROOT)}:{line}", match[1], match[2]))
    return found


EXAMPLES = _examples()


def test_the_readme_and_the_docs_have_marked_examples():
    where = {name.split(":")[0] for name, _, _ in EXAMPLES}
    assert {"README.md", "docs/api.md", "docs/live.md", "docs/cli.md"} <= where, where
    assert all(language in ("python", "bash") for _, language, _ in EXAMPLES)


@pytest.mark.parametrize(("where", "language", "code"), EXAMPLES, ids=[e[0] for e in EXAMPLES])
def test_example_runs_outside_the_clone(where, language, code, monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)  # no config/ here
    if language == "python":
        real_open = gimbalctl.open

        def on_virtual_clock(*args, **kwargs):
            return real_open(*args, clock=simulator.VirtualClock(), **kwargs)

        monkeypatch.setattr(gimbalctl, "open", functools.wraps(real_open)(on_virtual_clock))
        exec(compile(code, where, "exec"), {"__name__": "__example__"})
        return
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    run = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert run.returncode == 0, f"{where}: exit {run.returncode}\n{run.stdout}\n{run.stderr}"
    assert "Traceback" not in run.stderr, run.stderr


#: Documents other wings write in this round (issues 21-24, 26): a link to one is checked once
#: the file exists.
COMING = {"ros2.md", "simulator.md", "bringup.md", "mavlink.md", "recording.md", "testing.md"}
LINK = re.compile(r"\]\(([^)#:]+\.md)(#[^)]*)?\)")


def test_every_link_between_the_documents_resolves():
    broken = []
    for doc in DOCUMENTS:
        for target, _anchor in LINK.findall(doc.read_text(encoding="utf-8")):
            path = (doc.parent / target).resolve()
            if not path.exists() and path.name not in COMING:
                broken.append(f"{doc.relative_to(ROOT)} -> {target}")
    assert not broken, broken
