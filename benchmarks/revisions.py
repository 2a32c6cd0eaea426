"""A repository file as it is at a git revision, loaded as a module of its own, so a benchmark can
time that revision's code beside this checkout's in one process."""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def module_at(revision: str, path: str, name: str) -> types.ModuleType:
    """``path`` (relative to the repository) at ``revision`` as the module ``name``, registered in
    ``sys.modules`` (dataclasses look their module up there)."""
    source = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{revision}:{path}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    module = types.ModuleType(name)
    module.__file__ = f"{revision}:{path}"
    sys.modules[name] = module
    exec(compile(source, module.__file__, "exec"), module.__dict__)
    return module
