"""Issue 21 item 3: ``fesmj compare`` puts runs of one scenario side by side (one table, one
chart, the paper's values beside, paired statistics over participants) and refuses runs of
different scenarios with a typed error naming both."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from fesmj.cli import main
from fesmj.errors import MixedScenariosError
from fesmj.experiment.compare import compare_runs

FAST = ["--duration", "1", "--executor", "serial", "--rerun", "none", "--no-figures"]
LEGS = ["--participant", "subject1-rl", "--participant", "subject2-rl"]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """``rise`` and ``pd`` on two legs, 1 s each, as two runs into one --out."""
    out = tmp_path_factory.mktemp("runs")
    for c in ("rise", "pd"):
        argv = ["run", "leg-tracking", *FAST, "--no-progress", *LEGS, "--controller", c]
        assert main([*argv, "--out", str(out), "--name", c]) == 0
    return out


def test_compare_writes_one_table_a_chart_and_strict_json(two_runs, capsys):
    capsys.readouterr()
    assert main(["compare", str(two_runs / "leg-tracking"), "--out", str(two_runs / "c")]) == 0
    out = capsys.readouterr().out
    assert "leg-tracking: pd, rise beside the paper" in out and "2.75 +/- 0.53" in out
    assert "paired t-test" in out and "Wilcoxon" in out
    text = (two_runs / "c" / "compare.json").read_text()
    content = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in compare.json"))
    assert [a["label"] for a in content["arms"]] == ["pd", "rise"]  # runs sorted by name
    mean = next(r for r in content["beside_paper"] if r["row"] == "mean")
    assert mean["paper"] == 2.75 and mean["paper_sd"] == 0.53 and None not in mean["values"]
    paired = next(p for p in content["paired"] if p.get("metric") == "rms_error_deg")
    assert paired["n"] == 2 and math.isfinite(paired["p_t"])
    assert (two_runs / "c" / "compare.png").stat().st_size > 10_000
    assert "## Beside the paper" in (two_runs / "c" / "compare.md").read_text()


def test_the_same_controller_in_two_runs_is_told_apart(two_runs, tmp_path):
    runs = [two_runs / "leg-tracking" / "rise", two_runs / "leg-tracking" / "rise"]
    assert len(compare_runs(runs).arms) == 1  # one run given twice is one run
    result = compare_runs([two_runs / "leg-tracking" / "rise", two_runs / "leg-tracking"])
    assert [a.label for a in result.arms] == ["rise", "pd"]
    again = tmp_path / "leg-tracking" / "rise-again"
    shutil.copytree(two_runs / "leg-tracking" / "rise", again)
    result = compare_runs([two_runs / "leg-tracking" / "rise", again])
    assert [a.label for a in result.arms] == ["rise #1", "rise #2"]
    same = next(p for p in result.paired if p.get("metric") == "rms_error_deg")
    assert same["mean_difference"] == 0.0 and "p_t" not in same  # no test of identical values


def test_runs_of_different_scenarios_are_a_typed_error_naming_both(two_runs, tmp_path, capsys):
    other = tmp_path / "leg-step-load" / "x"
    other.mkdir(parents=True)
    (other / "metrics.json").write_text('{"scenario": "leg-step-load", "summary": {}}')
    with pytest.raises(MixedScenariosError, match="'leg-tracking'.*'leg-step-load'"):
        compare_runs([two_runs / "leg-tracking" / "rise", other])
    assert main(["compare", str(two_runs / "leg-tracking" / "rise"), str(other)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fesmj: error: runs of different scenarios") and "Traceback" not in err
    assert main(["compare", str(tmp_path / "nothing")]) == 2


def test_a_sweeps_folder_gives_an_arm_per_setting(tmp_path, capsys):
    argv = ["sweep", "leg-tracking", *LEGS, "--set", "rise.ks=10,16.8", "--duration", "1"]
    assert main([*argv, "--executor", "serial", "--no-progress", "--out", str(tmp_path)]) == 0
    result = compare_runs([tmp_path])
    assert [a.label for a in result.arms] == ["rise.ks=10", "rise.ks=16.8"]
    mean = next(r for r in result.paper_rows if r["row"] == "mean")
    assert mean["paper"] == 2.75 and None not in mean["values"]
    paired = next(p for p in result.paired if p.get("metric") == "rms_error_deg")
    assert paired["n"] == 2 and paired["arms"] == ["rise.ks=10", "rise.ks=16.8"]
