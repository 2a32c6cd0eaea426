"""leg-trajectories: the four trajectories of paper 002 Table III (constant 6 s, constant 2 s,
triple periodic 2/4/6 s, triple periodic with a 65 deg range).

    fesmj run leg-trajectories [--controller rise|pd] [--participant NAME ...] [--duration S]
        [--rerun ...]

The paper gives the periods, not the ranges (10-50 deg here; 10-75 deg for the "higher range of
motion of 65 deg"), nor the trials' length (30 s here); RMS over the whole trial and the maximum
|error| after 4 s, as in ``leg-tracking``. On the reference leg ``subject3-rl`` the RMS ordering of
Table III holds (constant 6 s 3.57 < triple 4.25 < constant 2 s 7.23 < higher range 8.97 deg; paper
2.88, 3.27, 4.11, 5.46), and of the maximum steady-state error ordering (paper 6.13 < 7.82 < 10.67 <
12.48) the part triple 7.91 < constant 2 s 13.08 < higher range 22.11 does; constant 6 s (8.47) >
triple does not. Why: the 6-s trajectory's maximum after 4 s comes from its second period
(t = 7.4 s) while RISE's integral, which carries the gravity-balancing stimulation, is still
converging: the largest |error| per 2-s window falls from 8.5 deg (6-8 s) to 3.2 deg (28-30 s);
taken after 24 s it is 5.8 deg, below the triple's 7.8. The "after 4 s" of the paper's definition is
shorter than one 6-s period, so for a slow trajectory its maximum measures how fast RISE converges
as much as its steady state; a paper leg that converged within one period would give the paper's
order. The higher range lies partly beyond what this leg's quadriceps can hold against gravity and
the 4.5 kg.
"""

from __future__ import annotations

from fesmj.experiment.evaluate_protocols import Metric, Protocol, mean_of
from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.leg import common

#: Paper 002 Table III: (RMS error, maximum steady-state error) in deg, one subject, RISE.
PAPER_TABLE_III = {
    "constant-6s": (2.88, 6.13),
    "constant-2s": (4.11, 10.67),
    "triple": (3.27, 7.82),
    "triple-high-range": (5.46, 12.48),
}
LABELS = {
    "constant-6s": "constant 6 s",
    "constant-2s": "constant 2 s",
    "triple": "triple periodic (6, 4, 2 s)",
    "triple-high-range": "triple periodic, 65 deg range",
}
METRICS = ("rms_error_deg", "max_steady_state_error_deg", "stimulation_rms_mA")


def trial_name(controller: str, participant: str, trajectory: str) -> str:
    return f"{controller}-{participant}-{trajectory}"


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    refs = common.trajectories()
    return [
        TrialSpec(
            **common.trial(
                SCENARIO.name,
                trial_name(c, who, traj),
                c,
                who,
                refs[traj],
                duration,
                options.seed,
                [common.tracking(c)],
            )
        )
        for c in SCENARIO.controller_names(options)
        for who in SCENARIO.participant_names(options)
        for traj in PAPER_TABLE_III
    ]


def participant_table(
    metrics: dict[str, dict], names: tuple[str, ...], who: str, duration: float
) -> list[str]:
    """One participant's table, a row per trajectory, each controller's RMS and maximum
    steady-state error beside Table III's (RISE, one subject; columns ``sim`` for one
    controller, named after each when several run), then the RMS orderings."""
    tag = (lambda c: "sim") if len(names) == 1 else (lambda c: c.upper())
    header = [
        "trajectory",
        *(f"RMS {tag(c)}" for c in names),
        "RMS paper",
        *(f"max SSE {tag(c)}" for c in names),
        "max SSE paper",
        *(f"stim RMS {tag(c) + ' ' if len(names) > 1 else ''}(mA)" for c in names),
    ]
    rows = []
    for traj, (paper_rms, paper_sse) in PAPER_TABLE_III.items():
        ms = [metrics[trial_name(c, who, traj)] for c in names]
        rows.append(
            (
                LABELS[traj],
                *(m["rms_error_deg"] for m in ms),
                paper_rms,
                *(m["max_steady_state_error_deg"] for m in ms),
                paper_sse,
                *(m["stimulation_rms_mA"] for m in ms),
            )
        )
    tables = [
        print_table(
            f"\nleg-trajectories: {' and '.join(c.upper() for c in names)}, {duration:g} s per "
            f"trajectory, participant {who}",
            header,
            rows,
        )
    ]
    lines = []
    for c in names:
        order = sorted(
            PAPER_TABLE_III, key=lambda k: metrics[trial_name(c, who, k)]["rms_error_deg"]
        )
        lines.append(
            f"RMS ordering, simulated{'' if len(names) == 1 else ' ' + c.upper()}: "
            + " < ".join(order)
        )
    lines.append("RMS ordering, paper 002: constant-6s < triple < constant-2s < triple-high-range")
    print("\n".join(lines))
    return [*tables, "\n".join(lines)]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    out = Report()
    duration = SCENARIO.duration(options)
    who_all = SCENARIO.participant_names(options)
    names = SCENARIO.controller_names(options)
    for c in names:
        for traj in PAPER_TABLE_III:
            trials = [metrics[trial_name(c, who, traj)] for who in who_all]
            for who, m in zip(who_all, trials, strict=True):
                out.summary[f"{who}/{c}/{traj}"] = {k: m[k] for k in METRICS}
            out.summary[f"{c}/{traj}"] = {k: mean_sd([m[k] for m in trials])[0] for k in METRICS}
    for who in who_all:
        out.tables += participant_table(metrics, names, who, duration)
    for c in names:
        short = {
            "constant-6s": "const 6 s",
            "constant-2s": "const 2 s",
            "triple": "triple",
            "triple-high-range": "triple 65°",
        }
        who = common.leg_label(who_all[0]) if len(who_all) == 1 else f"{len(who_all)} legs"
        for i, (key, metric) in enumerate(
            (
                ("rms_error_deg", "RMS error (deg)"),
                ("max_steady_state_error_deg", "max SS error, t > 4 s (deg)"),
            )
        ):
            rows = [
                row
                for traj, paper in PAPER_TABLE_III.items()
                for row in common.mean_rows(
                    short[traj],
                    who_all,
                    [metrics[trial_name(c, w, traj)][key] for w in who_all],
                    (paper[i], None),
                )
            ]
            out.comparisons.append(
                Comparison(
                    f"{c.upper()}, {who}, {duration:g} s per trajectory "
                    "(paper 002 Table III: RISE, one subject)",
                    metric,
                    rows,
                )
            )
    return out


def evaluation_score(summary: dict, row: str) -> dict[str, float]:
    """``fesmj evaluate``'s numbers of controller ``row``: the RMS error per trajectory and their
    mean (deg)."""
    per = {t: float(summary[f"{row}/{t}"]["rms_error_deg"]) for t in PAPER_TABLE_III}
    return {"rms_error_mean_of_4_deg": mean_of(per.values())} | {
        f"rms_error_{t}_deg": v for t, v in per.items()
    }


PAPER_RMS = {t: rms for t, (rms, _max) in PAPER_TABLE_III.items()}

SCENARIO = Scenario(
    "leg-trajectories",
    "the four trajectories of Table III (periods and range of motion)",
    "paper 002 Table III",
    common.CONTROLLERS,
    "rise",
    plan,
    report,
    participants=common.LEGS,
    default_participants=(common.REFERENCE_PARTICIPANT,),
    default_duration=30.0,
    open_to_registered=True,
    evaluation=Protocol(
        "leg-trajectories",
        "leg",
        "four trajectories (constant 6 s, 2 s, triple periodic, 65 deg range), paper 002 Table III",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        (
            Metric("rms_error_mean_of_4_deg", "RMS error, mean of the 4 (deg)"),
            *(Metric(f"rms_error_{t}_deg", f"RMS {t} (deg)") for t in PAPER_TABLE_III),
        ),
        evaluation_score,
        {
            "rise": {
                "rms_error_mean_of_4_deg": mean_of(PAPER_RMS.values()),
                **{f"rms_error_{t}_deg": v for t, v in PAPER_RMS.items()},
            }
        },
        "paper 002 Table III (RISE, one subject)",
        quick_duration=8.0,
    ),
)
