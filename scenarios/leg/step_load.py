"""leg-step-load: 15 deg set-point steps with +4.5 kg added to the weight bar once the limb has
settled (paper 002 Fig. 7): 35 deg, step down to 20 deg at 12 s, load 4.5 -> 9 kg once the knee
has stayed within +/- 1.5 deg for 2 s, step back up to 35 deg at 32 s. (The paper does not give
the angles; at 40 deg with 9 kg this fatigued virtual leg saturates.)

The extra plate sits where the first does, 0.35 m along the lever (the paper says only "attached to
the weight bar"): at 20 deg it adds 4.5 x 9.81 x 0.35 x sin 20 deg = 5.3 N m, a step of load the
integral of RISE must take up. On the reference leg ``subject3-rl`` (its ``[gains.rise]``) the load
is added at 28.3 s (paper: "between 23 and 24 s"; its step-down time is not given), every set point
is held within 1 deg (mean |error| 0.51-0.94 deg) and the maximum |error| after the load is 4.0 deg
(paper: 3 deg). The hold at 20 deg is close to a RISE limit cycle through the EMD: gains tuned
without the 1-deg condition, or the knee viscosity moved within its literature range, make it ring
about +/- 1 deg there (then the limb may never "settle" by the criterion below, a 1.5-deg band for
2 s centred where the window began, and no load is added).

    fesmj run leg-step-load [--controller rise|pd] [--participant NAME ...] [--duration S]
        [--rerun ...]
"""

from __future__ import annotations

import math

import numpy as np

from fesmj.experiment.evaluate_protocols import Metric, Protocol, mean_of
from fesmj.experiment.metrics import mean_sd, settling_time
from fesmj.experiment.report import Comparison, Report, controller_columns, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.leg import common

HIGH, LOW = math.radians(35.0), math.radians(20.0)
STEP_DOWN, STEP_UP = 12.0, 32.0
LOAD, ADDED = 4.5, 4.5
#: Paper 002 Fig. 7 (text): steady-state error within +/- 1 deg, maximum error 3 deg when the load
#: was added.
PAPER = {"steady_state_error_deg": 1.0, "max_error_after_load_deg": 3.0}
ROWS = (
    ("load added at (s)", "load_added_at_s", "between 23 and 24"),
    ("steady-state |error| at 35 deg (deg)", "steady_state_error_high_deg", "within 1"),
    ("steady-state |error| at 20 deg, 4.5 kg bar (deg)", "steady_state_error_low_deg", "within 1"),
    (
        "steady-state |error| at 20 deg, 9 kg bar (+4.5) (deg)",
        "steady_state_error_after_load_deg",
        "within 1",
    ),
    (
        "steady-state |error| at 35 deg, 9 kg bar (+4.5) (deg)",
        "steady_state_error_final_deg",
        "within 1",
    ),
    ("max |error| after the load change (deg)", "max_error_after_load_deg", "3"),
    ("1-deg settling time after step down (s)", "settling_time_step_down_s", None),
    ("1-deg settling time after step up (s)", "settling_time_step_up_s", None),
)


def load_event() -> dict:
    """+4.5 kg on the weight bar (and the second plate shown) once the knee has settled after the
    step down."""
    return {
        "name": "+4.5 kg on the weight bar",
        "at": STEP_DOWN + 0.5,
        "until": STEP_UP,
        "when": {
            "type": "settled",
            "signal": "sensor/knee_angle",
            "tolerance": math.radians(1.5),
            "duration": 2.0,
            "reference": None,
        },
        "actions": [
            {"type": "set_body_mass", "body": "weight_plates", "mass": LOAD + ADDED},
            {"type": "set_geom_rgba", "geom": "plate_2", "rgba": [0.1, 0.1, 0.1, 1.0]},
        ],
    }


def step_load_metrics(record, sim, error: str) -> dict[str, float]:
    """Steady-state |error| (mean over the 2 s before each step or load change), the maximum |error|
    between the load change and the step up, and 1-deg settling times (deg, s)."""
    t, e = record.time, record[error]
    load_time = record.events[0][1] if record.events else math.nan
    loaded = math.isfinite(load_time)

    def sse(a, b):
        w = (t >= max(a, b - 2.0)) & (t < b)
        return math.degrees(float(np.mean(np.abs(e[w])))) if w.any() else math.nan

    after_load = (t >= load_time) & (t < STEP_UP) if loaded else np.zeros_like(t, bool)
    before_load = min(load_time, STEP_UP) if loaded else STEP_UP
    return {
        "load_added_at_s": load_time,
        "steady_state_error_high_deg": sse(0.0, STEP_DOWN),
        "steady_state_error_low_deg": sse(STEP_DOWN, before_load),
        "steady_state_error_after_load_deg": sse(load_time, STEP_UP) if loaded else math.nan,
        "steady_state_error_final_deg": sse(STEP_UP, float(t[-1])),
        "max_error_after_load_deg": math.degrees(float(np.max(np.abs(e[after_load]))))
        if after_load.any()
        else math.nan,
        "settling_time_step_down_s": settling_time(t, e, STEP_DOWN, math.radians(1.0), before_load),
        "settling_time_step_up_s": settling_time(t, e, STEP_UP, math.radians(1.0)),
    }


def trial_name(controller: str, participant: str) -> str:
    return f"{controller}-{participant}"


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    reference = {"type": "steps", "times": [0.0, STEP_DOWN, STEP_UP], "values": [HIGH, LOW, HIGH]}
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
                [{"type": "leg_step_load", "error": f"controller/{c}/error"}],
                events=[load_event()],
            )
        )
        for c in SCENARIO.controller_names(options)
        for who in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    out = Report()
    duration = SCENARIO.duration(options)
    who_all = SCENARIO.participant_names(options)
    names = SCENARIO.controller_names(options)
    for c in names:
        trials = [metrics[trial_name(c, who)] for who in who_all]
        for who, m in zip(who_all, trials, strict=True):
            out.summary[f"{who}/{c}"] = {k: m[k] for _, k, _ in ROWS}
        out.summary[c] = {k: mean_sd([m[k] for m in trials])[0] for _, k, _ in ROWS}
    columns = [(c, who) for c in names for who in who_all]
    rows = [
        (label, *(metrics[trial_name(c, who)][key] for c, who in columns), paper)
        for label, key, paper in ROWS
    ]
    out.tables.append(
        print_table(
            f"\nleg-step-load: {' and '.join(c.upper() for c in names)}, steps 35 -> 20 -> 35 deg, "
            f"+4.5 kg once settled, {duration:g} s",
            ("metric", *controller_columns(names, who_all), "paper 002 Fig. 7: RISE"),
            rows,
        )
    )
    for c in names:
        trials = [metrics[trial_name(c, who)] for who in who_all]
        who = common.leg_label(who_all[0]) if len(who_all) == 1 else f"{len(who_all)} legs"
        windows = (
            ("35° 4.5 kg", "steady_state_error_high_deg"),
            ("20° 4.5 kg", "steady_state_error_low_deg"),
            ("20° 9 kg (+4.5)", "steady_state_error_after_load_deg"),
            ("35° 9 kg (+4.5)", "steady_state_error_final_deg"),
            ("max after load", "max_error_after_load_deg"),
        )
        out.comparisons.append(
            Comparison(
                f"{c.upper()}, {who}: steady state before each change, max after the load (paper, "
                "RISE: within 1, "
                "max 3 deg)",
                "|error| (deg)",
                [
                    row
                    for label, key in windows
                    for row in common.mean_rows(
                        label,
                        who_all,
                        [m[key] for m in trials],
                        (
                            PAPER[
                                "max_error_after_load_deg"
                                if key.startswith("max")
                                else "steady_state_error_deg"
                            ],
                            None,
                        ),
                    )
                ],
            )
        )
    return out


def evaluation_score(summary: dict, row: str) -> dict[str, float]:
    """``fesmj evaluate``'s numbers of controller ``row``: the steady-state errors (mean of the
    three set points, after the load; deg), the maximum error after the load (deg), the settling
    times (s)."""
    m = summary[row]
    return {
        "steady_state_error_set_points_deg": mean_of(
            [m[f"steady_state_error_{w}_deg"] for w in ("high", "low", "final")]
        ),
        "steady_state_error_after_load_deg": float(m["steady_state_error_after_load_deg"]),
        "max_error_after_load_deg": float(m["max_error_after_load_deg"]),
        "settling_time_step_down_s": float(m["settling_time_step_down_s"]),
        "settling_time_step_up_s": float(m["settling_time_step_up_s"]),
    }


SCENARIO = Scenario(
    "leg-step-load",
    "15 deg steps with +4.5 kg added once the limb settles",
    "paper 002 Fig. 7",
    common.CONTROLLERS,
    "rise",
    plan,
    report,
    participants=common.LEGS,
    default_participants=(common.REFERENCE_PARTICIPANT,),
    default_duration=45.0,
    open_to_registered=True,
    evaluation=Protocol(
        "leg-step-load",
        "leg",
        "15 deg steps (35 -> 20 -> 35 deg), +4.5 kg once settled, paper 002 Fig. 7",
        common.CONTROLLERS,
        common.EVALUATION_LABELS,
        (
            Metric("steady_state_error_set_points_deg", "steady-state abs. error, 35-20-35 (deg)"),
            Metric("steady_state_error_after_load_deg", "steady-state abs. error, +4.5 kg (deg)"),
            Metric("max_error_after_load_deg", "max abs. error after the load (deg)"),
            Metric("settling_time_step_down_s", "1-deg settling, step down (s)"),
            Metric("settling_time_step_up_s", "1-deg settling, step up (s)"),
        ),
        evaluation_score,
        {"rise": {"max_error_after_load_deg": PAPER["max_error_after_load_deg"]}},
        "paper 002 Fig. 7 (RISE: max 3 deg after the load, steady state within 1 deg)",
        note="The load is added once the knee has settled (within 1.5 deg for 2 s): a controller "
        "that never settles has no after-load values; a mean over legs is missing when one leg's "
        "value is.",
    ),
)
