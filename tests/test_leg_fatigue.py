"""Paper 001's tracking experiments on the six Table 1 legs: the participants, the fatigue estimate,
sessions carrying fatigue over rests, determinism of the parallel runs, the paired statistics. The
paper's claims (Tables 2-5) on all six legs are in tests/test_paper001.py."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from fesmj import list_participants, load_participant
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import run_trial
from fesmj.models import participants_dir
from fesmj.parts.muscle.fatigue import recovered
from fesmj.scenarios.leg import fatigue_2min as leg_fatigue_2min
from fesmj.scenarios.leg import fatigue_30s as leg_fatigue_30s
from fesmj.scenarios.leg import fatigue_bandwidth as leg_fatigue_bandwidth
from fesmj.scenarios.leg import fatigue_common as common
from fesmj.scenarios.leg import identification as leg_identification
from fesmj.scenarios.leg.isometric import (
    estimated_fatigue,
    estimated_fatigue_end,
    first_order_lag,
)


def test_the_six_legs_share_all_but_table1_and_strength_with_subject1_rl():
    """Per leg: Table 1's recruitment, activation and fatigue, and the strength calibrated to the
    leg's FC currents (tests/test_paper001.py); EMD, force-length, force-velocity and the passive
    knee are subject1-rl's (paper 001 gives no per-leg passive values: the leg README)."""
    assert set(common.LEGS) <= set(list_participants(common.RIG))
    folder = participants_dir(common.RIG)
    base = tomllib.loads((folder / "subject1-rl.toml").read_text())
    per_leg = {"threshold", "saturation", "activation_rate", "fatigue", "max_force"}
    for leg in common.LEGS:
        data = tomllib.loads((folder / f"{leg}.toml").read_text())
        assert "Table 1" in data["source"] and "calibrated" in data["source"]
        assert data["joints"] == base["joints"], leg
        muscle, ref = data["muscles"]["quadriceps"], base["muscles"]["quadriceps"]
        assert {k: v for k, v in muscle.items() if k not in per_leg} == {
            k: v for k, v in ref.items() if k not in per_leg
        }


def test_scenarios_name_registered_controllers_and_their_legs():
    for scenario in (
        leg_fatigue_30s.SCENARIO,
        leg_fatigue_2min.SCENARIO,
        leg_fatigue_bandwidth.SCENARIO,
    ):
        assert (
            set(scenario.controllers) <= set(registry.names("controller"))
            and scenario.default_controller == "fc"
        )
        assert set(scenario.participants) <= set(common.LEGS)
        for _, case in scenario.regression_cases():
            assert case["controller"] in scenario.controllers and set(case["participants"]) <= set(
                scenario.participants
            )
    assert set(leg_identification.SCENARIO.participants) == set(common.LEGS)


def test_offline_fatigue_estimate_is_the_fc_controllers_own():
    """Table 4's estimate for PD runs the FC's estimator on PD's commands; on an FC trial the same
    function reproduces the controller's phi_hat (recorded at every step, and its own after the
    last)."""
    leg = "subject2-rl"
    spec = common.tracking_trial(
        "test", "fc-check", leg, "fc", "2s", 6.0, 0, phi0=0.8, phi_hat0=0.8
    )
    result = run_trial(spec)
    rec, m = result.record, result.metrics
    phi, phi_end = estimated_fatigue(
        rec["controller/fc/output"], 0.001, common.estimates(leg), phi_hat0=0.8
    )
    np.testing.assert_allclose(phi, rec["controller/fc/phi_hat"], rtol=1e-9)
    assert m["fatigue_estimate_end"] == pytest.approx(phi_end, rel=1e-9)
    blocks = estimated_fatigue_end(
        rec["controller/fc/output"], 0.001, common.estimates(leg), 0.8, block=777
    )
    assert blocks == pytest.approx(phi_end, rel=1e-12)  # by blocks, x_hat and phi_hat carried
    # the carried-over fitness, recorded after the first pulse (each fired unit loses 1 / N_f of
    # its way to phi_min at every pulse: 0.8 -> 0.79987 on subject2-rl)
    assert m["fatigue_start"] == 0.8
    assert rec["muscle/quadriceps/fatigue"][0] == pytest.approx(0.8, abs=1e-3)
    assert m["fatigue_estimate_start"] == 0.8 and m["fatigue_end"] < 0.8  # stimulated: it fatigued


def test_the_estimators_first_order_lag_is_scipys_lfilter_to_the_bit():
    """x_hat's recursion (numba-compiled) gives the bits ``scipy.signal.lfilter`` gave before it."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(5)
    for n, a, x0 in ((1, 0.5, 0.3), (9, 0.0033, 0.0), (30_000, 0.0033, 0.71), (5000, 0.095, 1.0)):
        u = np.clip(rng.normal(0.5, 0.6, n), 0.0, 1.0)
        x = first_order_lag(u, a, x0)
        assert x[0] == x0 and len(x) == n + 1
        assert np.array_equal(x[1:], lfilter([a], [1.0, -(1.0 - a)], u, zi=[(1.0 - a) * x0])[0])


def test_parallel_runs_equal_serial_runs_and_carry_fatigue_over(tmp_path):
    options = RunOptions(
        controller="pd",
        duration=5.0,
        participants=("subject1-rl", "subject2-rl"),
        out=tmp_path / "parallel",
        rerun="save",
        progress=False,
        executor="process",
        workers=2,
    )
    parallel = leg_fatigue_30s.SCENARIO.run(options)
    serial = leg_fatigue_30s.SCENARIO.run(
        RunOptions(
            **{**vars(options), "out": tmp_path / "serial", "rerun": "none", "executor": "serial"}
        )
    )
    assert (
        parallel.metrics == serial.metrics and len(parallel.metrics) == 2 * leg_fatigue_30s.TRIALS
    )
    assert parallel.summary == serial.summary and set(parallel.summary) == {
        "pd",
        "subject1-rl/pd",
        "subject2-rl/pd",
    }
    assert all(set(row) >= set(leg_fatigue_30s.METRICS) for row in parallel.summary.values())
    assert len(set(parallel.rrd_paths)) == 2 * leg_fatigue_30s.TRIALS and all(
        p.is_file() for p in parallel.rrd_paths
    )
    T_r = load_participant(common.RIG, "subject2-rl").muscles["quadriceps"]["fatigue"][
        "recovery_time"
    ]
    T_r_hat = common.estimates("subject2-rl")["T_r_hat"]
    first, second = (
        parallel.metrics[leg_fatigue_30s.trial_name("pd", "subject2-rl", k)] for k in (1, 2)
    )
    assert first["fatigue_start"] == 1.0 and first["fatigue_end"] < 0.99
    assert second["fatigue_start"] == pytest.approx(
        recovered(first["fatigue_end"], leg_fatigue_30s.REST_BETWEEN_TRIALS, T_r)
    )
    assert second["fatigue_estimate_start"] == pytest.approx(
        recovered(first["fatigue_estimate_end"], leg_fatigue_30s.REST_BETWEEN_TRIALS, T_r_hat)
    )
    assert (tmp_path / "serial" / "leg-fatigue-30s" / "latest" / "metrics.json").is_file()


def test_the_fc_estimate_is_carried_into_its_next_trial():
    spec = common.tracking_trial("test", "fc-2", "subject2-rl", "fc", "2s", 1.0, 0)
    previous = type(
        "Previous", (), {"metrics": {"fatigue_end": 0.5, "fatigue_estimate_end": 0.6}}
    )()
    carried = common.carry_rest(previous, spec, rest=180.0)
    phi_hat = recovered(0.6, 180.0, common.estimates("subject2-rl")["T_r_hat"])
    assert carried.controller("fc")["phi_hat0"] == phi_hat
    assert [m["phi_hat0"] for m in carried.metrics if m["type"] == common.FATIGUE_METRIC] == [
        phi_hat
    ]
    T_r = load_participant(common.RIG, "subject2-rl").muscles["quadriceps"]["fatigue"][
        "recovery_time"
    ]
    assert carried.overrides[common.INITIAL_FITNESS] == recovered(0.5, 180.0, T_r)


def test_paired_test_pairs_by_leg_and_by_subject():
    legs = common.LEGS
    a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    b = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0]  # every leg lower: W = 0 by leg
    test = common.paired_test(legs, a, b)
    assert test["mean_difference"] == pytest.approx(-3.5) and test["same_sign"] == 1.0
    assert test["W_legs"] == 0.0 and test["p_legs"] == pytest.approx(
        1.0 / 32.0
    )  # exact, two-sided, n = 6
    assert test["n_subjects"] == 3.0 and test["p_subjects"] == pytest.approx(
        0.25
    )  # the smallest p with n = 3
    paper = common.paired_test(
        legs, [0.617, 0.705, 0.549, 0.406, 0.919, 0.614], [0.719, 0.704, 0.579, 0.408, 0.860, 0.605]
    )
    assert paper["W_legs"] == 9.0 and paper["p_legs"] == pytest.approx(
        0.84375
    )  # paper 001 footnote 5: W = 9
    assert paper["mean_difference"] == pytest.approx(-0.011, abs=5e-4) and paper[
        "sd_difference"
    ] == pytest.approx(0.053, abs=5e-4)
    assert common.subject_of("subject3-ll") == "subject3"


def test_first_30_s_of_a_2_min_trial_is_trial_1_of_the_30_s_protocol():
    """Same start, same trial: the 2-min trial's metrics over its first 30 s are trial 1's (run here
    on 40 s, the windows' metrics before 30 s do not depend on the length)."""
    leg = "subject2-rl"
    long = run_trial(
        common.tracking_trial(
            leg_fatigue_2min.SCENARIO.name, "pd-2min", leg, "pd", "2s", 40.0, 0, first=30.0
        )
    ).metrics
    short = run_trial(
        common.tracking_trial(leg_fatigue_30s.SCENARIO.name, "pd-check", leg, "pd", "2s", 30.0, 0)
    ).metrics
    assert long["rms_error_first_30s_deg"] == short["rms_error_deg"]
    assert long["stimulation_rms_first_30s_mA"] == pytest.approx(
        short["stimulation_rms_mA"], rel=1e-12
    )
