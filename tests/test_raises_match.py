"""House rule: every ``pytest.raises`` in ``tests/`` has ``match=`` (an AST scan, like
tests/test_structure.py), so a test cannot pass on the right exception for the wrong reason."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def raises_without_match(source: str) -> list[int]:
    """Line numbers of ``pytest.raises(...)`` / ``raises(...)`` calls without ``match=``.

    The function form ``pytest.raises(Exc, func, *args)`` cannot take ``match=``; it is
    refused too (write it as a ``with`` block). ``match=`` passed through ``**kwargs`` is not
    seen and counts as missing.
    """
    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        is_raises = (
            isinstance(func, ast.Attribute)
            and func.attr == "raises"
            and isinstance(func.value, ast.Name)
            and func.value.id == "pytest"
        ) or (isinstance(func, ast.Name) and func.id == "raises")
        if is_raises and not any(k.arg == "match" for k in node.keywords):
            lines.append(node.lineno)
    return sorted(lines)


def test_the_scan_finds_what_it_should():
    code = (
        "import pytest\n"
        "with pytest.raises(ValueError):\n    pass\n"
        "with pytest.raises(ValueError, match='x'):\n    pass\n"
        "from pytest import raises\n"
        "with raises(KeyError) as info:\n    pass\n"
        "pytest.raises(TypeError, int, 'x')\n"
        "with pytest.raises((OSError, ValueError), match=r'y') as e:\n    pass\n"
    )
    assert raises_without_match(code) == [2, 7, 9]


@pytest.mark.parametrize(
    "path", sorted(TESTS.rglob("*.py")), ids=lambda p: str(p.relative_to(TESTS))
)
def test_every_pytest_raises_has_match(path):
    missing = raises_without_match(path.read_text(encoding="utf-8"))
    where = ", ".join(f"{path.relative_to(TESTS.parent)}:{n}" for n in missing)
    assert not missing, f"pytest.raises without match= at {where}"
