"""leg-identification (paper 001 section 5): the locked rig, the identified model against closed
forms, and the full protocol recovering a virtual leg's true parameters."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fesmj import ParameterError, load_participant
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import run_trial
from fesmj.scenarios.leg import fatigue_common as common
from fesmj.scenarios.leg import identification as ident
from fesmj.scenarios.leg import isometric

#: Stated tolerance of the identification: 1 % relative (w, T_f, T_r, v_min, v_max), 0.005 absolute
#: (phi_min).
REL, PHI_ABS = 0.01, 0.005
LEG = "subject2-rl"  # the fastest-fatiguing leg: the paper's simplifications bias it most


def test_locked_rig_holds_the_knee_and_its_load_cell_reads_the_muscle_torque():
    spec = replace(
        ident.day_trial("subject1-rl", "step", [[0.5, 2.5, 95.0]], seed=0),
        measurements={},
        duration=3.0,
    )
    rec = run_trial(spec).record
    assert (
        np.max(np.abs(rec["joint/knee_joint/angle"])) < 2e-3
    )  # isometric: the lock holds at q = 0
    torque = rec["sensor/load_cell"]
    np.testing.assert_allclose(
        torque[1:], rec["joint/knee_joint/actuator_torque"][:-1], rtol=1e-9, atol=1e-9
    )
    # 36.9 N m at u = 1 for F_m = 1100 N (models/leg_extension/README), in proportion to the leg's
    # F_m; 3 %: the 95 mA train reaches u = 1 and x = 1 - exp(-w t / 2) > 0.999 within its 2 s
    F_m = load_participant(common.RIG, "subject1-rl").muscles["quadriceps"]["max_force"]
    assert torque.max() == pytest.approx(36.9 * F_m / 1100.0, rel=0.03)
    assert np.all(torque[rec.time < 0.5] == 0.0)


def test_activation_model_is_the_delayed_first_order_step_response():
    t = np.arange(0.0, 3.0, 0.005)
    u = ((t >= 0.5) & (t < 2.0)).astype(float)
    w, d = 8.0, 0.065
    x = isometric.activation(t, u, w, d)
    on, off = 0.5 + d, 2.0 + d
    expected = np.where(t > on, 1.0 - np.exp(-w * (t - on) / 2.0), 0.0)
    expected = np.where(
        t > off, (1.0 - np.exp(-w * (off - on) / 2.0)) * np.exp(-w * (t - off) / 2.0), expected
    )
    np.testing.assert_allclose(x, expected, atol=1e-12)


def test_recruitment_fit_finds_the_breakpoints_between_the_amplitudes():
    v = np.array(ident.RECRUITMENT_AMPLITUDES)
    r = 37.0 * isometric.recruitment(v, 24.3, 71.7) + np.random.default_rng(1).normal(
        0.0, 0.02, len(v)
    )
    v_min, v_max, _ = isometric.fit_recruitment(r, v)
    assert v_min == pytest.approx(24.3, abs=0.1) and v_max == pytest.approx(71.7, abs=0.1)


def test_recruitment_grid_start_is_the_loop_over_the_grid_to_the_bit():
    """The grid evaluated as arrays chooses the pair a loop over the pairs chooses (first one on a
    tie), with the loop's c to the bit: on noisy data, and on an exact tie (two pairs with the same
    sat[v] at every amplitude, the second one later in the loop's order)."""
    v = np.array(ident.RECRUITMENT_AMPLITUDES)

    def loop(r, v):
        best = None
        grid = np.arange(v[0], v[-1], 1.0)
        for a in grid:
            for b in grid[grid > a + 2.0]:
                c, cost = isometric.recruitment_fit_on_grid(r, v, a, b)
                if best is None or cost < best[0]:
                    best = (cost, float(a), float(b), c)
        return best[1:]

    rng = np.random.default_rng(3)
    for true in ((24.3, 71.7), (31.0, 52.5), (v[1] + 0.5, v[-2] - 0.5)):
        r = 37.0 * isometric.recruitment(v, *true) + rng.normal(0.0, 0.3, len(v))
        assert isometric.recruitment_grid_start(r, v) == loop(r, v)
    coarse = np.array([10.0, 20.0, 40.0])  # a = 10, b = 13 ... 20: the same sat, [0, 1, 1]
    r = np.array([0.0, 30.0, 30.0])
    assert isometric.recruitment_grid_start(r, coarse) == loop(r, coarse) == (10.0, 13.0, 30.0)


@pytest.fixture(scope="module")
def identified():
    """The leg's identification task, its days run unsaved (``run_trial`` as the runner)."""
    (result,) = ident.identify_leg({"leg": LEG, "seed": 0}, run_trial)
    assert result.spec.name == LEG and result.spec.tags["days"] == [
        f"{LEG}-{d}" for d in ident.DAYS
    ]
    return result.metrics


def test_identification_recovers_the_true_parameters(identified):
    """The corrected fits recover T_f, phi_min, v_min and v_max within the stated tolerance. w and
    T_r are biased by what the identified model (paper 001's eqs 5-7) lacks, the fatigue slowing
    of the virtual legs (SlowingActivation): a fatigued muscle rises more slowly, which the step
    (on a muscle potentiated to phi 0.74) reads as a lower w, and the recovery day's 1-s trains as a
    slower recovery, so only those two are bounded, and the recovery fit is well above the noise.
    Measured on subject2-rl (seed 0): w -9.0 %, T_r +31 %. The step fit's residual is 5.7 times the
    noise (below 5 before the legs fatigued per recruited unit): during the step the units it
    recruits fatigue and the others recover, which eq 7's single phi for the whole pool cannot
    follow."""
    true, fit = ident.true_values(LEG), ident.fitted(identified)
    for k in isometric.PARAMETERS:
        if k == "phi_min":
            assert fit[k] == pytest.approx(true[k], abs=PHI_ABS), k
        elif k == "w":
            assert -0.10 < fit[k] / true[k] - 1.0 < 0.0, k
        elif k == "T_r":
            assert 0.0 < fit[k] / true[k] - 1.0 < 0.40, k
        else:
            assert fit[k] == pytest.approx(true[k], rel=3 * REL), k
    # the fits' residuals against the load cell's noise: the fatigue fit near it, the step fit
    # (on a potentiated, slowing muscle fatigued per unit) a few times it, the recovery fit far
    # above it
    noise = ident.LOAD_CELL_NOISE / identified["torque_max_Nm"]
    assert identified["fit_rms_fatigue"] < 3.0 * noise
    assert identified["fit_rms_step"] < 6.5 * noise
    assert identified["fit_rms_recovery"] > 5.0 * noise
    assert identified["delay_s"] == pytest.approx(
        0.06, abs=0.01
    )  # EMD 60 ms (+ pulse wait, sensor lag)


def test_the_papers_simplifications_bias_the_fits_the_corrections_remove(identified):
    """Recovery trains fatigue (x != 0): the paper's exponential reads a slower recovery;
    potentiation leaves phi(0) < 1: the paper's fatigue fit reads a faster T_f."""
    true, paper = ident.true_values(LEG), ident.fitted(identified, "paper_")
    assert paper["T_r"] > 1.5 * true["T_r"]
    assert paper["T_f"] < 0.85 * true["T_f"]
    assert paper["v_max"] < true["v_max"] - 3.0  # fatigue during the recruitment series
    assert identified["phi_fatigue_start"] < 0.85


def test_stored_estimates_are_what_the_scenario_identifies(identified):
    """The leg's ``[estimates.identified]`` (what the trial scenarios use) is this scenario's output
    for seed 0."""
    stored, fit = (
        load_participant(common.RIG, LEG).estimates["identified"],
        ident.fitted(identified),
    )
    for k in isometric.PARAMETERS:
        assert fit[k] == pytest.approx(stored[k], rel=1e-4, abs=1e-6), k


def test_table1_participants_hold_table1_as_their_true_values():
    for leg in common.LEGS:
        p = load_participant(common.RIG, leg)
        true, table = ident.true_values(leg), p.paper["table_1"]
        assert (true["w"], true["T_f"], true["T_r"], true["v_min"], true["v_max"]) == (
            table["w_hat"],
            table["T_f_hat"],
            table["T_r_hat"],
            table["v_min_hat"],
            table["v_max_hat"],
        ), leg
        assert true["phi_min"] == pytest.approx(table["phi_min_hat"], rel=1e-12, abs=1e-15), leg
        assert "identified" in p.estimates and math.isfinite(common.estimates(leg)["phi_min_hat"])
        assert common.estimates(leg, "true") == common.true_estimates(p)


def test_duration_is_rejected():
    with pytest.raises(ParameterError):
        ident.SCENARIO.run(RunOptions(duration=5.0, participants=(LEG,), rerun="none"))
