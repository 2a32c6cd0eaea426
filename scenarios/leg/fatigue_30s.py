"""leg-fatigue-30s: paper 001's first set of experiments (Table 2): five 30-s trials per leg of the
0-45 deg sinusoid of period 2 s, with the fatigue-compensating controller (FC) and with PD.

    fesmj run leg-fatigue-30s [--controller fc|pd] [--participant NAME ...] [--duration S]
        [--seed N] [--rerun ...]

Without ``--controller`` both run (the table compares them). Metrics per trial: RMS error,
steady-state RMS error ignoring the first two periods (t >= 4 s), RMS of the delivered current
(Table 2: ``rms_error_deg``, ``steady_state_rms_error_deg``, ``stimulation_rms_mA``), and the true
and estimated fatigue state at the start and end (``fatigue_start``, ``fatigue_end``,
``fatigue_estimate_start``, ``fatigue_estimate_end``). Summary rows: ``<leg>/<controller>`` the
means over the five trials, ``<controller>`` their mean over the legs run.

What distinguishes the five trials: the fatigue they leave. Each controller's five trials on a leg
are one session (a :class:`~fesmj.experiment.trial.Chain`) that starts rested (the paper gave 5 min
after tuning) with a rest of ``REST_BETWEEN_TRIALS`` = 3 min between trials (the paper gives none;
3 min is the rest it took as enough between its identification procedures). Each trial starts where
the previous one left the muscle's fitness, recovered over the rest (x = 0, true T_r); the FC's
fatigue estimate phi_hat is carried the same way with its estimate T_r_hat, so the controller knows
the leg is not rested; its NN restarts from the same seeded weights (``--seed``) every trial. There
is no other randomness (the encoder quantises, it adds no noise), so a run is deterministic for a
given seed; the five trials of a session run in order, the sessions (controller x leg) on the
executor's workers, with the same results as a serial run.
"""

from __future__ import annotations

from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import Chain
from fesmj.scenarios.leg import fatigue_common as common

DURATION, TRIALS, REST_BETWEEN_TRIALS = 30.0, 5, 180.0
METRICS = ("rms_error_deg", "steady_state_rms_error_deg", "stimulation_rms_mA")
LABELS = {
    "rms_error_deg": "RMS error [deg]",
    "steady_state_rms_error_deg": "SSRMS error [deg]",
    "stimulation_rms_mA": "RMS current [mA]",
}

#: Paper 001 Table 2 (means over five trials): per leg, then the mean and SD over the six legs, as
#: printed (the FC current's printed SD 6.26 mA is not that of its six values, 5.59).
PAPER_TABLE_2 = {
    "fc": {
        "rms_error_deg": (3.72, 3.48, 4.33, 4.15, 5.00, 2.93, 3.93, 0.72),
        "steady_state_rms_error_deg": (3.43, 3.37, 4.29, 4.05, 4.96, 2.85, 3.82, 0.758),
        "stimulation_rms_mA": (46.2, 44.3, 34.7, 40.9, 34.8, 47.4, 41.4, 6.26),
    },
    "pd": {
        "rms_error_deg": (5.40, 6.94, 8.30, 5.25, 8.85, 5.61, 6.73, 1.56),
        "steady_state_rms_error_deg": (5.25, 6.99, 8.49, 5.08, 8.92, 5.65, 6.73, 1.68),
        "stimulation_rms_mA": (33.6, 36.2, 36.6, 39.3, 36.2, 46.2, 38.0, 4.39),
    },
}


def trial_name(controller: str, leg: str, k: int) -> str:
    return f"{controller}-{leg}-{k}"


def paper_cells(table: dict, controller: str, metric: str, legs: tuple[str, ...]) -> list:
    values = table[controller][metric]
    return [values[common.LEGS.index(leg)] for leg in legs] + list(values[6:])


def plan(options: RunOptions) -> list[Chain]:
    duration = SCENARIO.duration(options)
    return [
        common.session(
            [
                common.tracking_trial(
                    SCENARIO.name, trial_name(c, leg, k), leg, c, "2s", duration, options.seed
                )
                for k in range(1, TRIALS + 1)
            ],
            REST_BETWEEN_TRIALS,
        )
        for c in SCENARIO.controller_names(options)
        for leg in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    names, legs = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    duration = SCENARIO.duration(options)
    out = Report()
    for c in names:
        per_leg = {
            leg: common.mean_over(
                [metrics[trial_name(c, leg, k)] for k in range(1, TRIALS + 1)], METRICS
            )
            for leg in legs
        }
        out.summary.update({f"{leg}/{c}": row for leg, row in per_leg.items()})
        out.summary[c] = common.mean_over(list(per_leg.values()), METRICS)

    header = ("", "", *legs, "mean", "SD")
    rows = []
    for c in names:
        for metric in METRICS:
            per_leg = [out.summary[f"{leg}/{c}"][metric] for leg in legs]
            rows.append((c.upper(), LABELS[metric], *per_leg, *mean_sd(per_leg)))
            rows.append(("", "  paper 001", *paper_cells(PAPER_TABLE_2, c, metric, legs)))
    out.tables.append(
        print_table(
            f"\nleg-fatigue-30s: means over {TRIALS} trials of {duration:g} s (0-45 deg, period 2 "
            "s, "
            f"{REST_BETWEEN_TRIALS:g} s rests), simulated beside paper 001 Table 2 "
            f"(paper's mean and SD over all six legs)",
            header,
            rows,
        )
    )
    rows = []
    for c in names:
        for leg in legs:
            trials = [metrics[trial_name(c, leg, k)] for k in range(1, TRIALS + 1)]
            rows.append(
                (
                    c.upper(),
                    leg,
                    *(m["rms_error_deg"] for m in trials),
                    " ".join(f"{m['fatigue_start']:.2f}" for m in trials),
                    f"{trials[-1]['fatigue_end']:.2f}",
                )
            )
    out.tables.append(
        print_table(
            "\nper trial: RMS error [deg] of trials 1-5 and the true fatigue state at each start "
            "and at the end of trial 5",
            ("", "", *(f"trial {k}" for k in range(1, TRIALS + 1)), "phi at starts", "phi end"),
            rows,
        )
    )
    if len(names) == 2 and len(legs) >= 2:
        rows = []
        for metric in ("rms_error_deg", "steady_state_rms_error_deg"):
            test = common.paired_test(
                legs, *([out.summary[f"{leg}/{c}"][metric] for leg in legs] for c in ("fc", "pd"))
            )
            out.summary[f"paired/{metric}"] = test
            rows += common.paired_rows(f"{LABELS[metric]} FC - PD", test)
        rows.append(
            ("", "  paper 001 (footnote 3: 30 = 5 trials x 6 legs pooled)", "W = 4", "significant")
        )
        out.tables.append(
            print_table(
                f"\npaired FC - PD of the per-leg means over the {TRIALS} trials (the trials of a "
                "leg share its fatigue "
                "history and are deterministic here, not independent replicates; the legs are "
                "three subjects' two legs)",
                ("comparison", "statistic", "value", ""),
                rows,
            )
        )
    out.tables.append(common.gains_table(legs, names))
    for metric in METRICS:
        out.comparisons.append(
            common.comparison(
                f"means over {TRIALS} trials of {duration:g} s (paper 001 Table 2; mean and SD of "
                "its six legs)",
                LABELS[metric],
                legs,
                [
                    (
                        c.upper(),
                        [out.summary[f"{leg}/{c}"][metric] for leg in legs],
                        PAPER_TABLE_2[c][metric],
                    )
                    for c in names
                ],
            )
        )
    return out


SCENARIO = Scenario(
    "leg-fatigue-30s",
    "five 30-s trials per leg, FC vs PD, 0-45 deg sinusoid of period 2 s",
    "paper 001 Table 2",
    ("fc", "pd"),
    "fc",
    plan,
    report,
    participants=common.LEGS,
    compare=True,
    default_duration=DURATION,
    # pinned: one leg (its five trials are one chain; ~18 s of test time), the one whose
    # trials differ most (T_f 20 s); leg-fatigue-2min pins subject1-rl
    regression=(
        {"controller": "fc", "participants": ("subject2-rl",)},
        {"controller": "pd", "participants": ("subject2-rl",)},
    ),
)
