"""The house rules of the source tree, read from the code itself (static, with ``ast``).

- no import circle in ``gimbalctl/`` or ``simulator/`` (imports inside functions and under
  ``TYPE_CHECKING`` count: a circle dodged by a late import is still a circle);
- no private name (``_x``) imported from another module;
- no source file over 600 lines, at most ten modules directly in ``gimbalctl/``;
- one module paces the bus (``control/cycle.py``: the only caller of the driver's
  ``write_goals`` and the only ``sleep`` of a control period); no mixin classes on ``Gimbal``;
  front ends (the CLI, MAVLink) never import the driver;
- the wings import one way (docs/conventions.md, Layout): rotation maths knows nothing of
  planning, buses or files; planning nothing of buses; the driver nothing of quaternions or
  planning; nothing in ``gimbalctl/`` but ``gimbal.py`` and the CLI imports ``simulator``
  (and those only its public names); ``simulator/`` imports nothing of gimbalctl; the CLI only
  the public API.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gimbalctl", "simulator")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [alias.name for alias in node.names]
            found.append((base, names, node.lineno))
    return found


def _edges() -> dict[str, set[str]]:
    """Module -> the project modules it imports (a submodule named in ``from pkg import sub``
    counts as that submodule)."""
    edges: dict[str, set[str]] = {name: set() for name in MODULES}
    for name, path in MODULES.items():
        for base, names, _ in _imports(name, path):
            targets = [f"{base}.{n}" for n in names if f"{base}.{n}" in MODULES]
            if base in MODULES and (not names or len(targets) < len(names)):
                targets.append(base)
            edges[name].update(t for t in targets if t != name)
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    assert _cycles(_edges()) == []


def test_no_private_name_imported_across_modules():
    bad = []
    for name, path in MODULES.items():
        for base, names, line in _imports(name, path):
            if base.split(".")[0] not in PACKAGES:
                continue
            bad += [f"{path.relative_to(ROOT)}:{line}: {base}.{n}" for n in names
                    if n.startswith("_") and not n.startswith("__")]
            if any(part.startswith("_") and not part.startswith("__")
                   for part in base.split(".")):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {base}")
    assert bad == []


def test_no_source_file_over_600_lines():
    long = {str(p.relative_to(ROOT)): n for p in MODULES.values()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600}
    assert long == {}


def test_at_most_eleven_modules_at_the_top_of_gimbalctl():
    """The few that join the wings (Gimbal, the settings, the servo map, bring-up, services,
    telemetry) and the leaves every wing may use (errors, clock, files)."""
    top = sorted(p.name for p in (ROOT / "gimbalctl").glob("*.py"))
    assert len(top) <= 11, top


def _wing(module: str) -> str:
    """``gimbalctl.<wing>`` for a module in a subpackage, ``simulator`` for the whole simulator,
    else the module itself (the top-level joining modules)."""
    parts = module.split(".")
    if parts[0] == "simulator":
        return "simulator"
    return ".".join(parts[:2]) if len(parts) > 2 or (ROOT / "/".join(parts)).is_dir() else module


# what each wing must not import (a prefix of a module name)
FORBIDDEN = {
    "gimbalctl.rotation": ("gimbalctl.planning", "gimbalctl.dynamixel", "gimbalctl.formats",
                           "gimbalctl.cli", "gimbalctl.control", "gimbalctl.gimbal",
                           "gimbalctl.servo_map", "simulator"),
    "gimbalctl.planning": ("gimbalctl.dynamixel", "gimbalctl.formats", "gimbalctl.cli",
                           "gimbalctl.control", "gimbalctl.gimbal", "gimbalctl.servo_map",
                           "simulator"),
    "gimbalctl.dynamixel": ("gimbalctl.rotation", "gimbalctl.planning", "gimbalctl.formats",
                            "gimbalctl.cli", "gimbalctl.control", "gimbalctl.gimbal",
                            "gimbalctl.servo_map", "simulator"),
    "gimbalctl.formats": ("gimbalctl.dynamixel.bus", "gimbalctl.cli", "gimbalctl.control",
                          "gimbalctl.gimbal", "simulator"),
    "gimbalctl.mavlink": ("gimbalctl.dynamixel.bus", "gimbalctl.cli", "gimbalctl.control.cycle",
                          "gimbalctl.gimbal", "simulator"),
    "gimbalctl.recording": ("gimbalctl.cli", "gimbalctl.control.cycle", "gimbalctl.gimbal",
                            "gimbalctl.dynamixel.bus", "gimbalctl.formats", "simulator"),
    "gimbalctl.control": ("gimbalctl.cli", "gimbalctl.gimbal", "gimbalctl.formats",
                          "gimbalctl.mavlink", "gimbalctl.recording", "gimbalctl.ros2",
                          "simulator"),
    "gimbalctl.ros2": ("gimbalctl.dynamixel", "gimbalctl.cli", "gimbalctl.control.cycle",
                       "gimbalctl.gimbal", "gimbalctl.mavlink", "simulator"),
    "simulator": ("gimbalctl",),
}


@pytest.mark.parametrize("wing", sorted(FORBIDDEN))
def test_wings_import_one_way(wing):
    edges = _edges()
    bad = sorted(f"{m} -> {t}" for m, targets in edges.items() if _wing(m) == wing
                 for t in targets if any(t == f or t.startswith(f + ".")
                                         for f in FORBIDDEN[wing]))
    assert bad == []


def test_only_gimbal_and_the_cli_import_the_simulator_and_only_its_public_names():
    """``Gimbal`` builds the one simulated port; ``gimbalctl sim`` serves one. Both use the
    package's public names, never its modules."""
    users = {m: sorted(t for t in targets if t.split(".")[0] == "simulator")
             for m, targets in _edges().items() if m.startswith("gimbalctl")}
    users = {m: t for m, t in users.items() if t}
    assert set(users) <= {"gimbalctl.gimbal", "gimbalctl.cli.commands"}
    assert all(t == ["simulator"] for t in users.values()), users


def test_the_cli_uses_only_the_public_api():
    """cli/ imports gimbalctl's top-level names, errors and the file formats; not the
    controller, the driver or the planner's insides."""
    allowed = ("gimbalctl.errors", "gimbalctl.cli", "gimbalctl.formats", "gimbalctl.clock")
    bad = sorted(f"{m} -> {t}" for m, targets in _edges().items()
                 if m.startswith("gimbalctl.cli") for t in targets
                 if t not in ("gimbalctl", "simulator")
                 and not any(t == a or t.startswith(a + ".") for a in allowed))
    assert bad == []


def _calls(path: Path, attribute: str) -> list[int]:
    """Lines of ``path`` that call ``<something>.<attribute>(...)``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [node.lineno for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == attribute]


def test_one_module_paces_the_bus():
    """Only the control cycle writes goals (outside the driver itself, whose stop() holds the
    servos): planned moves, live control and every bridge go through it."""
    writers = sorted(name for name, path in MODULES.items()
                     if name.startswith("gimbalctl") and _calls(path, "write_goals")
                     and not name.startswith("gimbalctl.dynamixel"))
    assert writers == ["gimbalctl.control.cycle"]
    pacers = sorted(name for name, path in MODULES.items()
                    if name.startswith("gimbalctl.control") and _calls(path, "sleep"))
    assert pacers == ["gimbalctl.control.cycle"]


def test_the_structure_finders_find_what_they_look_for(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("bus.write_goals([1, 2, 3])\nclass G(A, B):\n    pass\n")
    assert _calls(probe, "write_goals") == [1]
    assert _bases(probe, "G") == ["A", "B"]


def _bases(path: Path, cls: str) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [ast.unparse(b) for node in ast.walk(tree)
            if isinstance(node, ast.ClassDef) and node.name == cls for b in node.bases]


def test_gimbal_has_no_mixins():
    """``Gimbal`` composes the cycle, the settings and the bring-up and service functions; it
    inherits from nothing."""
    assert _bases(ROOT / "gimbalctl" / "gimbal.py", "Gimbal") == []


@pytest.mark.parametrize("front_end", ["gimbalctl.cli", "gimbalctl.mavlink", "gimbalctl.ros2"])
def test_front_ends_never_import_the_driver(front_end):
    bad = sorted(f"{m} -> {t}" for m, targets in _edges().items()
                 if m == front_end or m.startswith(front_end + ".") for t in targets
                 if t.startswith("gimbalctl.dynamixel"))
    assert bad == []


def _euler_parsing_calls(tree: ast.AST) -> list[int]:
    """Lines that turn user-given Euler angles into a quaternion: a call of the one-orientation
    kernel ``euler_to_quat_one``, or a ``from_euler(...)`` given degrees (``degrees=`` not the
    constant False, or a third positional argument). Degrees exist only at the edges, so a
    degree conversion is user input; radians ``from_euler`` of config or protocol values that
    are already checked (home pose, MAVLink, kinematics) is the rotation maths in use."""
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        if name == "euler_to_quat_one":
            lines.append(node.lineno)
        elif name == "from_euler":
            degrees = [k.value for k in node.keywords if k.arg == "degrees"]
            given = len(node.args) > 2 or any(
                not (isinstance(v, ast.Constant) and v.value is False) for v in degrees
            )
            if given:
                lines.append(node.lineno)
    return lines


def test_the_euler_check_finds_planted_calls():
    planted = ast.parse(
        "Quaternion.from_euler('ZYX', v, degrees=True)\n"
        "from_euler('ZYX', v, True)\n"
        "euler_to_quat_one('ZYX', v, False)\n"
        "Quaternion.from_euler('ZYX', v)\n"
        "Quaternion.from_euler('ZYX', v, degrees=False)\n"
    )
    assert _euler_parsing_calls(planted) == [1, 2, 3]


def test_only_the_input_boundary_parses_user_euler_angles():
    """Orientations given as angles are parsed in one module, :mod:`gimbalctl.rotation.inputs`
    (the rotation maths itself, ``gimbalctl.rotation``, defines the kernels)."""
    bad = sorted(
        f"{path.relative_to(ROOT)}:{line}"
        for name, path in MODULES.items()
        if not name.startswith("gimbalctl.rotation")
        for line in _euler_parsing_calls(ast.parse(path.read_text(encoding="utf-8")))
    )
    assert bad == []
