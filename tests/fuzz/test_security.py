"""Security: the TCP simulator binds loopback only; config and waypoint files are data only;
the CLI never runs a shell, and shell metacharacters in its arguments are just data.
"""

from __future__ import annotations

import ast
import contextlib
import inspect
import io
import json
import os
import re
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator
from gimbalctl.cli import main
from gimbalctl.errors import ConfigError
from gimbalctl.formats.config import load_config
from gimbalctl.formats.waypoints import load_waypoints
from simulator.server import tcp_listener

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "config" / "sim.toml"
TOUR = ROOT / "config" / "tour.toml"
SCALE = float(os.environ.get("GIMBALCTL_FUZZ_SCALE", "1"))
PACKAGES = ("gimbalctl", "simulator")


def _sources(*packages: str) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py"))


def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(argv, clock=simulator.VirtualClock())
    return code, out.getvalue(), err.getvalue()


@contextlib.contextmanager
def recording(audit):
    """Record audit events (opens, process starts) inside the block."""
    audit.opened.clear()
    audit.processes.clear()
    audit.active = True
    try:
        yield audit
    finally:
        audit.active = False


# ------------------------------------------------------------------------------ TCP: loopback
def test_tcp_listener_binds_loopback_and_takes_no_host():
    """``tcp_listener`` has no host parameter and listens on 127.0.0.1 only."""
    assert list(inspect.signature(tcp_listener).parameters) == ["port"]
    with tcp_listener(0) as sock:
        host, port = sock.getsockname()
        assert host == "127.0.0.1" and port > 0
        assert sock.family == socket.AF_INET


def test_every_bind_in_the_packages_is_loopback():
    """Scanning the source: each ``.bind(...)`` call binds the literal address 127.0.0.1."""
    binds = []
    for path in _sources(*PACKAGES):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "bind"):
                binds.append(path.name)
                address = node.args[0] if node.args else None
                assert isinstance(address, ast.Tuple), f"{path}:{node.lineno}: bind({address})"
                host = address.elts[0]
                assert isinstance(host, ast.Constant) and host.value == "127.0.0.1", (
                    f"{path}:{node.lineno}: binds {ast.unparse(host)}")
    assert binds == ["server.py"]


def _non_loopback_ipv4() -> str | None:
    """An IPv4 address of this host that is not loopback (None if it has none)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.connect(("192.0.2.1", 9))  # TEST-NET-1: no packet is sent for UDP connect
            address = probe.getsockname()[0]
    except OSError:
        return None
    return None if address.startswith("127.") or address == "0.0.0.0" else address


def test_the_listener_is_unreachable_from_a_non_loopback_address():
    """Connecting to the listener's port on the host's LAN address is refused."""
    address = _non_loopback_ipv4()
    if address is None:
        pytest.skip("this host has no non-loopback IPv4 address")
    with tcp_listener(0) as sock:
        port = sock.getsockname()[1]
        with socket.socket() as client:
            client.settimeout(2.0)
            with pytest.raises(OSError, match=r"refused|unreachable|timed out|No route to host"):
                client.connect((address, port))


@pytest.mark.parametrize("argv", [["--host", "0.0.0.0"], ["--bind", "0.0.0.0"],
                                  ["--tcp", "0.0.0.0:5000"], ["--tcp", "192.168.1.2"]])
def test_no_way_to_ask_the_simulator_for_another_host(capsys, argv):
    """``python -m simulator`` and ``gimbalctl sim`` have no host option: a usage error."""
    from simulator import main as sim_main

    with pytest.raises(SystemExit, match=r"^2$") as info:
        sim_main(["--config", str(SIM), "--tcp", "0", *argv] if argv[0] != "--tcp"
                 else ["--config", str(SIM), *argv])
    assert info.value.code == 2
    code, _, err = _run_cli(["sim", "--tcp", "0", *argv] if argv[0] != "--tcp" else
                            ["sim", *argv])
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1
    capsys.readouterr()


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                local, state = fields[1], fields[3]
                if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:
                    found.append(local.rsplit(":", 1)[0])
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_the_tcp_server_process_listens_on_loopback_only(first_line):
    """``python -m simulator --tcp 0``: the kernel's socket table shows 127.0.0.1 only."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "simulator", "--config", str(SIM), "--tcp", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        assert proc.stdout is not None
        line = first_line(proc.stdout, 20.0, proc).strip()
        assert line.startswith("socket://127.0.0.1:")
        port = int(line.rsplit(":", 1)[1])
        deadline = time.monotonic() + 5.0
        while not (addresses := _listening(port)) and time.monotonic() < deadline:
            time.sleep(0.02)  # a separate process: wall clock
        assert addresses == ["0100007F"]  # 127.0.0.1, little-endian hex; nothing on tcp6
    finally:
        proc.terminate()
        proc.wait(10)


# ------------------------------------------------------------------------------ files: data only
def test_config_modules_read_files_only_through_read_toml():
    """config, tomlreader, waypoints and files have no eval/exec/import tricks and one file
    read (files.py's open_regular, which read_toml calls)."""
    banned_calls = {"eval", "exec", "compile", "__import__", "import_module", "read_text",
                    "read_bytes", "load", "system", "popen", "expanduser", "expandvars"}
    reads = []
    for name in ("formats/config.py", "formats/tomlreader.py", "formats/waypoints.py", "files.py"):
        tree = ast.parse((ROOT / "gimbalctl" / name).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                modules = [a.name for a in node.names] + [getattr(node, "module", "") or ""]
                assert not {"importlib", "pickle", "marshal", "subprocess", "shelve"} & {
                    m.split(".")[0] for m in modules}, f"{name}: imports {modules}"
            if isinstance(node, ast.Call):
                func = node.func
                called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                assert called not in banned_calls, f"{name}:{node.lineno}: {ast.unparse(node)}"
                if called == "open":
                    reads.append(name)
    assert reads == ["files.py"]  # open_regular's one os.open (read_regular bounds the read)


PATH_VALUES = ["../../etc/passwd", "/etc/passwd", "~/.ssh/id_rsa", "file:///etc/passwd",
               "$(touch {pwned})", "`touch {pwned}`", "; touch {pwned}", "{other}",
               "__import__('os').system('touch {pwned}')", "!include {other}"]


_CONFIG_EDITS = {  # key -> (text to replace in config/sim.toml, or None to insert; after)
    "bus.port": ('port = "sim"', None),
    "joint.name": ('name = "yaw"', None),
    "joint.model": ('model = "XM430-W350"', None),
    "gimbal.sequence": ('sequence = "ZYX"', None),
    "include": (None, ""),
    "bus.include": (None, "[bus]\n"),
    "joint.include": (None, "[[joint]]\n"),
    "simulator.include": (None, "[simulator]\n"),
}


@pytest.mark.parametrize("value", PATH_VALUES)
@pytest.mark.parametrize("key", sorted(_CONFIG_EDITS))
def test_config_strings_that_look_like_paths_or_code_are_never_used(scratch, audit, key, value):
    """A path or code in any key opens nothing but the config file and runs nothing."""
    pwned, other = scratch / "pwned", scratch / "other.toml"
    other.write_text("[bus]\nport = 'sim'\n")
    literal = json.dumps(value.format(pwned=pwned, other=other))  # a TOML basic string
    old, after = _CONFIG_EDITS[key]
    raw = SIM.read_text(encoding="utf-8")
    leaf = key.rpartition(".")[2]
    if old is not None:
        assert old in raw
        raw = raw.replace(old, f"{leaf} = {literal}", 1)
    else:
        at = raw.index(after) + len(after) if after else 0
        raw = raw[:at] + f"{leaf} = {literal}\n" + raw[at:]
    path = scratch / "paths.toml"
    path.write_text(raw, encoding="utf-8")
    load_config(SIM)  # warm caches (lazy imports) before recording
    with recording(audit):
        try:
            load_config(path, env={})
        except ConfigError as exc:
            assert str(path) in str(exc)
    assert audit.outside({path}) == []
    assert audit.processes == []
    assert not pwned.exists()


@pytest.mark.parametrize("value", PATH_VALUES)
@pytest.mark.parametrize("key", ["include", "waypoint.include", "waypoint.ypr_deg",
                                 "waypoint.look_at", "smooth"])
def test_waypoint_strings_that_look_like_paths_or_code_are_never_used(scratch, audit, key,
                                                                       value):
    """A waypoint file naming other files or code: a ConfigError, nothing opened or run."""
    pwned, other = scratch / "pwned", scratch / "other.toml"
    other.write_text("[[waypoint]]\nypr_deg = [0, 0, 0]\n")
    text = json.dumps(value.format(pwned=pwned, other=other))
    if key.startswith("waypoint."):
        leaf = key.split(".", 1)[1]
        raw = f"[[waypoint]]\n{leaf} = {text}\n"
        if leaf == "include":
            raw += "ypr_deg = [0, 0, 0]\n"
    else:
        raw = f"{key} = {text}\n[[waypoint]]\nypr_deg = [0, 0, 0]\n"
    path = scratch / "paths-waypoints.toml"
    path.write_text(raw, encoding="utf-8")
    load_waypoints(TOUR)  # warm caches
    with recording(audit), pytest.raises(ConfigError, match=re.escape(f"{path}: ")) as info:
        load_waypoints(path)
    assert str(path) in str(info.value)
    assert audit.outside({path}) == []
    assert audit.processes == []
    assert not pwned.exists()


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
@pytest.mark.parametrize("command", [["status"], ["plan", "/dev/zero"]])
def test_an_endless_file_is_refused_not_read_into_memory(command):
    """``--config /dev/zero`` or ``plan /dev/zero``: exit 2, not a regular file (was
    MemoryError, then "too large" after reading 16 MiB of it)."""
    argv = ["--config", "/dev/zero", *command] if command == ["status"] else [
        "--config", str(SIM), *command]
    code, _, err = _run_cli(argv)
    assert code == 2 and err == "error: /dev/zero: cannot read the file: it is a character " \
        "device, not a regular file\n"


@pytest.mark.parametrize("where", ["config", "waypoints"])
def test_a_fifo_is_refused_at_once_not_waited_on(scratch, where):
    """A FIFO as ``--config`` or as a waypoint file: exit 2 naming it, without waiting for a
    writer (it used to block in open() forever). The subprocess has a deadline."""
    fifo = scratch / f"pipe-{where}.toml"
    os.mkfifo(fifo)
    argv = ["--config", str(fifo), "status"] if where == "config" else [
        "--config", str(SIM), "plan", str(fifo)]
    run = subprocess.run([sys.executable, "-m", "gimbalctl", *argv], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr == f"error: {fifo}: cannot read the file: it is a FIFO (named pipe), " \
        "not a regular file\n"


def test_the_size_limit_is_exact(scratch, monkeypatch):
    """A file of MAX_FILE_BYTES loads; one byte more is a ConfigError naming the file."""
    import gimbalctl.formats.tomlreader as tomlreader

    path = scratch / "sized.toml"
    path.write_bytes(b"smooth = true\n[[waypoint]]\nypr_deg = [0, 0, 0]\n")
    monkeypatch.setattr(tomlreader, "MAX_FILE_BYTES", path.stat().st_size)
    assert load_waypoints(path).smooth is True
    path.write_bytes(path.read_bytes() + b" ")
    with pytest.raises(ConfigError, match="too large") as info:
        load_waypoints(path)
    assert str(path) in str(info.value)


def test_plan_opens_only_the_config_and_the_waypoint_file(scratch, audit):
    """``gimbalctl --config C plan W`` reads C and W and no other data file, starts nothing."""
    _run_cli(["--config", str(SIM), "plan", str(TOUR)])  # warm lazy imports
    with recording(audit):
        code, _, err = _run_cli(["--config", str(SIM), "plan", str(TOUR)])
    assert code == 0, err
    assert audit.outside({SIM, TOUR}) == []
    assert audit.processes == []


def test_a_port_naming_a_regular_file_is_refused_without_writing(scratch):
    """``bus.port`` names a device by design; a regular file there is a BusError, untouched."""
    target = scratch / "not-a-tty"
    target.write_bytes(b"secret\n")
    code, out, err = _run_cli(["--config", str(SIM), "--port", str(target), "status"])
    assert code == 4 and out == ""
    assert err.startswith("error: port ") and err.count("\n") == 1
    assert target.read_bytes() == b"secret\n"


# ------------------------------------------------------------------------------ no shell
_SHELL_MODULES = {"subprocess", "pty", "pexpect", "sh", "commands", "popen2", "pickle",
                  "marshal", "shelve"}
_SHELL_CALLS = {"system", "popen", "spawnl", "spawnlp", "spawnv", "spawnvp", "spawnve",
                "execv", "execve", "execl", "execlp", "execvp", "execvpe", "posix_spawn",
                "posix_spawnp", "startfile", "fork", "forkpty", "eval", "exec"}


def _shell_uses(tree: ast.AST, where: str) -> list[str]:
    """Every import or call in ``tree`` that could start a process or run code."""
    found = []
    for node in ast.walk(tree):
        at = f"{where}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            names = {a.name.split(".")[0] for a in node.names} & _SHELL_MODULES
            found += [f"{at}: import {n}" for n in sorted(names)]
        elif isinstance(node, ast.ImportFrom):
            module = (node.module or "").split(".")[0]
            if module in _SHELL_MODULES:
                found.append(f"{at}: from {node.module} import ...")
            if module == "os":
                found += [f"{at}: from os import {a.name}" for a in node.names
                          if a.name in _SHELL_CALLS]
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in _SHELL_CALLS:
                found.append(f"{at}: {ast.unparse(node)[:80]}")
            found += [f"{at}: shell= argument" for kw in node.keywords if kw.arg == "shell"]
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_the_source_never_starts_a_process_or_a_shell(package):
    """Scanning gimbalctl/ and simulator/ with ``ast``: no subprocess, os.system, exec family,
    shell=True, eval or exec."""
    found = []
    for path in _sources(package):
        found += _shell_uses(ast.parse(path.read_text(encoding="utf-8")),
                             str(path.relative_to(ROOT)))
    assert found == []


@pytest.mark.parametrize("snippet", [
    "import subprocess", "from subprocess import run", "import os\nos.system('id')",
    "from os import system", "os.execvp('sh', ['sh'])", "run(['ls'], shell=True)",
    "eval(text)", "exec(code)", "import pty", "os.posix_spawn('/bin/sh', [], {})",
])
def test_the_source_scan_finds_planted_shell_uses(snippet):
    """The scan is not vacuous: each planted use is found."""
    assert _shell_uses(ast.parse(snippet), "planted")


SHELLISH = ["$(touch {pwned})", "`touch {pwned}`", "; touch {pwned}", "| touch {pwned}",
            "&& touch {pwned}", "{pwned}; rm -rf /", "'\"; touch {pwned}; \"'", "\n touch {pwned}",
            "*", "~", "$HOME", "%PATH%", "\x00touch"]


def _shell_argvs(pwned: Path) -> list[list[str]]:
    """Command lines with ``pwned`` in shell syntax."""
    out = []
    for raw in SHELLISH:
        s = raw.format(pwned=pwned)
        out += [
            ["--config", s, "status"],
            *([["--config", str(SIM), "--port", s, "status"]] if "\x00" not in s else []),
            ["--config", str(SIM), "run", s],
            ["--config", str(SIM), "plan", s],
            ["--config", str(SIM), "move", "--ypr", s],
            ["--config", str(SIM), "move", "--ypr", f"1,2,{s}"],
            ["--config", str(SIM), "move", "--look-at", s],
            ["--config", str(SIM), "torque", s],
            ["--config", str(SIM), s],
        ]
    return out


def test_shell_metacharacters_in_arguments_are_just_data(scratch, audit):
    """Every argument with $(), backticks, ;, |, && is refused as data: exit 2 or 4, one
    ``error:`` line, no process started, no file created."""
    pwned = scratch / "pwned-cli"
    _run_cli(["--config", str(SIM), "status"])  # warm lazy imports
    for argv in _shell_argvs(pwned):
        with recording(audit):
            code, _, err = _run_cli(argv)
        assert code in (2, 4), (argv, code, err)
        assert err.startswith("error: ") and err.endswith("\n"), (argv, err)
        assert err.count("error: ") == 1 and "Traceback" not in err, (argv, err)
        assert audit.processes == [], argv
        assert not pwned.exists(), argv


_TOKENS = st.sampled_from(
    ["move", "plan", "run", "status", "torque", "on", "off", "scan", "home", "--ypr", "--quat",
     "--quat-wxyz", "--axis-angle", "--look-at", "--duration", "--speed", "--json", "--port",
     "--config", str(SIM), str(TOUR), "sim", "-h", "--", "-", "=", "--ypr=", ",", "nan",
     "1,2,3", "-1,-2,-3", "0,0,0,1", "1e3,0,0", "inf,0,0", "$(id)", "`id`", ";", "|", "&&",
     "../../etc/passwd", "\x00", "é", "--csv", "--plot"]
) | st.text(max_size=10) | st.lists(
    st.floats(min_value=-1e6, max_value=1e6) | st.sampled_from([float("nan"), 0.0]),
    min_size=0, max_size=5).map(lambda xs: ",".join(repr(x) for x in xs))


@settings(max_examples=max(1, int(60 * SCALE)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(argv=st.lists(_TOKENS, max_size=6))
def test_random_command_lines_never_traceback_or_start_processes(scratch, audit, argv):
    """Random argv (no ``sim``/``demo``: they serve or tour): an exit code, no traceback, no
    process; a failure prints exactly one ``error:`` message.
    Hours-long moves are shortened (planning them to the 1,000,000-sample cap costs seconds).
    """
    if {"sim", "demo", "--csv", "--plot", "-h", "--help"} & set(argv):
        argv = [a for a in argv if a not in {"sim", "demo", "--csv", "--plot", "-h", "--help"}]
    if "--config" not in argv:
        argv = ["--config", str(SIM), *argv]
    for i, a in enumerate(argv):
        if i and argv[i - 1] in ("--duration", "--speed"):  # hours-long moves: for time
            with contextlib.suppress(ValueError):
                value = abs(float(a))
                if (argv[i - 1] == "--duration" and value > 100) or value < 1:
                    argv[i] = "2"
    with recording(audit):
        code, _, err = _run_cli(argv)
    assert isinstance(code, int) and code in (0, 2, 3, 4), (argv, code, err)
    assert audit.processes == []
    assert "Traceback" not in err
    if code:  # (an argument's own newlines or CRs are echoed raw in the message)
        assert err.count("error: ") == 1 and err.endswith("\n"), (argv, err)


# Regression (BUG-OVERFLOW, BUG-HUGEPLAN, found by these fuzzers, fixed): a NaN quaternion or
# an unbounded sample count escaped main().
@pytest.mark.parametrize("argv", [["move", "--quat", "1e200,0,0,0"],
                                  ["move", "--quat-wxyz", "0,1e308,1e308,0"],
                                  ["move", "--ypr", "1,2,3", "--duration", "1e12"]])
def test_huge_numbers_on_the_command_line(argv):
    """Exit 0, 2 or 3 with at most one error line; no ValueError / MemoryError traceback."""
    try:
        code, _, err = _run_cli(["--config", str(SIM), *argv])
    except Exception as exc:
        pytest.fail(f"{type(exc).__name__}: {exc}")
    assert code in (0, 2, 3)
    assert code == 0 or err.count("error: ") == 1


# Regression (BUG-NULPORT, found by these fuzzers, fixed in ports.open_port): a port name
# with a NUL byte made pyserial raise ValueError ("embedded null byte").
def test_a_port_name_with_a_nul_byte():
    """``--port "\\x00"``: a bad argument, exit 2 with one error line naming the port."""
    try:
        code, _, err = _run_cli(["--config", str(SIM), "--port", "/dev/tty\x00S0", "status"])
    except Exception as exc:
        pytest.fail(f"{type(exc).__name__}: {exc}")
    assert code == 2 and err.count("error: ") == 1 and err.count("\n") == 1
    assert err.startswith("error: --port: '/dev/tty\\x00S0' contains a NUL byte")
