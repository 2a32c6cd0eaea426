"""Issue 21 items 1-2: several controllers in one run (one table, summary rows for each), and run
folders that never overwrite each other (``OUT/<scenario>/<run-id>/``, ``latest``, the old layout
still read)."""

from __future__ import annotations

import json
import os

import pytest

from fesmj.cli import main
from fesmj.engine.output_files import point_latest
from fesmj.errors import ParameterError, RunNotFoundError
from fesmj.experiment.options import RunOptions
from fesmj.experiment.runs import load_run, new_run_folder, resolve_run, run_id, runs_in

FAST = ["--duration", "1", "--executor", "serial", "--rerun", "none", "--no-figures"]
RUN = ["run", "leg-tracking", *FAST, "--no-progress"]


def _metrics(folder):
    return json.loads((folder / "metrics.json").read_text())


@pytest.mark.parametrize(
    "flags", [["--controller", "rise,pd"], ["--controller", "rise", "--controller", "pd"]]
)
def test_several_controllers_run_in_one_table_with_summary_rows_for_each(flags, tmp_path, capsys):
    """Before: a repeated --controller ran only the last (pd), each in a table of its own headed
    with RISE's paper column. After: both, one table, a column each, summary rows for each."""
    assert main([*RUN, *flags, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("\nleg-tracking: RISE and PD on the two-period") == 1, out
    header = next(line for line in out.splitlines() if line.startswith("metric"))
    assert "RISE subject3-rl" in header and "PD subject3-rl" in header
    run = load_run(tmp_path / "leg-tracking")
    assert {"rise", "pd", "subject3-rl/rise", "subject3-rl/pd"} <= set(run.summary)
    assert run.info["run"]["controllers"] == ["rise", "pd"]
    assert sorted(run.trials) == ["pd-subject3-rl", "rise-subject3-rl"]
    assert all(len(line) <= 100 for line in out.splitlines() if "  " in line), out


def test_a_controller_twice_or_empty_is_refused():
    for bad in ("rise,rise", "rise,", ","):
        with pytest.raises(ParameterError, match="comma-separated"):
            RunOptions(controller=bad)
    assert RunOptions(controller=("rise", "pd")).controller == "rise,pd"


def test_two_runs_into_one_out_both_survive_and_latest_names_the_newest(tmp_path, capsys):
    """Before: the second run overwrote metrics.json, tables.txt and the records of the first.
    After: each has its folder; ``latest`` names the second; both read back."""
    assert main([*RUN, "--controller", "rise", "--out", str(tmp_path)]) == 0
    assert main([*RUN, "--controller", "pd", "--out", str(tmp_path), "--name", "mine"]) == 0
    printed = capsys.readouterr().out
    scenario = tmp_path / "leg-tracking"
    runs = runs_in(scenario)
    assert len(runs) == 2 and runs[1].name == "mine", runs
    assert runs[0].name.endswith("-rise-subject3-rl") and runs[0].name[:8].isdigit()
    assert os.readlink(scenario / "latest") == "mine" and f"run: {scenario / 'mine'}/" in printed
    assert list(_metrics(runs[0])["trials"]) == ["rise-subject3-rl"]
    assert list(_metrics(scenario / "mine")["trials"]) == ["pd-subject3-rl"]
    assert resolve_run(scenario) == (scenario / "mine").resolve()
    assert (runs[0] / "tables.txt").read_text() != (scenario / "mine" / "tables.txt").read_text()


def test_runs_with_the_same_default_id_get_folders_of_their_own(tmp_path):
    """Two runs starting in the same second with the same controllers and participants."""
    first, second = (new_run_folder(tmp_path, None, "20261224T000000Z-rise") for _ in range(2))
    assert (first.name, second.name) == ("20261224T000000Z-rise", "20261224T000000Z-rise-2")


def test_latest_falls_back_to_a_text_file_and_the_old_layout_is_read(tmp_path, monkeypatch):
    scenario = tmp_path / "s"
    (scenario / "r1").mkdir(parents=True)
    (scenario / "r1" / "metrics.json").write_text('{"scenario": "s", "summary": {}}')
    point_latest(scenario, "r1")
    assert (scenario / "latest").is_symlink() and resolve_run(scenario) == scenario / "r1"

    def no_links(*args):
        raise OSError("links not supported")

    monkeypatch.setattr(os, "symlink", no_links)
    point_latest(scenario, "r1")  # replaces the link by a text file
    assert not (scenario / "latest").is_symlink() and resolve_run(scenario) == scenario / "r1"
    old = tmp_path / "old" / "leg-tracking"  # metrics.json directly in the scenario folder
    old.mkdir(parents=True)
    (old / "metrics.json").write_text('{"scenario": "leg-tracking", "summary": {"rise": {}}}')
    assert resolve_run(old) == old and load_run(old).scenario == "leg-tracking"
    assert runs_in(old) == [old]
    with pytest.raises(RunNotFoundError, match="no metrics.json"):
        resolve_run(tmp_path)


def test_a_bad_name_is_refused_before_anything_runs(tmp_path, capsys):
    for bad in ("../x", "latest", ".hidden", "a/b"):
        assert main([*RUN, "--out", str(tmp_path), "--name", bad]) == 2
        assert "parameter 'name'" in capsys.readouterr().err
    assert not (tmp_path / "leg-tracking").exists()


def test_run_ids_are_readable_and_short():
    assert run_id(["rise", "pd"], ["subject3-rl"], 0.0) == "19700101T000000Z-rise+pd-subject3-rl"
    many = run_id(["fc"], [f"subject{i}-rl" for i in range(6)], 0.0)
    assert many == "19700101T000000Z-fc-6-participants"
