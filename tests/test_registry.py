"""The registry (fesmj/experiment/registry.py): names from entry points, imported on first use;
a {"type": name} mapping means one thing; run-time registration within a process."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fesmj.errors import ParameterError, UnknownNameError
from fesmj.experiment import registry


def test_every_declared_name_resolves_and_buildable_names_are_unique_across_kinds():
    buildable = [n for kind in registry.KINDS[:5] for n in registry.names(kind)]
    assert len(buildable) == len(set(buildable))
    for kind in registry.KINDS:
        assert registry.names(kind), kind
        for name, obj in registry.table(kind).items():
            assert obj is not None, f"{kind} {name}"


def test_listing_names_imports_no_scenario_or_controller():
    code = (
        "import sys; from fesmj.experiment import registry; "
        "[registry.names(k) for k in registry.KINDS]; "
        "upper = ('fesmj.scenarios', 'fesmj.controllers'); "
        "print(sorted(m for m in sys.modules if m.startswith(upper)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_name_of_another_buildable_kind_cannot_be_taken_and_unknown_names_are_typed_errors():
    with pytest.raises(ParameterError, match="trajectory"):
        registry.register("sinusoid", object, "controller")
    with pytest.raises(ParameterError, match="kind"):
        registry.register("x", object, "widget")
    with pytest.raises(UnknownNameError, match="no-such-controller"):
        registry.resolve("controller", "no-such-controller")


def test_a_name_registered_at_run_time_builds_from_data():
    class Marker:
        def __init__(self, level=1.0):
            self.level = level

    registry.register("test-marker", Marker, "trajectory")
    built = registry.build({"type": "test-marker", "level": 2.5})
    assert isinstance(built, Marker) and built.level == 2.5
    registry.register("test-marker", Marker, "trajectory")  # the same object again: no error
    with pytest.raises(ParameterError, match="test-marker"):
        registry.register("test-marker", object, "trajectory")
