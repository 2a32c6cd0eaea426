"""Packaging: one import package, ``fesmj``, whose subpackages fesmj.models, fesmj.controllers and
fesmj.scenarios come from the repository's top-level folders; it works from any directory."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [f for f in out.stdout.splitlines() if (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the files git tracks (what a clean clone holds), with
    setuptools' own backend (no network)."""
    src = tmp_path_factory.mktemp("src")
    for f in tracked_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        (src / f).write_bytes((ROOT / f).read_bytes())
    dist = tmp_path_factory.mktemp("dist")
    code = f"from setuptools import build_meta; print(build_meta.build_wheel({str(dist)!r}))"
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=src, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return dist / proc.stdout.strip().splitlines()[-1]


def test_the_wheel_holds_one_package_with_every_model_and_participant(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tracked = set(tracked_files())
    assert {n.split("/")[0] for n in names} == {
        "fesmj",
        f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info",
    }
    for scene in (ROOT / "models").glob("*/scene.xml"):
        rig = scene.parent.name
        assert f"fesmj/models/{rig}/scene.xml" in names and f"fesmj/models/{rig}/{rig}.xml" in names
        for participant in (scene.parent / "participants").glob("*.toml"):
            assert f"fesmj/models/{rig}/participants/{participant.name}" in names
    for top, package in (
        ("fesmj", "fesmj"),
        ("controllers", "fesmj/controllers"),
        ("scenarios", "fesmj/scenarios"),
        ("models", "fesmj/models"),
    ):
        for module in (ROOT / top).glob("**/*.py"):
            if module.relative_to(ROOT).as_posix() not in tracked:
                continue
            assert f"{package}/{module.relative_to(ROOT / top).as_posix()}" in names, module


def decoys(folder: Path) -> Path:
    """A working directory with its own top-level models/, controllers/, scenarios/ packages."""
    for name in ("models", "controllers", "scenarios"):
        (folder / name).mkdir()
        (folder / name / "__init__.py").write_text(
            "raise ImportError('a user package of the same name')\n"
        )
    return folder


def test_fesmj_runs_from_a_folder_with_its_own_models_controllers_scenarios(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "fesmj.cli", "list"],
        cwd=decoys(tmp_path),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "leg-tracking" in proc.stdout and "subject1-rl" in proc.stdout and "pd-dc" in proc.stdout


def test_the_installed_wheel_works_from_any_folder(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-index",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    code = (
        "import fesmj, fesmj.models, sys; from fesmj.cli import main; "
        "assert fesmj.models.models_dir().is_relative_to(sys.argv[1]), fesmj.models.models_dir(); "
        "main(['list'])"
    )
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin", "MUJOCO_GL": "disable"}
    work = tmp_path / "work"
    work.mkdir()
    proc = subprocess.run(
        [sys.executable, "-c", code, str(target)],
        cwd=decoys(work),
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "arm_orthosis" in proc.stdout and "S4" in proc.stdout
