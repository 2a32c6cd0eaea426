"""The code base stays small and legible, and stands alone: modules of at most 500 lines and
functions of at most 100 lines of ``ruff format``-ted code (the size a reader sees; packing lines
cannot meet it), a function over that only where its docstring says why ("on purpose"), and no
reference to material outside the repository. ``.ci/run`` checks ``ruff format --check`` and
``ruff check`` before the tests; this test measures each module as the formatter writes it."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("fesmj", "controllers", "scenarios")
MODULE_LINES, FUNCTION_LINES = 500, 100


def formatted(path: Path) -> str:
    """``path`` as ``ruff format`` (the project's settings) writes it."""
    out = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--stdin-filename", str(path), "-"],
        input=path.read_text(),
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    return out.stdout


def sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).glob("**/*.py"))


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_modules_and_functions_are_short(path):
    text = formatted(path)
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
