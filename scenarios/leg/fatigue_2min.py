"""leg-fatigue-2min: paper 001's second set of experiments (Tables 3 and 4): one 2-minute trial per
leg of the 0-45 deg sinusoid of period 2 s, FC and PD, each on a rested leg.

    fesmj run leg-fatigue-2min [--controller fc|pd] [--participant NAME ...] [--duration S]
        [--seed N] [--rerun ...]

Without ``--controller`` both run. Metrics per trial: RMS error and RMS current (Table 3:
``rms_error_deg``, ``stimulation_rms_mA``), the fatigue estimate phi_hat at the end (Table 4,
``fatigue_estimate_end``: the FC controller's own; for PD the same estimator run on PD's commands,
as the paper's Table 4 has one for PD too), the true fatigue state at the end (``fatigue_end``), and
the RMS error over the first 30 s (``rms_error_first_30s_deg``; identical to trial 1 of
``leg-fatigue-30s``: same start, same trial) to show how much each controller degrades over the 2
minutes, with the RMS current over the first 30 s (``stimulation_rms_first_30s_mA``: Table 2's
current, the strength calibration's second target, see the leg README) and the mean error q_d - q in
the first and last 30 s (``mean_error_first_30s_deg``, ``mean_error_last_30s_deg``: how far the leg
sags below the trajectory as it fatigues). Summary rows: ``<leg>/<controller>`` and ``<controller>``
(the mean over the legs run), and ``paired/rms_error_deg``, ``paired/fatigue_estimate_end``: FC - PD
over the legs (:func:`~fesmj.scenarios.leg.fatigue_common.paired_test`: mean and SD of the
difference, Wilcoxon signed-rank by leg as the paper pairs them and by subject, the independent
units).

Table 4 (the end fatigue estimate, FC vs PD). In the Riener model (paper 001 eq 7) fatigue advances
at a rate proportional to the activation x, so a controller that keeps the torque up as phi falls
(FC divides its virtual control by phi_hat, eq 25) raises x and fatigues faster, while PD lets the
torque and the tracking fall (its leg sags, the mean-error rows). The estimate is not the cause: the
identified estimates equal the true values to < 0.2 %, so phi_hat equals the true phi to < 0.002 for
both controllers. What offsets FC's compensation is PD's own cost: on a fresh leg PD at Table 1's
gains overshoots and rings near the leg's 1 Hz pendulum frequency (a third to a half of its error
power at 0.8-2 Hz in the first 30 s), which costs activation too. FC - PD, end phi_hat, mean +/- SD
over the six legs (measured, 2-min trials, seed 0):

    knee viscosity B3 1.5, subject 1's strength on every leg (the audit):
        -0.080 +/- 0.068, 6 of 6 lower, W = 0, p = 0.031
    B3 0.41 (relaxed knee), subject 1's strength:
        -0.049 +/- 0.083, 4 of 6 lower, W = 5
    B3 0.41, each leg's strength calibrated to its FC currents:
        -0.050 +/- 0.052, 5 of 6 lower, W = 2, p = 0.094
    paper 001 Table 4:
        -0.011 +/- 0.053, 3 of 6 lower, W = 9, p = 0.84

so no significant difference at 5 % by leg, as the paper concludes, though FC is lower more
consistently than in the paper (the model's mechanism above); by subject (n = 3) no test can be
significant. The strength calibration mostly moves Subject 2 RL (-0.188 -> -0.090: a stronger leg
needs less activation for the same torque). Paper 001's printed FC mean 0.533 is not the mean of its
six values (0.635); the PD mean 0.646 and the difference mean -0.011 are.
"""

from __future__ import annotations

from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.leg import fatigue_common as common
from fesmj.scenarios.leg.fatigue_30s import PAPER_TABLE_2, paper_cells

DURATION, FIRST = 120.0, 30.0
SUMMARY = (
    "rms_error_deg",
    "steady_state_rms_error_deg",
    "stimulation_rms_mA",
    "fatigue_end",
    "fatigue_estimate_end",
    "rms_error_first_30s_deg",
    "stimulation_rms_first_30s_mA",
    "mean_error_first_30s_deg",
    "mean_error_last_30s_deg",
)

#: Paper 001 Table 3: per leg, then the mean and SD over the six legs.
PAPER_TABLE_3 = {
    "fc": {
        "rms_error_deg": (3.26, 3.24, 4.11, 3.92, 4.08, 4.08, 3.78, 0.418),
        "stimulation_rms_mA": (51.6, 37.2, 35.4, 40.1, 37.9, 37.2, 39.9, 5.92),
    },
    "pd": {
        "rms_error_deg": (7.66, 6.96, 7.28, 7.71, 12.8, 11.9, 9.0, 2.57),
        "stimulation_rms_mA": (37.2, 37.9, 37.9, 41.3, 36.4, 41.0, 38.6, 2.06),
    },
}
#: Paper 001 Table 4: the fatigue state estimate at the end of the 2-min trials (mean, SD as
#: printed; the printed FC mean 0.533 is not the mean of its six values, 0.635).
PAPER_TABLE_4 = {
    "fc": (0.617, 0.705, 0.549, 0.406, 0.919, 0.614, 0.533, 0.171),
    "pd": (0.719, 0.704, 0.579, 0.408, 0.860, 0.605, 0.646, 0.153),
    "difference": (-0.102, 0.001, -0.030, -0.002, 0.059, 0.009, -0.011, 0.053),
}


def trial_name(controller: str, leg: str) -> str:
    return f"{controller}-{leg}"


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    return [
        common.tracking_trial(
            SCENARIO.name, trial_name(c, leg), leg, c, "2s", duration, options.seed, first=FIRST
        )
        for c in SCENARIO.controller_names(options)
        for leg in SCENARIO.participant_names(options)
    ]


def _three(values):
    return [None if v is None or v != v else f"{v:.3f}" for v in values]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    names, legs = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    duration = SCENARIO.duration(options)
    out = Report()
    for c in names:
        trials = [metrics[trial_name(c, leg)] for leg in legs]
        out.summary.update(
            {f"{leg}/{c}": {k: m[k] for k in SUMMARY} for leg, m in zip(legs, trials, strict=True)}
        )
        out.summary[c] = common.mean_over(trials, SUMMARY)

    def cells(c, key):
        values = [metrics[trial_name(c, leg)][key] for leg in legs]
        return [*values, *mean_sd(values)]

    header = ("", "", *legs, "mean", "SD")
    rows = []
    for c in names:
        for key, label in (
            ("rms_error_deg", "RMS error [deg]"),
            ("stimulation_rms_mA", "RMS current [mA]"),
        ):
            rows.append((c.upper(), label, *cells(c, key)))
            rows.append(("", "  paper 001", *paper_cells(PAPER_TABLE_3, c, key, legs)))
    out.tables.append(
        print_table(
            f"\nleg-fatigue-2min: one {duration:g}-s trial per leg (0-45 deg, period 2 s), "
            "simulated beside paper 001 Table 3 (paper's mean and SD over all six legs)",
            header,
            rows,
        )
    )
    diff = _fatigue_table(out, metrics, names, legs, cells, header)
    _sag_table(out, names, legs, cells, header, duration)
    if len(names) == 2 and len(legs) >= 2:
        _paired_table(out, metrics, legs)
    out.tables.append(common.gains_table(legs, names))

    title = f"one {duration:g}-s trial per leg (paper 001 Table %d; mean and SD of its six legs)"
    for key, metric in (
        ("rms_error_deg", "RMS error [deg]"),
        ("stimulation_rms_mA", "RMS current [mA]"),
    ):
        out.comparisons.append(
            common.comparison(
                title % 3,
                metric,
                legs,
                [(c.upper(), cells(c, key)[:-2], PAPER_TABLE_3[c][key]) for c in names],
            )
        )
    out.comparisons.append(
        common.comparison(
            title % 4,
            "phi_hat at the end",
            legs,
            [(c.upper(), cells(c, "fatigue_estimate_end")[:-2], PAPER_TABLE_4[c]) for c in names],
        )
    )
    if diff is not None:
        out.comparisons.append(
            common.comparison(
                title % 4, "phi_hat FC - PD", legs, [("FC-PD", diff, PAPER_TABLE_4["difference"])]
            )
        )
    return out


def _fatigue_table(out: Report, metrics, names, legs, cells, header) -> list[float] | None:
    """Paper 001 Table 4: the end fatigue estimate (and the true state) per controller; returns the
    per-leg FC - PD differences of the estimate when both controllers ran."""

    def paper4(key):
        values = PAPER_TABLE_4[key]
        return _three([values[common.LEGS.index(leg)] for leg in legs] + list(values[6:]))

    rows, diff = [], None
    for c in names:
        rows.append(
            (
                f"{c.upper()} controller",
                "estimate phi_hat",
                *_three(cells(c, "fatigue_estimate_end")),
            )
        )
        rows.append(
            (
                "",
                "  paper 001" + (" (printed mean; its six: 0.635)" if c == "fc" else ""),
                *paper4(c),
            )
        )
        rows.append(("", "true phi", *_three(cells(c, "fatigue_end"))))
    if len(names) == 2:
        diff = [
            metrics[trial_name("fc", leg)]["fatigue_estimate_end"]
            - metrics[trial_name("pd", leg)]["fatigue_estimate_end"]
            for leg in legs
        ]
        rows.append(("Difference", "estimate FC - PD", *_three([*diff, *mean_sd(diff)])))
        rows.append(("", "  paper 001", *paper4("difference")))
    out.tables.append(
        print_table(
            "\nfatigue state at the end of the 2-min trials: the estimate (paper 001 Table 4) and "
            "the true state",
            header,
            rows,
        )
    )
    return diff


def _sag_table(out: Report, names, legs, cells, header, duration: float) -> None:
    """RMS error over the first 30 s and the whole trial, and the mean error (sag) in the first and
    last 30 s."""
    rows = []
    for c in names:
        first, whole = cells(c, "rms_error_first_30s_deg"), cells(c, "rms_error_deg")
        rows.append((c.upper(), "first 30 s (= 30-s trial 1)", *first))
        rows.append(("", f"whole {duration:g} s", *whole))
        rows.append(
            (
                "",
                "  increase",
                *(b - a for a, b in zip(first[:-2], whole[:-2], strict=True)),
                whole[-2] - first[-2],
                None,
            )
        )
        paper = [
            b - a
            for a, b in zip(
                PAPER_TABLE_2[c]["rms_error_deg"], PAPER_TABLE_3[c]["rms_error_deg"], strict=True
            )
        ]
        rows.append(
            (
                "",
                "  paper: Table 3 - Table 2",
                *[paper[common.LEGS.index(leg)] for leg in legs],
                paper[6],
                None,
            )
        )
        sag_first, sag_last = (
            cells(c, "mean_error_first_30s_deg"),
            cells(c, "mean_error_last_30s_deg"),
        )
        rows.append(("", "mean error, first 30 s", *sag_first))
        rows.append(("", "mean error, last 30 s", *sag_last))
    out.tables.append(
        print_table(
            "\nRMS error [deg] over 30 s and over 2 min: PD degrades with fatigue, FC does not "
            "(paper 001 section 7); mean error q_d - q [deg] (> 0: the leg sags below the "
            "trajectory) in the first and last 30 s",
            header,
            rows,
        )
    )


def _paired_table(out: Report, metrics, legs) -> None:
    """Paired FC - PD tests over the legs run (and by subject), with paper 001's footnoted
    results."""
    rows = []
    for key, label, paper in (
        ("rms_error_deg", "RMS error FC - PD [deg]", "W = 0 (footnote 4: significant)"),
        ("fatigue_estimate_end", "phi_hat FC - PD", "W = 9, p = 0.84 (footnote 5)"),
    ):
        test = common.paired_test(
            legs, *([metrics[trial_name(c, leg)][key] for leg in legs] for c in ("fc", "pd"))
        )
        out.summary[f"paired/{key}"] = test
        rows += common.paired_rows(label, test)
        rows.append(("", "  paper 001 (by leg, n = 6)", paper, ""))
    out.tables.append(
        print_table(
            "\npaired FC - PD over the legs run (paper 001 pairs the six legs; they are three "
            "subjects' two legs, "
            "so only the by-subject test treats independent units; deterministic virtual legs)",
            ("comparison", "statistic", "value", ""),
            rows,
        )
    )


SCENARIO = Scenario(
    "leg-fatigue-2min",
    "one 2-min trial per leg, FC vs PD, with the end fatigue state",
    "paper 001 Tables 3, 4",
    ("fc", "pd"),
    "fc",
    plan,
    report,
    participants=common.LEGS,
    compare=True,
    default_duration=DURATION,
    # pinned: the paper's demonstration leg, full 2 min (~14 s of test time);
    # leg-fatigue-30s pins subject2-rl
    regression=(
        {"controller": "fc", "participants": ("subject1-rl",)},
        {"controller": "pd", "participants": ("subject1-rl",)},
    ),
)
