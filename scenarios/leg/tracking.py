"""leg-tracking: RISE (or PD) on paper 002's two-period trajectory (Table II protocol).

    fesmj run leg-tracking [--controller rise|pd|rise,pd] [--participant NAME ...] [--duration S]
        [--rerun ...]

Default participant: the reference leg ``subject3-rl`` (the leg RISE was tuned on; the leg README
says why this leg); ``--participant`` (repeatable) runs others: with several, the summary row
``rise`` is their mean, beside Table II's mean +/- SD over five subjects' ten legs. Any registered
controller that takes the reference first can run.

**How V becomes stimulation, and RISE's start.** Paper 002 section V: "The voltage controller was
implemented through an amplitude modulation scheme composed of a variable amplitude positive square
wave with a fixed pulse width of 100 us and fixed frequency of 30 Hz"; eq (22) makes V(0) = 0 (its
``-(ks + 1) e2(0)`` term), and the paper states no offset or initial value. Its plant model, eq (6)
``F = eta(t) V(t)``, takes eta "nonzero, positive" for every V, and its error system (13) divides by
Omega = zeta eta cos a (eq 12, "positive"): the model has no recruitment threshold. A stimulator
does: below the threshold (30 mA on ``subject1-rl``) the muscle gives no force, eta = 0, and RISE
from V = 0 spends its first 1.5 s integrating up to it (the audit's 80 % of the squared error).
fesmj therefore reads V as the amplitude above the threshold: the stimulation is nu0 + V(t) with nu0
the leg's recruitment threshold as the lab measures it (``[estimates.identified] v_min``,
:func:`~fesmj.scenarios.leg.common.rise_start`), which is the eq-(6) plant on the stimulator; the
same lab writes RISE this way later, "nu(0) = nu0 ... a user-defined initial voltage" (paper 004
eq 4-25), and maps its paper-001 controllers onto [v_min, v_max] (paper 001 eq 34). nu0 = 0 (the
literal eq 22) is one setting away: ``--set rise.nu0=0`` in a sweep.

**Which interval the RMS covers.** Paper 002 does not say. It defines only the maximum steady-state
error, "the maximum absolute value of error that occurs after 4 s of the trial" (section V-B), and
does not give Table II's trial length. Its Table I ("conducted for 15 s on a dual period trajectory
of 4 and 6 s") reports 4.26-4.35 deg, above every one of Table II's ten legs (2.00-3.47 deg): what
an RMS over the whole trial, start-up included, gives on trials shorter than Table II's. So the RMS
here is over the whole trial from t = 0 (``rms_error_deg``), 30 s (the paper's length is not given),
and the RMS after 4 s is reported beside it (``steady_state_rms_error_deg``).

Measured (``fesmj run leg-tracking``): on the reference leg ``subject3-rl`` (RISE tuned there), 30-s
RMS 3.21 deg (paper 2.75 +/- 0.53), maximum steady-state error 5.06 deg (paper 4.25-7.55), RMS over
the first 15 s 3.97 deg (Table I: 4.26-4.35; Table I > Table II holds); with nu0 = 0 and the same
gains, 30-s RMS 4.59 deg (after 4 s: 2.33 against 2.23). Six legs, one set of gains:
4.17 +/- 1.11 deg (the leg README says why the mean lies above the paper's spread).
"""

from __future__ import annotations

from fesmj.experiment.evaluate_protocols import Metric, Protocol, picked
from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Comparison, Report, controller_columns, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.leg import common

#: Paper 002 Table II: RMS error and maximum steady-state error (deg), five subjects, both legs.

PAPER_TABLE_II = {"rms_error_deg": (2.75, 0.53), "max_steady_state_error_deg": (6.32, 1.18)}
ROWS = (
    ("RMS error (deg)", "rms_error_deg"),
    ("max steady-state error, t > 4 s (deg)", "max_steady_state_error_deg"),
    ("steady-state RMS error, t > 4 s (deg)", "steady_state_rms_error_deg"),
    ("stimulation RMS (mA)", "stimulation_rms_mA"),
    ("stimulation peak (mA)", "stimulation_peak_mA"),
)


def trial_name(controller: str, participant: str) -> str:
    return f"{controller}-{participant}"


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    reference = common.trajectories()["two-period"]
    return [
        TrialSpec(
            **common.trial(
                SCENARIO.name,
                trial_name(c, who),
                c,
                who,
                reference,
                duration,
                options.seed,
                [common.tracking(c), {"type": "stimulator_counts"}],
            )
        )
        for c in SCENARIO.controller_names(options)
        for who in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    """One table, a column per controller and participant beside Table II (RISE's published
    values); summary rows ``<participant>/<controller>`` and ``<controller>`` (their mean)."""
    out = Report()
    duration = SCENARIO.duration(options)
    names, who_all = SCENARIO.controller_names(options), SCENARIO.participant_names(options)
    columns = [(c, who) for c in names for who in who_all]
    for c in names:
        trials = [metrics[trial_name(c, who)] for who in who_all]
        for who, m in zip(who_all, trials, strict=True):
            out.summary[f"{who}/{c}"] = {k: m[k] for _, k in ROWS}
        out.summary[c] = {k: mean_sd([m[k] for m in trials])[0] for _, k in ROWS}
    rows = []
    for label, key in ROWS:
        paper = "{:.2f} +/- {:.2f}".format(*PAPER_TABLE_II[key]) if key in PAPER_TABLE_II else None
        rows.append((label, *(metrics[trial_name(c, who)][key] for c, who in columns), paper))
    out.tables.append(
        print_table(
            f"\nleg-tracking: {' and '.join(c.upper() for c in names)} on the two-period "
            f"trajectory (4 s + 6 s, 10-50 deg), {duration:g} s, beside Table II",
            ("metric", *controller_columns(names, who_all), "paper 002 (RISE, mean+/-sd)"),
            rows,
        )
    )
    for c, who in columns:
        m = metrics[trial_name(c, who)]
        line = (
            f"stimulator ({who}, {c}): {m['quadriceps_pulses']:.0f} pulses, "
            f"{m['quadriceps_comfort_limited']:.0f} "
            f"comfort-limited, {m['quadriceps_device_limited']:.0f} device-limited, "
            f"{m['quadriceps_below_minimum']:.0f} below minimum"
        )
        print(line)
        out.tables.append(line)
    for c in names:
        trials = [metrics[trial_name(c, who)] for who in who_all]
        for key, metric in (
            ("rms_error_deg", "RMS error (deg)"),
            ("max_steady_state_error_deg", "max SS error, t > 4 s (deg)"),
        ):
            out.comparisons.append(
                Comparison(
                    f"{c.upper()}, two-period trajectory, {duration:g} s (paper 002 Table II: "
                    "RISE, mean +/- SD of 5 subjects)",
                    metric,
                    common.mean_rows("", who_all, [m[key] for m in trials], PAPER_TABLE_II[key]),
                )
            )
    return out


SCENARIO = Scenario(
    "leg-tracking",
    "RISE tracking of the two-period (4 s + 6 s) knee trajectory",
    "paper 002 Table II",
    common.CONTROLLERS,
    "rise",
    plan,
    report,
    participants=common.LEGS,
    default_participants=(common.REFERENCE_PARTICIPANT,),
    default_duration=30.0,
    open_to_registered=True,
    duration_needs=((4.0, "that the steady-state metrics skip (paper 002): they are missing"),),
    evaluation=Protocol(
        "leg-tracking",
        "leg",
        "two-period trajectory (4 s + 6 s, 10-50 deg), paper 002 Table II",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        (
            Metric("rms_error_deg", "RMS error (deg)"),
            Metric("max_steady_state_error_deg", "max error, t > 4 s (deg)"),
            Metric("steady_state_rms_error_deg", "RMS error, t > 4 s (deg)"),
            Metric("stimulation_rms_mA", "stimulation RMS (mA)"),
        ),
        picked((*common.TRACKING_METRICS, "stimulation_rms_mA")),
        {"rise": {key: mean for key, (mean, _sd) in PAPER_TABLE_II.items()}},
        "paper 002 Table II (RISE, mean of 5 subjects' 10 legs)",
        quick_duration=8.0,
    ),
)
