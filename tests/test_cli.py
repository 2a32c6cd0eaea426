"""The command line and the scenario scripts, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from fesmj.cli import main
from fesmj.engine.record import TrialRecord


def test_list_names_scenarios_controllers_and_models(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for word in (
        "leg-tracking",
        "leg-trajectories",
        "leg-step-load",
        "rise",
        "pd",
        "leg_extension",
        "subject1-rl",
    ):
        assert word in out


def test_run_saves_record_metrics_and_rrd(tmp_path, capsys):
    rrd = tmp_path / "trial.rrd"
    code = main(
        [
            "run",
            "leg-tracking",
            "--duration",
            "2.5",
            "--rerun",
            "save",
            str(rrd),
            "--out",
            str(tmp_path / "out"),
            "--seed",
            "3",
            "--csv",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "RMS error (deg)" in out and f"rerun recording: {rrd}" in out and f"rerun {rrd}" in out
    assert rrd.stat().st_size > 10_000
    folder = tmp_path / "out" / "leg-tracking" / "latest" / "rise-subject3-rl"
    record = TrialRecord.load(folder)
    assert (
        len(record.time) == 2500 and record.meta["seed"] == 3 and "rms_error_deg" in record.metrics
    )
    csv = np.loadtxt(folder / "record.csv", delimiter=",", skiprows=1)  # asked for: --csv
    assert csv.shape == (record.n_rows(), len(record.columns))
    for j, name in enumerate(record.columns):  # the Parquet values to 9 significant digits
        np.testing.assert_allclose(csv[:, j], record[name], rtol=1e-8, atol=1e-300)
    text = (tmp_path / "out" / "leg-tracking" / "latest" / "metrics.json").read_text()
    metrics = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in metrics.json"))
    assert metrics["trials"]["rise-subject3-rl"]["rms_error_deg"] == record.metrics["rms_error_deg"]
    assert metrics["summary"]["rise"]["rms_error_deg"] == record.metrics["rms_error_deg"]
    assert (
        metrics["summary"]["subject3-rl/rise"]["stimulation_rms_mA"]
        == record.metrics["stimulation_rms_mA"]
    )
    assert (
        (tmp_path / "out" / "leg-tracking" / "latest" / "tables.txt")
        .read_text()
        .startswith("\nleg-tracking: RISE")
    )


def test_a_run_writes_record_csv_only_when_asked(tmp_path):
    """record.parquet holds every value exactly; the CSV copy (slower to write than the trial
    runs) is written with --csv only."""
    out = tmp_path / "out"
    run = ["run", "leg-tracking", "--duration", "0.2", "--rerun", "none", "--no-figures"]
    assert main([*run, "--executor", "serial", "--no-progress", "--out", str(out)]) == 0
    trial = out / "leg-tracking" / "latest" / "rise-subject3-rl"
    assert sorted(p.name for p in trial.iterdir()) == ["record.json", "record.parquet"]


def test_bad_rerun_arguments_are_refused(tmp_path, capsys):
    assert main(["run", "leg-tracking", "--rerun", "save", str(tmp_path / "x.txt")]) == 2
    assert "--rerun save" in capsys.readouterr().err
    assert main(["run", "leg-tracking", "--rerun", "movie"]) == 2


def test_the_command_line_runs_as_a_module(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fesmj",
            "run",
            "leg-step-load",
            "--controller",
            "pd",
            "--duration",
            "1",
            "--rerun",
            "none",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "leg-step-load: PD" in proc.stdout and "Warning" not in proc.stderr
    assert (tmp_path / "leg-step-load" / "latest" / "pd-subject3-rl" / "record.parquet").is_file()


def test_wrong_participants_and_controllers_are_named_with_what_the_scenario_takes(
    tmp_path, capsys
):
    """A scenario of one fixed participant says so (it answered "choose one of: (none)"); an
    unknown controller lists the scenario's own controllers, not every rig's."""
    out = ["--duration", "1", "--rerun", "none", "--no-figures", "--out", str(tmp_path)]
    assert main(["run", "tricycle-volition", "--participant", "P1", *out]) == 2
    assert "runs its own participant" in capsys.readouterr().err
    assert main(["run", "leg-tracking", "--controller", "nope", *out]) == 2
    err = capsys.readouterr().err
    assert "choose one of: pd, rise; or a controller you registered" in err
    assert "pd-dc" not in err and "cadence" not in err


def test_a_run_of_many_recordings_says_so_in_one_line(capsys):
    """One line for the recordings of a run, however many trials (it was a line each)."""
    from fesmj import cli

    cli._print_recordings([f"out/s/s-{i}.rrd" for i in range(3)])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and lines[0].startswith("rerun recordings: 3 .rrd files in out/s")


@pytest.mark.parametrize(
    "scenario, duration, needs",
    [("arm-fatigue", 40.0, "70 s"), ("leg-tracking", 2.0, "4 s"), ("async-fatigue", 4.0, "30 s")],
)
def test_a_duration_too_short_for_a_metric_says_what_it_leaves_out(scenario, duration, needs):
    """Issue 21: arm-fatigue --duration 40 printed 'nan %' without a word; each such scenario
    names the window its metrics need (none at its defaults or longer)."""
    from fesmj.experiment import registry
    from fesmj.experiment.scenario import RunOptions

    s = registry.table("scenario")[scenario]
    (notice,) = s.duration_notices(RunOptions(duration=duration, progress=False))
    assert needs in notice and f"--duration {duration:g} s" in notice
    assert s.duration_notices(RunOptions(progress=False)) == []
    assert s.duration_notices(RunOptions(duration=s.default_duration, progress=False)) == []


def test_scenario_help_says_how_many_trials_a_run_has():
    """Issue 21: '--help' did not say how many trials a default run has (leg-fatigue-30s: five
    30-s trials per leg and controller, one session each)."""
    from fesmj.cli import scenario_help

    text = scenario_help("leg-fatigue-30s")
    assert text is not None and "trials:       60 at the defaults" in text
