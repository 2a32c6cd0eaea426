"""``fesmj warm SCENARIO`` (fesmj.experiment.warm): every trial structure of a scenario's run is
compiled into (or found in) the compiled loop's cache, each once, without running the trials."""

from __future__ import annotations

import os
from pathlib import Path

from fesmj.cli import main
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.warm import warm


def test_warm_compiles_each_structure_once_and_runs_no_trial(capsys):
    scenario = registry.table("scenario")["arm-emd-identification"]
    options = RunOptions(participants=("S1",), rerun="none", figures=False, progress=False)
    warmed = warm(scenario, options)
    assert warmed.seen == len(scenario.jobs(options)) > 1
    assert 1 <= len(warmed.structures) < warmed.seen and not warmed.python
    folder = Path(
        os.environ.get("FESMJ_COMPILED_CACHE") or Path.home() / ".cache" / "fesmj" / "compiled"
    )
    for digest, (how, seconds) in warmed.structures.items():
        assert (folder / f"block_{digest}.py").is_file()
        assert how in ("compiled", "cached") and seconds > 0.0
    again = warm(scenario, options)  # loaded in this process now: nothing compiles
    assert again.structures.keys() == warmed.structures.keys()
    assert {how for how, _ in again.structures.values()} == {"cached"}


def test_warm_command(capsys):
    assert main(["warm", "leg-step-load"]) == 0
    out = capsys.readouterr().out
    assert "warm: leg-step-load: 1 structures for 1 trials" in out
    assert main(["warm", "no-such-scenario"]) == 2
    assert "no-such-scenario" in capsys.readouterr().err
