"""arm-fatigue: paper 000 section V-D / Table IV / Fig. 6: the tracking task (0-60 deg, period 4 s)
for 2 minutes with PD-DC on a fatiguing participant; RMSE and mean normalised input per muscle
before fatigue sets in (the paper splits at 70 s), after it, and over the whole trial.

    fesmj run arm-fatigue [--controller pd-dc|pd-a] [--participant S1 ...] [--duration S]
        [--rerun ...]

Default participant S1 (the paper does not say whose trial Fig. 6 is). Set-up and gains as
``arm-tracking`` (``scenarios/arm/common.py``). Mean u_e / u_f: the controller's normalised inputs
of the extensor (triceps) and flexor (biceps), eq (17) (the pulse width above threshold over the
threshold-to-saturation span, as the paper's "normalized FES input" of Fig. 6), averaged over the
window; the muscles' true fitness phi at 70 s and at the end is reported beside them.

Fatigue: the participants' pulse-driven fatigue per recruitment group
(``fesmj.parts.muscle.pulse_fatigue``, 10 groups per muscle: a group fatigues only with the pulses
that fire it, so a controller that raises the pulse width recruits fresh units, and tracking holds
until that reserve is spent), with paper 004's able-bodied cohort values (N_f 2000 pulses, T_r 97 s,
phi_min 0.1). Earlier the participants had Riener's fatigue driven by the whole muscle's activation:
at this task's low activations it is dominated by recovery and gave no collapse (5.68 / 5.91 deg
before / after 70 s).

What the participants show (PD-DC, 2 min; ``fesmj run arm-fatigue``): S1 2.91 / 3.43 deg
before / after 70 s (x 1.18; S2, S3 x 1.14, 1.12; S4 x 0.92, its PD-DC ringing before 70 s), mean
inputs before 70 s u_e 0.13, u_f 0.15 (S2-S4 0.11-0.18 / 0.12-0.24; Table IV: 0.12 / 0.14), both
muscles' fitness 0.64-0.88 at 70 s and at the end: fatigue
shows, but no collapse. Calibrating the
fatigue to this table (``scenarios/arm/calibrate.py fatigue``, phi_min 0) gave N_f about 124 (a unit
fired continuously at 35 Hz loses 1/e of its force in 3.5 s) and still only a ratio of 1.5 with the
gains the tuning finds (2.2-2.4 with stiffer gains found earlier); that fatigue also lengthened the
measured EMD step by step in ``arm-emd-identification`` (which Table I does not show) and broke
Table III's 30-s holds, so it was not adopted (``models/arm_orthosis/README.md``: "Fatigue
(Table IV) -- calibrated, and rejected"). In this model Table IV's collapse is not reproducible
together with Tables I and III.
"""

from __future__ import annotations

import math

import numpy as np

from fesmj.experiment.evaluate_protocols import Metric, Protocol, picked
from fesmj.experiment.metrics import mean_sd, rms
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.arm import common

SPLIT = 70.0  #: s: "the controller can track the desired trajectory well for the first 70 seconds"
WINDOWS = ("before", "after", "entire")
#: Paper 000 Table IV: before fatigue (t < 70 s), during fatigue, entire duration.
PAPER_TABLE_IV = {
    "rmse": (6.68, 27.4, 15.34),
    "mean_u_triceps": (0.12, 0.21, 0.16),
    "mean_u_biceps": (0.14, 0.33, 0.22),
}
LABELS = {
    "rmse": "RMSE [deg]",
    "mean_u_triceps": "mean u_e (triceps)",
    "mean_u_biceps": "mean u_f (biceps)",
    "fitness_triceps": "phi triceps (true, at the window's end)",
    "fitness_biceps": "phi biceps (true, at the window's end)",
    "max_angle_deg": "max angle reached, last period of the window [deg]",
}


def rmse_key(window: str, split: float = SPLIT) -> str:
    """The RMS error of a window: ``rmse_before_70s_deg``, ``rmse_after_70s_deg``, ``rms_error_deg``
    (entire)."""
    return "rms_error_deg" if window == "entire" else f"rmse_{window}_{split:g}s_deg"


def key(what: str, window: str, split: float = SPLIT) -> str:
    """Metric name of ``what`` (a :data:`LABELS` key) over ``window``: ``mean_u_triceps_before``
    etc."""
    return rmse_key(window, split) if what == "rmse" else f"{what}_{window}"


def fatigue_metrics(
    record, sim, controller: str, split: float = SPLIT, period: float = common.PERIOD
) -> dict[str, float]:
    """Per window (t < ``split``, t >= ``split``, entire): RMS error (deg), mean normalised input u
    and mean recruitment per muscle, the true fitness at the window's end, the largest angle reached
    in the window's last period (deg); the increase (%) of the mean inputs after the split, and of
    the whole-trial RMSE over the first window's."""
    t = record.time
    e = np.asarray(record[f"controller/{controller}/error"], dtype=float)
    q = np.asarray(record["sensor/elbow_angle"], dtype=float)
    dt = float(t[1] - t[0])
    windows = {
        "before": t < split - 1e-9,
        "after": t >= split - 1e-9,
        "entire": np.ones_like(t, bool),
    }
    m: dict[str, float] = {}
    for name, w in windows.items():
        if not w.any():
            m.update({key(k, name, split): math.nan for k in LABELS})
            continue
        last = int(np.nonzero(w)[0][-1])
        m[rmse_key(name, split)] = math.degrees(rms(e[w]))
        for muscle in common.CHANNELS:
            m[f"mean_u_{muscle}_{name}"] = float(
                np.mean(record[f"controller/{controller}/u_{muscle}"][w])
            )
            m[f"mean_recruitment_{muscle}_{name}"] = float(
                np.mean(record[f"muscle/{muscle}/recruitment"][w])
            )
            m[f"fitness_{muscle}_{name}"] = float(record[f"muscle/{muscle}/fatigue"][last])
        last_period = w & (t >= float(t[last]) + dt - period - 1e-9)
        m[f"max_angle_deg_{name}"] = math.degrees(float(np.max(q[last_period])))
    for muscle in common.CHANNELS:
        b, a = m[f"mean_u_{muscle}_before"], m[f"mean_u_{muscle}_after"]
        m[f"mean_u_{muscle}_increase_pct"] = (
            100.0 * (a - b) / b if b > 0 and math.isfinite(a) else math.nan
        )
    b, a = m[rmse_key("before", split)], m[rmse_key("entire", split)]
    m["rmse_entire_vs_before_increase_pct"] = (
        100.0 * (a - b) / b if b > 0 and math.isfinite(a) else math.nan
    )
    m["duration_s"] = float(t[-1]) + dt
    return m


def spec(c: str, who: str, duration: float, seed: int = 0) -> TrialSpec:
    return TrialSpec(
        **common.trial(
            SCENARIO.name,
            f"{c}-{who}",
            who,
            [common.controller(c, who, common.reference())],
            duration,
            seed,
            [{"type": "arm_fatigue", "controller": c, "split": SPLIT}],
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
    """Table IV per participant (a row per controller beside the paper's), summary rows
    ``<participant>/<controller>`` and ``<controller>`` (the participants' mean), a chart per
    controller and quantity."""
    names, duration = SCENARIO.controller_names(options), SCENARIO.duration(options)
    who_all = SCENARIO.participant_names(options)
    out = Report()
    keys = [key(k, w) for k in ("rmse", "mean_u_triceps", "mean_u_biceps") for w in WINDOWS]
    for c in names:
        rows = [{k: metrics[f"{c}-{who}"][k] for k in keys} for who in who_all]
        for who, row in zip(who_all, rows, strict=True):
            out.summary[f"{who}/{c}"] = row
        # the participants' mean (one deterministic trial each; paper 000 Table IV is one trial of
        # one participant)
        out.summary[c] = {k: mean_sd([r[k] for r in rows])[0] for k in keys}
    for who in who_all:
        out.tables.append(table_iv([(c, metrics[f"{c}-{who}"]) for c in names], who, duration))
    short = {"before": f"t < {SPLIT:g} s", "after": f"t > {SPLIT:g} s", "entire": "entire"}
    for c in names:
        for what, label in (
            ("rmse", "RMSE (deg)"),
            ("mean_u_triceps", "mean u_e (triceps)"),
            ("mean_u_biceps", "mean u_f (biceps)"),
        ):
            rows = [
                row
                for w, paper in zip(WINDOWS, PAPER_TABLE_IV[what], strict=True)
                for row in common.mean_rows(
                    short[w],
                    who_all,
                    [metrics[f"{c}-{who}"][key(what, w)] for who in who_all],
                    (paper, None),
                )
            ]
            out.comparisons.append(
                Comparison(
                    f"{c.upper()}, {', '.join(who_all)}, {duration:g} s "
                    "(paper 000 Table IV: one trial)",
                    label,
                    rows,
                )
            )
    return out


def table_iv(runs: list[tuple[str, dict]], who: str, duration: float) -> str:
    """Table IV of one participant: per quantity a row per controller (``runs``: controller and
    its trial's metrics), then the paper's; then each controller's ratios line."""
    rows = []
    for what in LABELS:
        for i, (c, m) in enumerate(runs):
            label = "simulated" if len(runs) == 1 else f"sim {c.upper()}"
            rows.append(
                (LABELS[what] if i == 0 else "", label, *(m[key(what, w)] for w in WINDOWS))
            )
        if what in PAPER_TABLE_IV:
            rows.append(("", "paper 000", *PAPER_TABLE_IV[what]))
    text = print_table(
        f"\narm-fatigue: {' and '.join(c.upper() for c, _ in runs)}, {who}, 0-60 deg sinusoid of "
        f"period 4 s for {duration:g} s; windows t < {SPLIT:g} s (before fatigue), "
        f"t >= {SPLIT:g} s (during fatigue), entire (one deterministic trial)",
        ("", "", "before fatigue", "during fatigue", "entire duration"),
        rows,
    )
    lines = []
    for c, m in runs:
        before = m[rmse_key("before")]
        ratio = m[rmse_key("after")] / before if before > 0 else math.nan
        lines.append(
            f"{c.upper() + ': ' if len(runs) > 1 else ''}RMSE after / before {SPLIT:g} s: "
            f"{ratio:.2f} (paper 000: {27.4 / 6.68:.2f}); mean input increase after "
            f"{SPLIT:g} s: triceps {m['mean_u_triceps_increase_pct']:+.0f} %, biceps "
            f"{m['mean_u_biceps_increase_pct']:+.0f} % "
            f"(paper 000: +75 %, +158 %); whole-trial RMSE vs the first {SPLIT:g} s: "
            f"{m['rmse_entire_vs_before_increase_pct']:+.0f} % (paper 000: +130 %)"
        )
    print("\n".join(lines))
    return text + "\n" + "\n".join(lines)


SCENARIO = Scenario(
    "arm-fatigue",
    "2-minute elbow tracking with fatigue, before / after 70 s",
    "paper 000 Table IV, Fig. 6",
    common.CONTROLLERS,
    "pd-dc",
    plan,
    report,
    participants=common.PARTICIPANTS,
    default_participants=("S1",),
    default_duration=120.0,
    regression=({"controller": "pd-dc", "participants": ("S1",)},),
    duration_needs=(
        (70.0, "that Table IV's window during fatigue starts at: its metrics are missing"),
    ),
    evaluation=Protocol(
        "arm-fatigue",
        "arm",
        "the tracking task for 2 minutes, before and after 70 s, paper 000 Table IV",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        (
            Metric(rmse_key("entire"), "RMSE, whole trial (deg)"),
            Metric(rmse_key("before"), f"RMSE, t < {SPLIT:g} s (deg)"),
            Metric(rmse_key("after"), f"RMSE, t > {SPLIT:g} s (deg)"),
        ),
        picked(tuple(rmse_key(w) for w in ("entire", "before", "after"))),
        {
            "pd-dc": {
                rmse_key(w): dict(zip(WINDOWS, PAPER_TABLE_IV["rmse"], strict=True))[w]
                for w in ("entire", "before", "after")
            }
        },
        "paper 000 Table IV (PD-DC, one participant)",
        run_as="pd-dc",
        slots=("pd-dc",),
        setup_keys=common.EVALUATION_SETUP,
        quick_duration=80.0,
    ),
)
