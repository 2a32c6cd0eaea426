"""A trial's figure is drawn where the trial ran (a worker process draws its own trials' figures),
and a figure that fails never costs the trial its record or its metrics (fesmj/experiment/
runner.py)."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import sys

import pytest

from fesmj.experiment.report import Report
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from tests.test_faults_records import spec as short_rise


def spec(name: str) -> TrialSpec:
    """A 0.3-s RISE trial on the leg (test_faults_records' trial) named ``name``."""
    return dataclasses.replace(short_rise(0.3), name=name)


def drawn_by_pid(record, plots, path, title=""):
    """A stand-in for trial_figure: writes the drawing process's id; trial "b"'s fails."""
    if path.parent.name == "b":
        raise ValueError("Invalid bounding box")
    path.write_text(str(os.getpid()))
    return path


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_trials_figure_is_drawn_where_it_ran_and_one_that_fails_keeps_the_trial(
    executor, tmp_path, monkeypatch, caplog
):
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():  # an earlier test's local Ray instance: the
        ray.shutdown()  # process executor would start its workers by forkserver, not by fork
    monkeypatch.setattr("fesmj.view.figures.trial_figure", drawn_by_pid)  # forked workers too
    scenario = Scenario(
        name="figs",
        summary="test",
        paper="none",
        controllers=("rise",),
        default_controller="rise",
        plan=lambda options: [spec(n) for n in ("a", "b", "c", "d")],
        report=lambda results, options: Report(),
    )
    options = RunOptions(
        out=tmp_path, executor=executor, workers=2, progress=False, rerun="none", figures=True
    )
    with caplog.at_level(logging.WARNING, logger="fesmj"):
        scenario.run(options)
    folder = tmp_path / "figs" / "latest"
    metrics = json.loads((folder / "metrics.json").read_text())
    assert sorted(metrics["trials"]) == ["a", "b", "c", "d"] and not metrics.get("failed")
    assert set(metrics["trials"]["b"]) == set(metrics["trials"]["a"])
    assert (folder / "b" / "record.json").exists() and not (folder / "b" / "figure.png").exists()
    pids = {int((folder / t / "figure.png").read_text()) for t in ("a", "c", "d")}
    if executor == "serial":
        assert pids == {os.getpid()}
        assert "figure was not drawn (ValueError: Invalid bounding box)" in caplog.text
    else:
        assert os.getpid() not in pids
