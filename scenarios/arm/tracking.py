"""arm-tracking: paper 000 section V-C / Table II: PD-DC against PD-A tracking the 0-60 deg sinusoid
of period 4 s for 8 periods (32 s), participants S1-S4.

    fesmj run arm-tracking [--controller pd-dc|pd-a] [--participant S1 ...] [--duration S]
        [--rerun ...]

Without ``--controller`` both controllers run (Table II compares them). The task is q = 0 -> 60 deg
(90 -> 30 deg of elbow flexion on this rig), q_d = 30 - 30 cos(2 pi t / 4) deg, from rest at q = 0.
Set-up, sensing (1024-ppr encoder, velocity differentiated from it), estimates (Table I) and the
gains per participant (the participant files' ``[gains.pd-a]`` / ``[gains.pd-dc]``, found with the
automated section V-C procedure, :mod:`fesmj.scenarios.arm.tuning`): ``scenarios/arm/common.py``.
Fatigue is on (the participants' Riener fatigue; over 32 s it costs the triceps a few per cent).

Metrics per trial (Table II): ``rms_error_deg`` (RMSE over the trial),
``steady_state_rms_error_deg`` (SSE = RMS error after 8 s: "the steady-state error is defined as the
error that occurs after 8 seconds of the trial"), ``max_steady_state_error_deg`` (max SSE = the
largest |error| after 8 s), deg; their SD over the trial's periods (per-period values: RMSE over
each of the 8 periods, ``rms_error_period_<k>_deg``, SSE and max SSE over each period after 8 s)
stands where the paper has its SD over trials. That SD is over the periods of *one deterministic
trial*, not over trials (a simulated trial is deterministic, repeating it gives the same numbers);
it measures how much the error varies from period to period (the start-up from rest, fatigue), not
trial-to-trial variability. Also the mean normalised input u of each muscle (eq 17, the controller's
estimate; Table IV's "mean u") and the mean delivered pulse width. The comparison gives the
per-participant average, the reductions PD-DC vs PD-A of the averages (as the paper's 17.3 %,
25.6 %, 28.6 %) and a paired t-test over the participants (n = 4 independent units, one
deterministic trial each per controller; the paper's test was over its trials, p < 1e-5). The
periods of one trial are not independent (consecutive periods share the state the previous one
left), so no test uses them as units; the printed tables name their SD column "SD over periods (one
trial)".
"""

from __future__ import annotations

import math

import numpy as np

from fesmj.experiment.evaluate_protocols import Metric, Protocol, picked
from fesmj.experiment.metrics import mean_sd, rms, tracking_metrics
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.arm import common

STEADY_AFTER = 8.0

#: Paper 000 Table II, mean and SD per participant and the average: (RMSE, SSE, max SSE) x (PD-A,
#: PD-DC), deg.
PAPER_TABLE_II = {
    "S1": {
        "pd-a": ((8.28, 1.96), (7.72, 1.68), (23.81, 2.77)),
        "pd-dc": ((6.31, 0.99), (5.6, 0.87), (15.31, 1.01)),
    },
    "S2": {
        "pd-a": ((10.36, 2.09), (8.43, 2.00), (25.94, 2.75)),
        "pd-dc": ((8.92, 1.88), (5.94, 1.28), (14.88, 1.53)),
    },
    "S3": {
        "pd-a": ((9.93, 1.01), (8.78, 1.78), (27.46, 3.22)),
        "pd-dc": ((9.59, 0.81), (6.53, 1.26), (22.83, 3.75)),
    },
    "S4": {
        "pd-a": ((10.70, 2.32), (9.58, 1.86), (26.65, 2.91)),
        "pd-dc": ((7.65, 1.21), (7.61, 1.53), (21.28, 3.82)),
    },
    "average": {
        "pd-a": ((9.81, 1.85), (8.63, 1.83), (26.0, 2.91)),
        "pd-dc": ((8.11, 1.22), (6.42, 1.23), (18.57, 2.53)),
    },
}
METRICS = ("rms_error_deg", "steady_state_rms_error_deg", "max_steady_state_error_deg")
#: Paper 000 section V-C: reductions of RMSE, SSE and max SSE by PD-DC against PD-A (%).
PAPER_REDUCTIONS = dict(zip(METRICS, (17.3, 25.6, 28.6), strict=True))
LABELS = dict(zip(METRICS, ("RMSE", "SSE", "max SSE"), strict=True))


def trial_name(controller: str, who: str) -> str:
    return f"{controller}-{who}"


def sd_key(key: str) -> str:
    """The name of the SD over periods of metric ``key`` (``rms_error_deg`` ->
    ``rms_error_sd_over_periods_deg``)."""
    return f"{key[:-4]}_sd_over_periods_deg"


def per_period(
    record, error: str, period: float = common.PERIOD, steady_after: float = STEADY_AFTER
):
    """RMSE of each whole period; SSE and max |error| of each whole period after ``steady_after``
    (deg)."""
    t, e = record.time, np.asarray(record[error], dtype=float)
    length = float(t[-1] + (t[1] - t[0])) if len(t) > 1 else 0.0  # the trial's duration
    n_periods = int(math.floor(length / period + 1e-6))
    per_rmse, per_sse, per_max = [], [], []
    for k in range(n_periods):
        w = (t >= k * period - 1e-9) & (t < (k + 1) * period - 1e-9)
        per_rmse.append(math.degrees(rms(e[w])))
        if k * period >= steady_after - 1e-9:
            per_sse.append(math.degrees(rms(e[w])))
            per_max.append(math.degrees(float(np.max(np.abs(e[w])))))
    return per_rmse, per_sse, per_max


def arm_tracking_metrics(
    record, sim, controller: str, period: float = common.PERIOD, steady_after: float = STEADY_AFTER
) -> dict[str, float]:
    """Table II's metrics (deg) of ``controller``'s error, their SD over the periods of the trial,
    each period's RMSE, the mean normalised inputs and pulse widths, the fitness at the end."""
    error = f"controller/{controller}/error"
    errors = tracking_metrics(record, error, steady_after=steady_after)
    per_rmse, per_sse, per_max = per_period(record, error, period, steady_after)
    m = {key: errors[key] for key in METRICS}
    for key, values in zip(METRICS, (per_rmse, per_sse, per_max), strict=True):
        m[sd_key(key)] = mean_sd(values)[1] if values else math.nan
    m.update({f"rms_error_period_{k}_deg": v for k, v in enumerate(per_rmse, 1)})
    for muscle in common.CHANNELS:
        m[f"mean_u_{muscle}"] = float(np.mean(record[f"controller/{controller}/u_{muscle}"]))
        m[f"mean_pulse_width_{muscle}_us"] = float(np.mean(record[f"stim/{muscle}/delivered"]))
    m["fatigue_end_triceps"] = float(record["muscle/triceps/fatigue"][-1])
    m["fatigue_end_biceps"] = float(record["muscle/biceps/fatigue"][-1])
    return m


def spec(c: str, who: str, duration: float, seed: int = 0) -> TrialSpec:
    return TrialSpec(
        **common.trial(
            SCENARIO.name,
            trial_name(c, who),
            who,
            [common.controller(c, who, common.reference())],
            duration,
            seed,
            [
                {
                    "type": "arm_tracking",
                    "controller": c,
                    "period": common.PERIOD,
                    "steady_after": STEADY_AFTER,
                }
            ],
        )
    )


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    return [
        spec(c, who, duration, options.seed)
        for c in SCENARIO.controller_names(options)
        for who in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    names, who_all = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    out = Report(
        tables=[
            gains_table(names, who_all),
            table_ii(metrics, names, who_all, SCENARIO.duration(options)),
        ]
    )
    if set(names) == set(common.CONTROLLERS):
        out.tables.append(comparison(metrics, who_all))
    keys = (*METRICS, "mean_u_biceps", "mean_u_triceps")
    for c in names:
        for who in who_all:
            out.summary[f"{who}/{c}"] = {k: metrics[trial_name(c, who)][k] for k in keys}
        out.summary[c] = {
            k: mean_sd([metrics[trial_name(c, who)][k] for who in who_all])[0] for k in keys
        }
    for i, key in enumerate(METRICS):
        rows = []
        for c in names:
            values = [metrics[trial_name(c, who)][key] for who in who_all]
            rows += [
                (f"{c.upper()} {who}", v, *PAPER_TABLE_II[who][c][i])
                for who, v in zip(who_all, values, strict=True)
            ]
            rows.append((f"{c.upper()} mean", mean_sd(values)[0], *PAPER_TABLE_II["average"][c][i]))
        out.comparisons.append(
            Comparison(
                f"{LABELS[key]}, {SCENARIO.duration(options):g} s (paper 000 Table II: "
                "mean +/- SD over trials)",
                f"{LABELS[key]} (deg)",
                rows,
            )
        )
    if set(names) == set(common.CONTROLLERS):
        mean = {
            c: {k: np.mean([metrics[trial_name(c, w)][k] for w in who_all]) for k in METRICS}
            for c in names
        }
        out.comparisons.append(
            Comparison(
                "PD-DC vs PD-A: reduction of the participant average (paper 000 section V-C)",
                "reduction (%)",
                [
                    (
                        LABELS[k],
                        100.0 * (mean["pd-a"][k] - mean["pd-dc"][k]) / mean["pd-a"][k],
                        PAPER_REDUCTIONS[k],
                        None,
                    )
                    for k in METRICS
                ],
            )
        )
    return out


def _mean_sd(values) -> str:
    mean, sd = mean_sd(values)
    if math.isfinite(sd):
        return f"{mean:.2f} +/- {sd:.2f}"
    return f"{mean:.2f}" if math.isfinite(mean) else "-"


def _paper(who: str, c: str, i: int) -> str:
    mean, sd = PAPER_TABLE_II[who][c][i]
    return f"{mean:.2f} +/- {sd:.2f}"


def table_ii(metrics: dict, names, who_all, duration: float) -> str:
    header = ["participant", ""]
    for key in METRICS:
        header += [f"{LABELS[key]} {c.upper()}" for c in names]
        header += [f"SD over periods (one trial) {c.upper()}" for c in names]
    rows = []
    for who in who_all:
        rows.append(
            [who, "simulated"]
            + [
                cell
                for key in METRICS
                for cells in (
                    [_value(metrics[trial_name(c, who)], key) for c in names],
                    [_value(metrics[trial_name(c, who)], sd_key(key)) for c in names],
                )
                for cell in cells
            ]
        )
        rows.append(
            ["", "paper 000 (mean +/- SD over trials)"]
            + [
                cell
                for i, _ in enumerate(METRICS)
                for cells in ([_paper(who, c, i) for c in names], ["" for c in names])
                for cell in cells
            ]
        )
    rows.append(
        ["average", "simulated (mean +/- SD over participants)"]
        + [
            cell
            for key in METRICS
            for cells in (
                [_mean_sd([metrics[trial_name(c, who)][key] for who in who_all]) for c in names],
                ["" for c in names],
            )
            for cell in cells
        ]
    )
    rows.append(
        ["", "paper 000"]
        + [
            cell
            for i, _ in enumerate(METRICS)
            for cells in ([_paper("average", c, i) for c in names], ["" for c in names])
            for cell in cells
        ]
    )
    return print_table(
        f"\narm-tracking: 0-60 deg sinusoid, period 4 s, {duration:g} s; SSE and max SSE after "
        f"{STEADY_AFTER:g} s (deg). Simulated: one deterministic trial per participant and "
        "controller "
        "(its SD over the trial's periods in its own column: not a spread over trials); average: "
        "mean +/- SD over participants. Paper 000 Table II: mean +/- SD over trials",
        header,
        rows,
    )


def _value(m: dict, key: str) -> str:
    v = m.get(key, math.nan)
    return f"{v:.2f}" if v is not None and math.isfinite(v) else "-"


def gains_table(names, who_all) -> str:
    rows = []
    for who in who_all:
        p = common.participant(who)
        row = [who]
        if "pd-a" in names:
            row += [p.gains_for("pd-a")[k] for k in ("K", "alpha")]
        if "pd-dc" in names:
            row += [p.gains_for("pd-dc")[k] for k in ("K", "alpha", "beta", "kappa")]
        rows.append([row[0]] + [f"{v:.3g}" for v in row[1:]])
    header = (
        ["participant"]
        + (["PD-A K", "PD-A alpha"] if "pd-a" in names else [])
        + (["PD-DC K", "PD-DC alpha", "PD-DC beta", "PD-DC kappa"] if "pd-dc" in names else [])
    )
    return print_table(
        "\ngains (K us per rad/s, alpha 1/s, beta rad/s per us s, kappa s/rad): the participant "
        "files' "
        "[gains.pd-a] / [gains.pd-dc], from the automated section V-C tuning "
        "(fesmj.scenarios.arm.tuning.tune_antagonist; "
        "python -m fesmj.scenarios.arm.calibrate tune)",
        header,
        rows,
    )


def comparison(metrics: dict, who_all) -> str:
    """Reductions of the averages (%), per-participant reductions and a paired t-test on period
    RMSEs."""
    from scipy.stats import ttest_rel

    rows = []
    for key in METRICS:
        a = np.array([metrics[trial_name("pd-a", w)][key] for w in who_all])
        d = np.array([metrics[trial_name("pd-dc", w)][key] for w in who_all])
        reduction = 100.0 * (a.mean() - d.mean()) / a.mean()
        per = " ".join(
            f"{w} {100.0 * (x - y) / x:.1f}" for w, x, y in zip(who_all, a, d, strict=True)
        )
        rows.append((LABELS[key], f"{reduction:.1f}", f"{PAPER_REDUCTIONS[key]:.1f}", per))
    text = print_table(
        "\nPD-DC vs PD-A: reduction of the participant average (%), and per participant (%)",
        ("metric", "simulated", "paper 000", "per participant (simulated)"),
        rows,
    )
    a = np.array([metrics[trial_name("pd-a", w)]["rms_error_deg"] for w in who_all])
    d = np.array([metrics[trial_name("pd-dc", w)]["rms_error_deg"] for w in who_all])
    if len(a) > 1:
        test = ttest_rel(d, a)
        line = (
            f"paired t-test, PD-DC vs PD-A trial RMSE over {len(a)} participants (the independent "
            "units; one "
            "deterministic trial per participant and controller): mean difference "
            f"{float(np.mean(d - a)):+.2f} "
            f"deg, t = {float(test.statistic):.2f}, p = {float(test.pvalue):.2g}, df = "
            f"{len(a) - 1} "
            f"(paper 000: p < 1e-5 over its trials)"
        )
    else:
        line = "paired t-test: needs at least two participants (the independent units)"
    print(line)
    text += "\n" + line
    return text


SCENARIO = Scenario(
    "arm-tracking",
    "PD-DC vs PD-A on the 0-60 deg / 4 s elbow sinusoid, 32 s, S1-S4",
    "paper 000 Table II",
    common.CONTROLLERS,
    "pd-dc",
    plan,
    report,
    participants=common.PARTICIPANTS,
    compare=True,
    default_duration=32.0,
    regression=(
        {"controller": "pd-dc", "participants": ("S1", "S2")},
        {"controller": "pd-a", "participants": ("S1", "S2")},
    ),
    evaluation=Protocol(
        "arm-tracking",
        "arm",
        "0-60 deg, 4 s period, 8 periods, paper 000 Table II",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        tuple(Metric(key, f"{LABELS[key]} (deg)") for key in METRICS),
        picked(("rms_error_deg", "max_steady_state_error_deg", "steady_state_rms_error_deg")),
        {
            c: {
                key: mean
                for key, (mean, _sd) in zip(METRICS, PAPER_TABLE_II["average"][c], strict=True)
            }
            for c in common.CONTROLLERS
        },
        "paper 000 Table II (average of S1-S4)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=common.EVALUATION_SETUP,
        quick_duration=16.0,
    ),
)
