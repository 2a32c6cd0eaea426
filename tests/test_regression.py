"""Full protocols against golden values (regenerate: ``python tests/golden/regenerate.py``), and
the paper's qualitative results as assertions."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fesmj.engine.record import plain
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.scenarios.leg.common import REFERENCE_PARTICIPANT as REF

GOLDEN = json.loads((Path(__file__).parent / "golden" / "scenarios.json").read_text())
TOL = GOLDEN["tolerance"]
CASES = [(s, c) for s in sorted(GOLDEN["values"]) for c in sorted(GOLDEN["values"][s])]
_results: dict[tuple[str, str], dict] = {}


def run(scenario: str, case: str, tmp_path_factory) -> dict:
    """Metrics of a regression case (``controller[+participant...]``), each run once per session;
    also checks the scenario's ``metrics.json``: strict JSON with a ``summary`` of numbers."""
    if (scenario, case) not in _results:
        fields = dict(registry.table("scenario")[scenario].regression_cases())[case]
        out = tmp_path_factory.mktemp(f"{scenario}-{case}")
        options = RunOptions(out=out, rerun="none", progress=False, **fields)
        _results[scenario, case] = registry.table("scenario")[scenario].run(options).metrics
        written = json.loads(
            (out / scenario / "latest" / "metrics.json").read_text(),
            parse_constant=lambda name: pytest.fail(f"{name} in {scenario}/metrics.json"),
        )
        assert written["summary"] and written["trials"] == plain(_results[scenario, case])
        for row, values in written["summary"].items():
            assert values and all(
                v is None or isinstance(v, (int, float)) for v in values.values()
            ), row
        assert (out / scenario / "latest" / "tables.txt").read_text().strip()
        trials = [p for p in (out / scenario / "latest").iterdir() if (p / "record.json").is_file()]
        assert trials and all(
            (p / "figure.png").is_file() for p in trials
        )  # the paper-style trial figure
    return _results[scenario, case]


def test_every_regression_case_has_golden_values():
    assert {
        (s, c) for s, sc in registry.table("scenario").items() for c, _ in sc.regression_cases()
    } == set(CASES)


def tolerance(scenario: str, metric: str) -> dict[str, float]:
    """The golden file's tolerance of ``metric`` in ``scenario``: the metric's own, else the
    scenario's (each with a reason), else the default."""
    return TOL["metrics"].get(metric, TOL["scenarios"].get(scenario, TOL["default"]))


def golden_mismatches(scenario: str, golden: dict, metrics: dict) -> list[str]:
    """Every metric of ``metrics`` outside its golden value's tolerance (a missing or extra trial
    or metric counts too)."""
    bad = [f"trials: {sorted(set(metrics) ^ set(golden))}"] if set(metrics) != set(golden) else []
    for trial, values in golden.items():
        for key, expected in values.items():
            got = metrics.get(trial, {}).get(key, "missing")
            if expected is None or isinstance(expected, float) and math.isnan(expected):
                if not (got is None or isinstance(got, float) and math.isnan(got)):
                    bad.append(f"{trial}/{key}: {got!r}, golden NaN")
            elif not isinstance(got, (int, float)) or got != pytest.approx(
                expected, **{k: tolerance(scenario, key)[k] for k in ("rel", "abs")}
            ):
                bad.append(f"{trial}/{key}: {got!r}, golden {expected!r}")
    return bad


@pytest.mark.parametrize("scenario,case", CASES)
def test_metrics_match_golden(scenario, case, tmp_path_factory):
    metrics = run(scenario, case, tmp_path_factory)
    assert golden_mismatches(scenario, GOLDEN["values"][scenario][case], metrics) == []


def test_every_tolerance_looser_than_the_default_says_why():
    for name, tol in {**TOL["scenarios"], **TOL["metrics"]}.items():
        assert tol.get("why") and {"rel", "abs"} <= set(tol), name


#: Participant values changed by 1 %: each must move at least one golden metric of the default leg's
#: RISE tracking out of its tolerance (the golden values are tight enough to see a real change).
MUTATIONS = {
    "quadriceps strength": "participant.muscles.quadriceps.max_force",
    "quadriceps EMD": "participant.muscles.quadriceps.emd",
    "recruitment saturation": "participant.muscles.quadriceps.saturation",
}


@pytest.mark.parametrize("what", sorted(MUTATIONS))
def test_a_one_percent_change_to_the_participant_fails_the_golden_values(what, tmp_path):
    from fesmj.participant import load_participant

    scenario = registry.resolve("scenario", "leg-tracking")
    fields = dict(scenario.regression_cases())["rise"]
    address = MUTATIONS[what]
    value = load_participant("leg_extension", REF).value(address.partition(".")[2])
    options = RunOptions(
        out=tmp_path,
        rerun="none",
        progress=False,
        figures=False,
        values=((address, value * 1.01),),
        **fields,
    )
    metrics = scenario.run(options).metrics
    assert (
        golden_mismatches("leg-tracking", GOLDEN["values"]["leg-tracking"]["rise"], metrics) != []
    )


def test_table_iii_ordering(tmp_path_factory):
    """Paper 002 Table III: RMS error grows from the constant 6 s trajectory to the triple periodic
    one, the constant 2 s one and the triple periodic one with the higher range of motion."""
    m = run("leg-trajectories", "rise", tmp_path_factory)
    rms = [
        m[f"rise-{REF}-{k}"]["rms_error_deg"]
        for k in ("constant-6s", "triple", "constant-2s", "triple-high-range")
    ]
    assert rms == sorted(rms) and len(set(rms)) == 4


def test_rise_tracks_the_two_period_trajectory_within_a_few_degrees(tmp_path_factory):
    """RMS below 5 deg and the largest error after 4 s below 9 deg (8.26 since the reference leg,
    recalibrated with per-unit fatigue, is 13 % stronger on the RISE gains tuned before; 6.44
    before; the ten legs of paper 002 Table II reach 7.55: tests/test_paper002.py)."""
    m = run("leg-tracking", "rise", tmp_path_factory)[f"rise-{REF}"]
    assert m["rms_error_deg"] < 5.0 and m["max_steady_state_error_deg"] < 9.0


def test_rise_beats_the_pd_baseline_on_every_trajectory(tmp_path_factory):
    rise, pd = (
        run("leg-trajectories", "rise", tmp_path_factory),
        run("leg-trajectories", "pd", tmp_path_factory),
    )
    for trial in rise:
        assert rise[trial]["rms_error_deg"] < pd[trial.replace("rise", "pd", 1)]["rms_error_deg"], (
            trial
        )


def test_load_change_is_rejected(tmp_path_factory):
    """Paper 002 Fig. 7: the +4.5 kg load is added once the limb settles and RISE returns to
    within 1 deg (steady state) with a bounded transient."""
    m = run("leg-step-load", "rise", tmp_path_factory)[f"rise-{REF}"]
    assert math.isfinite(m["load_added_at_s"])
    assert m["steady_state_error_after_load_deg"] < 1.0 and m["steady_state_error_final_deg"] < 1.0
    assert m["max_error_after_load_deg"] < 8.0
