"""tricycle-volition: paper 003 (Cousin, Rouse, Dixon 2021) Protocol C: P4 rides Protocol A while
pedalling volitionally, seeing the desired cadence and his right side's cadence (Sec. V-B), 180 s.

    fesmj run tricycle-volition [--rerun ...]

The rider's volition is the human-operator model of :class:`fesmj.controllers.rider.Rider` (a
lagged proportional-integral push towards the displayed cadence, made with hip and knee torques
along the leg's transfer ratios; its gains are P4's ``[gains.rider]``), on top of his tremor; the
cadence and admittance controllers are Protocol A's. When his torque exceeds tau_d the admitted
trajectory speeds up and the cycle resists (u_e less assisting), and his stimulation is withdrawn
(the cadence error turns negative). Table I's row C is P4's ``[paper.table_I.C]``; the printed
table also shows the paper's row A (the simulated A is
``fesmj run tricycle-cadence --participant P4``).

Summary row: ``P4/C`` (Table I's metrics, the rider's mean volitional torque).
"""

from __future__ import annotations

import numpy as np

from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.scenarios.tricycle import cadence, common

WHO = "P4"


def volition_metrics(record, sim, start: float = common.T_ON) -> dict[str, float]:
    """The rider's mean volitional crank torque (N m) and its SD over t >= ``start``."""
    w = record.time >= start - 1e-9
    effort = record["controller/rider/effort"][w]
    return {"volition_mean_Nm": float(np.mean(effort)), "volition_sd_Nm": float(np.std(effort))}


def trial_name(protocol: str) -> str:
    return f"{WHO}-{protocol}"


def plan(options: RunOptions) -> list[TrialSpec]:
    duration = SCENARIO.duration(options)
    c = common.trial(SCENARIO.name, trial_name("C"), WHO, "C", duration, options.seed)
    c["metrics"] = [*c["metrics"], {"type": "tricycle_volition", "start": common.T_ON}]
    return [TrialSpec(**c)]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    header = ["participant", "protocol", ""] + [c[0] for c in cadence.COLUMNS]
    rows = cadence.table_rows(
        metrics, (WHO,), ("C",), name=lambda who, protocol: trial_name(protocol)
    )
    paper_a = common.paper_row(WHO, "A")
    rows.append(
        ["", "A", "paper 003"]
        + [cadence.cell(paper_a[k], paper_a[cadence._sd(k)]) for _, k, _, _ in cadence.COLUMNS]
    )
    c = metrics[trial_name("C")]
    out = Report(
        tables=[
            print_table(
                "\ntricycle-volition: paper 003 Table I, P4, Protocol C (volition), mean +/- SD "
                "over 20-"
                f"{SCENARIO.duration(options):g} s; simulated volitional crank torque "
                f"{c['volition_mean_Nm']:.2f} +/- "
                f"{c['volition_sd_Nm']:.2f} N m, stimulation "
                f"{c['stimulation_mean_us_first_40s_left']:.1f} -> "
                f"{c['stimulation_mean_us_last_40s_left']:.1f} us (left, first and last 40 s)",
                header,
                rows,
            )
        ]
    )
    out.summary = {f"{WHO}/C": dict(c)}
    paper_c = common.paper_row(WHO, "C")
    out.comparisons = [
        Comparison(
            "P4, Protocol C: motor current (A)",
            "motor_current_mean_A",
            [
                (
                    "left",
                    c["motor_current_mean_A_left"],
                    paper_c["motor_current_A_left"],
                    paper_c["motor_current_sd_A_left"],
                ),
                (
                    "right",
                    c["motor_current_mean_A_right"],
                    paper_c["motor_current_A_right"],
                    paper_c["motor_current_sd_A_right"],
                ),
            ],
        )
    ]
    return out


SCENARIO = Scenario(
    "tricycle-volition",
    "split-crank FES tricycle: Protocol C (volition) on P4, 180 s",
    "paper 003 Table I (row C)",
    ("adaptive-admittance",),
    "adaptive-admittance",
    plan,
    report,
    default_duration=common.DURATION,
    regression=({"controller": "adaptive-admittance"},),
)
