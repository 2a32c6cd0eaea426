"""The compiled loop's cache key covers every function a kernel calls: numba's disk cache checks
only a compiled function's own file, so a user's kernel whose helper (in another module) changed
must get a new block name, and hence a fresh compile, instead of stale machine code."""

from __future__ import annotations

import importlib
import sys
import textwrap

import pytest

from fesmj.engine.compiled_parts import kernel_digest

KERNEL = """
import math

import {helpers} as helpers
from {helpers} import gain


def kernel(p, s, t, ref, y, out, sig):
    out[0] = gain(p[0]) * y[0] + helpers.offset(p[1]) + math.sin(t)
"""


@pytest.fixture
def user_package(tmp_path, monkeypatch):
    """A user's kernel in one module and its helpers in another, importable from ``tmp_path``."""
    name = f"user_kernels_{tmp_path.name.replace('-', '_')}"
    package = tmp_path / name
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "law.py").write_text(textwrap.dedent(KERNEL.format(helpers=f"{name}.helpers")))
    monkeypatch.syspath_prepend(str(tmp_path))

    def write_helpers(gain_body: str, offset_body: str = "return 0.5 * b") -> None:
        (package / "helpers.py").write_text(
            f"def gain(a):\n    {gain_body}\n\n\ndef offset(b):\n    {offset_body}\n"
        )
        for module in (f"{name}.helpers", f"{name}.law"):
            if module in sys.modules:
                importlib.reload(sys.modules[module])

    write_helpers("return 2.0 * a")
    yield name, write_helpers
    for module in [m for m in sys.modules if m.startswith(name)]:
        del sys.modules[module]


def digest_of(name: str) -> str:
    return kernel_digest([importlib.import_module(f"{name}.law").kernel])


def test_the_key_is_stable_while_nothing_changes(user_package):
    name, _ = user_package
    assert digest_of(name) == digest_of(name)


def test_changing_a_helper_imported_by_name_changes_the_key(user_package):
    name, write_helpers = user_package
    before = digest_of(name)
    write_helpers("return 3.0 * a")
    assert digest_of(name) != before


def test_changing_a_helper_called_through_its_module_changes_the_key(user_package):
    name, write_helpers = user_package
    before = digest_of(name)
    write_helpers("return 2.0 * a", offset_body="return 0.25 * b")
    assert digest_of(name) != before
