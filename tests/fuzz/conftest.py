"""Fixtures for the fuzz and security tests: repo paths, a scratch directory, an audit recorder.

Example counts scale with the environment variable ``GIMBALCTL_FUZZ_SCALE`` (default 1; e.g.
``GIMBALCTL_FUZZ_SCALE=20 python -m pytest tests/fuzz`` for a long run); each module reads it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Events that mean "a process or shell was started".
_PROCESS_EVENTS = frozenset(
    {"subprocess.Popen", "os.system", "os.exec", "os.posix_spawn", "os.spawn", "os.fork",
     "os.forkpty", "pty.spawn", "os.startfile"}
)


class AuditLog:
    """Records ``open`` and process-start audit events while :attr:`active`."""

    def __init__(self) -> None:
        self.active = False
        self.opened: list[str] = []
        self.processes: list[tuple[str, tuple]] = []

    def __call__(self, event: str, args: tuple) -> None:
        if not self.active:
            return
        if event == "open":
            path = args[0]
            if isinstance(path, bytes | str):
                self.opened.append(path.decode(errors="replace") if isinstance(path, bytes)
                                   else path)
        elif event in _PROCESS_EVENTS:
            self.processes.append((event, args))

    def outside(self, allowed: set[Path]) -> list[str]:
        """Opened paths that are neither in ``allowed`` nor Python code (lazy imports)."""
        code_roots = [Path(p).resolve() for p in sys.path if p] + [ROOT / "gimbalctl",
                                                                   ROOT / "simulator"]
        allowed_resolved = {p.resolve() for p in allowed}
        bad = []
        for name in self.opened:
            p = Path(name).resolve()
            if p in allowed_resolved:
                continue
            if p.suffix in {".py", ".pyc", ".so", ".pth"} and any(
                p.is_relative_to(r) for r in code_roots
            ):
                continue
            if p.is_dir() and any(p.is_relative_to(r) for r in code_roots):
                continue  # the import system lists package directories
            bad.append(name)
        return bad


_AUDIT = AuditLog()
sys.addaudithook(_AUDIT)  # hooks cannot be removed; it does nothing while inactive


@pytest.fixture
def audit() -> Iterator[AuditLog]:
    """An :class:`AuditLog`, empty; call ``with recording(audit):`` to record."""
    _AUDIT.opened.clear()
    _AUDIT.processes.clear()
    _AUDIT.active = False
    yield _AUDIT
    _AUDIT.active = False


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def scratch(tmp_path_factory) -> Path:
    """A session-wide scratch directory (hypothesis cannot use the per-test ``tmp_path``)."""
    return tmp_path_factory.mktemp("fuzz")
