"""arm-disturbance: paper 000 section V-D / Table III / Fig. 5: the elbow regulated at 60 deg (a
step of the reference from 0 at t = 0), with impulse torques at the hand that flex (one trial) or
extend (another trial) the elbow, twice each, beside a trial without disturbance.

    fesmj run arm-disturbance [--controller pd-dc|pd-a] [--participant S1 ...] [--duration S]
        [--rerun ...]

The disturbance: "an impulse torque from the tester" at the end effector: a rectangular torque of
``IMPULSE_TORQUE`` = 1.5 N m about the elbow axis for ``IMPULSE_LENGTH`` = 0.1 s (0.15 N m s, a push
of about 5 N for 0.1 s at the palm, 0.3 m from the elbow), applied to body ``hand`` about the elbow
axis (events with the ``joint_axis_torque`` action, ``arm_common.impulse_events``) at
``DISTURBANCES`` = 10 and 20 s, when the response to the step has settled. It deviates the elbow by
about 8-12 deg ("several degrees", Fig. 5): flexing (q falls) in the flexor trial, extending (q
rises) in the extensor trial.

Settling time (5 %): the paper does not define its band. Here: the time after the step (or after the
impulse's onset) from which the measured angle stays within 5 % of the 60-deg step (3 deg) of its
own steady value (the mean angle over the last 2 s before the next disturbance or the end), the
usual definition relative to the final value (:func:`fesmj.experiment.metrics.settling_time` with
``target=None``). The controllers have no integral action, so they hold the angle with a
steady-state error (PD-DC 0.7-1.6 deg short of 60 on the calibrated participants: the triceps must
hold 60 deg against the passive elastic moment, e1 = v (1 + K beta tau) / (K alpha)); the error is
reported, and so is the settling time to within 3 deg of the *reference* (nan when the steady-state
error exceeds the band). Table III's rows: the step's settling time per trial (over the first 10 s,
before any disturbance, so the three trials agree: they are the same trial until then) and the mean
settling time after the two disturbances of a trial (summary rows
``<participant>/<controller>/<trial>``: ``settling_time_s``, the step's, and
``settling_time_after_disturbance_s``; rows ``<controller>/<trial>``: their means over the
participants run).
"""

from __future__ import annotations

import math

import numpy as np

from fesmj.experiment.evaluate_protocols import Metric, Protocol, mean_of
from fesmj.experiment.metrics import mean_sd, settling_time, steady_value
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.arm import common

TARGET = math.radians(60.0)
DISTURBANCES = (10.0, 20.0)  #: s, onsets of the two impulses
IMPULSE_TORQUE, IMPULSE_LENGTH = 1.5, 0.1  #: N m about the elbow, s
BAND = 0.05 * TARGET  #: 5 % of the step: 3 deg
STEADY_WINDOW = 2.0  #: s, the steady value is the mean over this window before a segment ends
TRIALS = {"none": 0.0, "flexor": -1.0, "extensor": +1.0}  #: trial -> sign of the torque (+ extends)
LABELS = {
    "none": "no disturbance",
    "flexor": "flexor disturbance (flexes the elbow)",
    "extensor": "extensor disturbance (extends the elbow)",
}
#: Paper 000 Table III: settling time of the step (s) and mean settling time after the disturbances
#: (s).
PAPER_TABLE_III = {"none": (7.9, None), "flexor": (8.3, 3.4), "extensor": (6.3, 4.2)}
SUMMARY = {
    "settling_time_s": "step_settling_time_s",
    "settling_time_after_disturbance_s": "mean_settling_time_after_disturbance_s",
    "steady_state_error_deg": "steady_state_error_deg",
    "overshoot_deg": "overshoot_deg",
}


def trial_name(controller: str, who: str, trial: str) -> str:
    return f"{controller}-{who}-{trial}"


def disturbance_metrics(
    record,
    sim,
    disturbed: bool,
    onsets=DISTURBANCES,
    target: float = TARGET,
    band: float = BAND,
    window: float = STEADY_WINDOW,
) -> dict[str, float]:
    """Settling times (s) of the step and after each disturbance, about the steady angle and about
    the reference, peak deviations, steady-state errors and the step's overshoot (deg), from the
    encoder angle (what the experimenter sees)."""
    t = record.time
    q = np.asarray(record["sensor/elbow_angle"], dtype=float)
    end = float(t[-1] + (t[1] - t[0]))
    onsets = [a for a in onsets if a < end] if disturbed else []
    bounds = [0.0, *onsets, end]
    step_end = min(
        DISTURBANCES[0], end
    )  # the same window in every trial (they are identical until then)
    m: dict[str, float] = {
        "step_settling_time_s": settling_time(
            t, q, 0.0, band, step_end, target=None, window=window
        ),
        "step_settling_time_to_reference_s": settling_time(
            t, q, 0.0, band, step_end, target=target
        ),
        "steady_state_error_deg": math.degrees(target - steady_value(t, q, step_end, window)),
        "overshoot_deg": math.degrees(max(float(np.max(q[t < step_end])) - target, 0.0)),
    }
    if not disturbed:
        m["steady_state_error_end_deg"] = math.degrees(
            target - float(np.mean(q[t >= end - window - 1e-9]))
        )
    after = []
    for i, onset in enumerate(onsets, 1):
        before = steady_value(t, q, onset, window)
        dev = q[(t >= onset) & (t < bounds[i + 1])] - before
        ts_i = settling_time(t, q, onset, band, bounds[i + 1], target=None, window=window)
        m[f"disturbance_{i}_peak_deviation_deg"] = math.degrees(
            float(dev[int(np.argmax(np.abs(dev)))])
        )
        m[f"disturbance_{i}_settling_time_s"] = ts_i
        m[f"disturbance_{i}_settling_time_to_reference_s"] = settling_time(
            t, q, onset, band, bounds[i + 1], target=target
        )
        m[f"disturbance_{i}_steady_state_error_deg"] = math.degrees(
            target - steady_value(t, q, bounds[i + 1], window)
        )
        after.append(ts_i)
    m["mean_settling_time_after_disturbance_s"] = float(np.mean(after)) if after else math.nan
    return m


def spec(c: str, who: str, trial: str, duration: float, seed: int = 0) -> TrialSpec:
    sign = TRIALS[trial]
    events = [
        e
        for i, at in enumerate(DISTURBANCES, 1)
        if sign
        for e in common.impulse_events(
            f"{trial} impulse {i}", at, sign * IMPULSE_TORQUE, IMPULSE_LENGTH
        )
    ]
    ref = {"type": "steps", "times": [0.0], "values": [TARGET]}
    return TrialSpec(
        **common.trial(
            SCENARIO.name,
            trial_name(c, who, trial),
            who,
            [common.controller(c, who, ref)],
            duration,
            seed,
            [{"type": "arm_disturbance", "disturbed": bool(sign)}],
            events=events,
            tags={"trial": trial},
        )
    )


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    return [
        spec(c, who, trial, duration, options.seed)
        for c in SCENARIO.controller_names(options)
        for who in SCENARIO.participant_names(options)
        for trial in TRIALS
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    names, who_all = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    out = Report(tables=[table_iii(metrics, names, who_all, SCENARIO.duration(options))])
    for c in names:
        for trial in TRIALS:
            rows = [
                {k: metrics[trial_name(c, who, trial)][v] for k, v in SUMMARY.items()}
                for who in who_all
            ]
            for who, row in zip(who_all, rows, strict=True):
                out.summary[f"{who}/{c}/{trial}"] = row
            out.summary[f"{c}/{trial}"] = {k: mean_sd([r[k] for r in rows])[0] for k in SUMMARY}
        # the step: the three trials are the same trial until the first disturbance, so each
        # participant once, and their mean beside the paper's step of each trial
        step = {
            trial: [metrics[trial_name(c, who, trial)]["step_settling_time_s"] for who in who_all]
            for trial in TRIALS
        }
        several = len(who_all) > 1
        rows = [
            (who, v, None, None) for who, v in zip(who_all, step["none"], strict=True) if several
        ]
        rows += [
            (f"mean, {trial}" if several else trial, mean_sd(step[trial])[0], paper, None)
            for trial, (paper, _) in PAPER_TABLE_III.items()
        ]
        out.comparisons.append(
            Comparison(
                f"{c.upper()}: 5 % settling time after the step (paper 000 Table III, each trial)",
                "settling time (s)",
                rows,
            )
        )
        rows = [
            row
            for trial in ("flexor", "extensor")
            for row in common.mean_rows(
                trial,
                who_all,
                [
                    metrics[trial_name(c, who, trial)]["mean_settling_time_after_disturbance_s"]
                    for who in who_all
                ],
                (PAPER_TABLE_III[trial][1], None),
            )
        ]
        out.comparisons.append(
            Comparison(
                f"{c.upper()}: 5 % settling time after a disturbance, mean of the two "
                "(paper 000 Table III)",
                "settling time (s)",
                rows,
            )
        )
    return out


def table_iii(metrics: dict, names, who_all, duration: float) -> str:
    rows = []
    for c in names:
        for who in who_all:
            for trial in TRIALS:
                m = metrics[trial_name(c, who, trial)]
                dev = (
                    ", ".join(
                        f"{m[f'disturbance_{i}_peak_deviation_deg']:+.1f}"
                        for i in range(1, 3)
                        if f"disturbance_{i}_peak_deviation_deg" in m
                    )
                    or "-"
                )
                each = (
                    ", ".join(
                        f"{m[f'disturbance_{i}_settling_time_s']:.2f}"
                        for i in range(1, 3)
                        if f"disturbance_{i}_settling_time_s" in m
                    )
                    or "-"
                )
                paper_step, paper_after = PAPER_TABLE_III[trial]
                rows.append(
                    (
                        f"{c.upper()} {who}",
                        LABELS[trial],
                        m["step_settling_time_s"],
                        paper_step,
                        m["mean_settling_time_after_disturbance_s"],
                        paper_after,
                        each,
                        dev,
                        m["steady_state_error_deg"],
                        m["overshoot_deg"],
                    )
                )
    return print_table(
        f"\narm-disturbance: regulation at 60 deg (step at t = 0), {IMPULSE_TORQUE:g} N m x "
        f"{IMPULSE_LENGTH:g} s impulses at the hand at {', '.join(f'{a:g}' for a in DISTURBANCES)} "
        "s, "
        f"{duration:g} s; 5 % (3 deg) settling times about the steady angle (s), beside paper 000 "
        "Table III",
        (
            "",
            "trial",
            "step settling",
            "paper",
            "mean after dist.",
            "paper",
            "after each",
            "peak deviation (deg)",
            "SS error (deg)",
            "overshoot (deg)",
        ),
        rows,
    )


def evaluation_score(summary: dict, row: str) -> dict[str, float]:
    """``fesmj evaluate``'s numbers of controller ``row``: the mean 5 % settling time after the
    impulses and of the step (s), the undisturbed trial's steady-state error (deg)."""
    return {
        "settling_time_after_disturbance_mean_s": mean_of(
            [
                summary[f"{row}/{t}"]["settling_time_after_disturbance_s"]
                for t in TRIALS
                if TRIALS[t]
            ]
        ),
        "step_settling_time_mean_s": mean_of(
            [summary[f"{row}/{t}"]["settling_time_s"] for t in TRIALS]
        ),
        "steady_state_error_deg": float(summary[f"{row}/none"]["steady_state_error_deg"]),
    }


SCENARIO = Scenario(
    "arm-disturbance",
    "regulation at 60 deg with flexing / extending impulse torques at the hand",
    "paper 000 Table III, Fig. 5",
    common.CONTROLLERS,
    "pd-dc",
    plan,
    report,
    participants=common.PARTICIPANTS,
    default_duration=30.0,
    regression=({"controller": "pd-dc", "participants": ("S1",)},),
    evaluation=Protocol(
        "arm-disturbance",
        "arm",
        "regulation at 60 deg, flexing and extending impulses at 10 and 20 s, paper 000 Table III",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        (
            Metric("settling_time_after_disturbance_mean_s", "5 % settling after impulses (s)"),
            Metric("step_settling_time_mean_s", "5 % settling of the step (s)"),
            Metric("steady_state_error_deg", "steady-state error (deg)"),
        ),
        evaluation_score,
        {
            "pd-dc": {
                "settling_time_after_disturbance_mean_s": mean_of(
                    [after for _step, after in PAPER_TABLE_III.values() if after is not None]
                ),
                "step_settling_time_mean_s": mean_of(
                    [step for step, _after in PAPER_TABLE_III.values()]
                ),
            }
        },
        "paper 000 Table III (PD-DC)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=common.EVALUATION_SETUP,
    ),
)
