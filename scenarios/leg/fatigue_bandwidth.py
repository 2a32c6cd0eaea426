"""leg-fatigue-bandwidth: paper 001's third set of experiments (Table 5): a faster (period 1 s,
0-35 deg) and a slower (period 4 s, 0-45 deg) sinusoid, five 30-s trials each on both legs of
Subject 2, with the fatigue-compensating controller (FC) and the PD + NN baseline (Wang
et al. 2013).

    fesmj run leg-fatigue-bandwidth [--controller fc|pd-nn] [--participant NAME ...] [--duration S]
        [--seed N] [--rerun ...]

Without ``--controller`` both run. Steady-state RMS ignores the first two periods (2-30 s and
8-30 s, as Table 5). The five trials of a trajectory form a session as in ``leg-fatigue-30s``
(rested start, 3-min rests, fatigue and its estimate carried over); each trajectory is its own
session on a rested leg. PD + NN uses the leg's Table 1 PD gains and
:class:`~fesmj.controllers.PDNN`'s NN defaults (the paper gives no gains for it). Summary rows:
``<leg>/<controller>/<1s|4s>`` (the means over the five trials), ``<controller>/<1s|4s>`` (their
mean over the legs run) and ``<controller>`` (the mean over the legs and both trajectories,
Table 5's four columns).

Table 5's RMS currents (15-25 mA) are below Subject 2's Table 1 thresholds (25-26 mA), and the paper
says the subjects of the first two sets were unavailable for this one: its legs did not have
Table 1's recruitment, which the virtual legs keep, so the currents are not comparable (the errors
roughly are).

Table 5's direction (FC < PD + NN in all four columns) holds: FC 5.62, 4.68, 4.06, 4.16 deg, PD + NN
17.8, 5.82, 7.87, 8.71 (1-s RL, 1-s LL, 4-s RL, 4-s LL; paper FC 5.75, 3.96, 3.36, 3.89, PD + NN
7.39, 5.59, 5.74, 4.18). The audit's reversal at 4 s on RL (FC 5.05, PD + NN 4.54 deg) was the
plant's: with Subject 1's strength (1100 N) Subject 2 RL needed more activation than FC's soft
Table 1 gains (alpha 4, ks 0.07) gave, and the knee viscosity B3 = 1.5 damped PD + NN. Measured on
these sessions (FC vs PD + NN, 4-s RL): B3 1.5 and 1100 N 5.05 vs 4.54; B3 0.41 and 1100 N 4.93 vs
5.23; B3 1.5 and the calibrated 1420 N 4.06 vs 4.11; B3 0.41 and 1420 N 4.06 vs 7.87. PD + NN is
worse than in the paper because it runs Table 1's PD gains (the paper gives none for it): on the
lightly damped knee they ring at 1.1-1.4 Hz at 4 s, and at 1 s the derivative term alone swings
about 34 mA, so the command saturates and the NN feedforward drifts to a negative bias (1-s RL).
"""

from __future__ import annotations

from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import Chain
from fesmj.scenarios.leg import fatigue_common as common
from fesmj.scenarios.leg.fatigue_30s import LABELS, METRICS, REST_BETWEEN_TRIALS, TRIALS

DURATION = 30.0
TRAJECTORIES = ("1s", "4s")

#: Paper 001 Table 5 (Subject 2, means over five trials): (1-s RL, 1-s LL, 4-s RL, 4-s LL).
PAPER_TABLE_5 = {
    "fc": {
        "rms_error_deg": (5.75, 3.96, 3.36, 3.89),
        "steady_state_rms_error_deg": (5.28, 3.77, 3.17, 3.35),
        "stimulation_rms_mA": (20.2, 19.7, 15.1, 24.1),
    },
    "pd-nn": {
        "rms_error_deg": (7.39, 5.59, 5.74, 4.18),
        "steady_state_rms_error_deg": (6.56, 5.03, 4.70, 4.12),
        "stimulation_rms_mA": (25.1, 23.0, 19.4, 23.4),
    },
}
PAPER_LEGS = ("subject2-rl", "subject2-ll")


def trial_name(controller: str, leg: str, trajectory: str, k: int) -> str:
    return f"{controller}-{leg}-{trajectory}-{k}"


def plan(options: RunOptions) -> list[Chain]:
    duration = SCENARIO.duration(options)
    return [
        common.session(
            [
                common.tracking_trial(
                    SCENARIO.name, trial_name(c, leg, traj, k), leg, c, traj, duration, options.seed
                )
                for k in range(1, TRIALS + 1)
            ],
            REST_BETWEEN_TRIALS,
        )
        for c in SCENARIO.controller_names(options)
        for traj in TRAJECTORIES
        for leg in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    names, legs = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    duration = SCENARIO.duration(options)
    columns = [(traj, leg) for traj in TRAJECTORIES for leg in legs]
    out = Report()
    for c in names:
        cells = {
            (traj, leg): common.mean_over(
                [metrics[trial_name(c, leg, traj, k)] for k in range(1, TRIALS + 1)], METRICS
            )
            for traj, leg in columns
        }
        out.summary.update({f"{leg}/{c}/{traj}": row for (traj, leg), row in cells.items()})
        for traj in TRAJECTORIES:
            out.summary[f"{c}/{traj}"] = common.mean_over(
                [cells[traj, leg] for leg in legs], METRICS
            )
        out.summary[c] = common.mean_over(list(cells.values()), METRICS)

    header = ("", "", *(f"{common.TRAJECTORIES[traj][2]:g}-s {leg}" for traj, leg in columns))
    rows = []
    for c in names:
        for metric in METRICS:
            rows.append(
                (
                    c.upper(),
                    LABELS[metric],
                    *(out.summary[f"{leg}/{c}/{traj}"][metric] for traj, leg in columns),
                )
            )
            paper = PAPER_TABLE_5[c][metric]
            rows.append(
                (
                    "",
                    "  paper 001",
                    *(
                        paper[2 * TRAJECTORIES.index(traj) + PAPER_LEGS.index(leg)]
                        if leg in PAPER_LEGS
                        else None
                        for traj, leg in columns
                    ),
                )
            )
    out.tables.append(
        print_table(
            f"\nleg-fatigue-bandwidth: means over {TRIALS} trials of {duration:g} s (1 s period "
            f"0-35 deg, 4 s period 0-45 deg), simulated beside paper 001 Table 5",
            header,
            rows,
        )
    )
    out.tables.append(common.gains_table(legs, names))
    for metric in METRICS:
        out.comparisons.append(
            Comparison(
                f"means over {TRIALS} trials of {duration:g} s, 1-s and 4-s sinusoids (paper 001 "
                "Table 5)",
                LABELS[metric],
                [
                    (
                        f"{c.upper()} {traj} {common.leg_label(leg)}",
                        out.summary[f"{leg}/{c}/{traj}"][metric],
                        PAPER_TABLE_5[c][metric][
                            2 * TRAJECTORIES.index(traj) + PAPER_LEGS.index(leg)
                        ]
                        if leg in PAPER_LEGS
                        else None,
                        None,
                    )
                    for c in names
                    for traj, leg in columns
                ],
            )
        )
    return out


SCENARIO = Scenario(
    "leg-fatigue-bandwidth",
    "1-s (35 deg) and 4-s (45 deg) sinusoids on Subject 2, FC vs PD + NN",
    "paper 001 Table 5",
    ("fc", "pd-nn"),
    "fc",
    plan,
    report,
    participants=PAPER_LEGS,
    compare=True,
    default_duration=DURATION,
    # pinned: PD + NN (pinned nowhere else; FC is in leg-fatigue-30s and -2min), one leg,
    # both trajectories (two 5-trial chains, ~13 s of test time)
    regression=({"controller": "pd-nn", "participants": ("subject2-rl",)},),
)
