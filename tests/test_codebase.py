"""The code base stays small and legible, and stands alone: modules of at most about 400 lines,
functions of at most about 60 unless their docstring says why ("on purpose"), and no reference to
material outside the repository."""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("fesmj", "controllers", "scenarios")
MODULE_LINES, FUNCTION_LINES = 420, 65


def sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).glob("**/*.py"))


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_modules_and_functions_are_short(path):
    text = path.read_text()
    assert len(text.splitlines()) <= MODULE_LINES, f"{path.name}: {len(text.splitlines())} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            doc = ast.get_docstring(node) or ""
            assert length <= FUNCTION_LINES or "on purpose" in doc, (
                f"{path.name}:{node.name}: {length} lines"
            )


def test_nothing_refers_outside_the_repository():
    out = subprocess.run(
        ["git", "grep", "-n", "-E", r"\.\./shared|DESIGN\.md", "--", "."],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    hits = [
        line for line in out.stdout.splitlines() if not line.startswith("tests/test_codebase.py")
    ]
    assert not hits, "\n".join(hits)
