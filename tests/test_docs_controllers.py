"""Every example of ``docs/controllers.md`` and of the README's "Adding a controller" runs as it
is, each in a fresh interpreter, and runs in the loop it promises: a control law
(``fesmj.control_law``) compiled with no notice, a plain-Python controller in the Python loop with
the notice said once. The first run on a machine compiles each example's structure (up to a
minute on a loaded 2-core machine); later runs load it from the cache."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTICE = "running the Python step loop"


def blocks(path: Path, section: str | None = None) -> list[str]:
    text = path.read_text()
    if section is not None:
        start = text.index(section)
        end = text.find("\n## ", start)
        text = text[start : end if end >= 0 else len(text)]
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


DOCS = blocks(ROOT / "docs" / "controllers.md")
README = blocks(ROOT / "README.md", "### Adding a controller")
CASES = [(f"docs{i + 1}", code) for i, code in enumerate(DOCS)] + [
    (f"readme{i + 1}", code) for i, code in enumerate(README)
]


def test_every_rig_has_a_compiled_and_a_python_example():
    text = (ROOT / "docs" / "controllers.md").read_text()
    for rig in ("leg_extension", "arm_orthosis", "split_crank_tricycle"):
        in_rig = [code for code in DOCS if f'"{rig}"' in code]
        assert sum("control_law" in code for code in in_rig) >= 1, rig
        assert sum("control_law" not in code for code in in_rig) >= 1, rig
        assert f"(`{rig}`" in text
    assert any("control_law" in code for code in README)


@pytest.mark.parametrize("code", [c for _, c in CASES], ids=[i for i, _ in CASES])
def test_an_example_runs_in_the_loop_it_promises(code, tmp_path):
    if "leg-tracking" in code:  # the README's scenario run: a short one is enough here
        code = code.replace("duration=10.0", "duration=2.0")
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip(), "the example printed nothing"
    said = proc.stderr.count(NOTICE)
    if "control_law" in code:
        assert said == 0, proc.stderr  # compiled: no notice
    else:
        assert said == 1, proc.stderr  # the Python loop, said once
