"""async-ripple: paper 004 Ch. 3 (Downey 2015), force ripple of asynchronous (A8 ... A16) and
conventional (C20, C40) stimulation at one current, Tables 3-1 and 3-2.

    fesmj run async-ripple [--participant downey-ripple-a ...] [--rerun ...]

Legs: the twelve able-bodied legs ``downey-ripple-a`` ... ``-l``
(:mod:`fesmj.scenarios.asynchronous.virtual_legs`), one per subject; isometric rig of
:mod:`.async_common`.

Protocol per leg (one :class:`~fesmj.experiment.scenario.Task`): the current is the first on the
RehaStim's 2 mA grid at which an A16 contraction reaches 20 % of the leg's MVC, or the leg's comfort
limit if that comes first (section 3.1; both in the leg's ``[estimates.lab]``; found with
rested-muscle probes, not saved); then, each on a rested muscle (the paper randomised the order and
rested 2 min between), one train per protocol at that current with 350 us pulses: 2 s ramp up, 10 s
hold, 2 s ramp down. Ripple and mean torque are :func:`~.async_common.ripple` over the hold less 1 s
at each end (linear detrending; the load cell's 0.1 N m of noise is part of the measurement, as in
the paper's transducer). The volitional contractions V100, V50, V25 are not simulated (fesmj has no
voluntary drive); their published ripple is printed for reference.

Metrics per trial (``<leg>-<protocol>``): ``ripple_percent``, ``mean_torque_Nm``, ``current_mA``.
Summary rows: ``<protocol>`` (mean over the legs run) with ``ripple_percent`` and
``mean_torque_Nm``. The paper's per-leg rows are each leg's ``[paper.table_3_1]``,
``[paper.table_3_2]``.
"""

from __future__ import annotations

from typing import Any

from fesmj.experiment.metrics import mean_sd
from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario, Task
from fesmj.experiment.trial import TrialResult, run_trial
from fesmj.participant import load_participant
from fesmj.scenarios.asynchronous import common
from fesmj.scenarios.asynchronous import multichannel as asy

PROTOCOLS = ("A16", "A14", "A12", "A10", "A8", "C40", "C20")
VOLITIONAL = ("V100", "V50", "V25")
START, RISE, HOLD, FALL = 0.5, 2.0, 10.0, 2.0  #: s: section 3.1
PULSE_WIDTH = 350.0  #: us: section 3.1
MVC_FRACTION = 0.2


def train_spec(leg: str, protocol: str, current: float, seed: int, name: str | None = None):
    """One train of ``protocol`` at ``current`` mA on ``leg`` (section 3.1), its torque drawn
    beside the 20 % MVC the current was chosen for."""
    p = asy.protocol(protocol)
    mvc = load_participant(common.RIG, leg).estimates["lab"]["mvc_Nm"]
    schedule = common.trapezoids(current, 1, 1.0, RISE, HOLD, FALL, start=START)
    metrics = [{"type": "async_ripple", "on": START, "rise": RISE, "hold": HOLD}]
    return common.isometric_trial(
        SCENARIO.name,
        name or f"{leg}-{protocol}",
        leg,
        p,
        schedule,
        START + RISE + HOLD + FALL + 0.5,
        fixed=PULSE_WIDTH,
        seed=seed,
        metrics=metrics,
        tags={
            "current_mA": current,
            "levels": {f"{MVC_FRACTION:.0%} MVC": [common.TORQUE, MVC_FRACTION * mvc]},
        },
    )


def chosen_current(leg: str, seed: int) -> float:
    """Section 3.1: the first current (2 mA steps) at which A16 reaches 20 % MVC, or the comfort
    limit (probes of the A16 train on a rested muscle, not saved)."""
    lab = load_participant(common.RIG, leg).estimates["lab"]

    def torque(i: float) -> float:
        return run_trial(train_spec(leg, "A16", i, seed, name=f"{leg}-A16-probe")).metrics[
            "mean_torque_Nm"
        ]

    return common.match_on_grid(
        torque, MVC_FRACTION * lab["mvc_Nm"], 2.0, lab["comfort_limit_mA"], nearest=False
    )


def ripple_leg(item: dict[str, Any], runner) -> list[TrialResult]:
    leg, seed = item["leg"], item["seed"]
    current = chosen_current(leg, seed)
    out = []
    for protocol in PROTOCOLS:
        result = runner(train_spec(leg, protocol, current, seed))
        result.metrics["current_mA"] = current
        out.append(result)
    return out


def plan(options: RunOptions) -> list[Task]:
    return [
        Task(ripple_leg, {"leg": leg, "seed": options.seed}, n_trials=len(PROTOCOLS))
        for leg in SCENARIO.participant_names(options)
    ]


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    legs = SCENARIO.participant_names(options)
    papers = {leg: load_participant(common.RIG, leg).paper for leg in legs}
    out = Report()
    for title, key, table in (
        ("RMS ripple (% of mean torque)", "ripple_percent", "table_3_1"),
        ("mean torque (N m)", "mean_torque_Nm", "table_3_2"),
    ):
        rows = [
            (
                p,
                [metrics[f"{leg}-{p}"][key] for leg in legs],
                [papers[leg][table][p] for leg in legs],
            )
            for p in PROTOCOLS
        ]
        if key == "ripple_percent":
            rows += [
                (f"{v} (volitional, not simulated)", [], [papers[leg][table][v] for leg in legs])
                for v in VOLITIONAL
            ]
        out.tables.append(
            common.side_by_side(
                f"\nasync-ripple ({len(legs)} legs): {title}, paper 004 Table "
                f"{table[6:].replace('_', '-')}",
                rows,
            )
        )
        out.comparisons.append(
            Comparison(
                f"async-ripple: {title}",
                key,
                [(p, mean_sd(sim)[0], *mean_sd(pap)) for p, sim, pap in rows if sim],
            )
        )
    currents = [metrics[f"{leg}-A16"]["current_mA"] for leg in legs]
    m, s = mean_sd(currents)
    line = f"current: {m:.1f} +/- {s:.1f} mA (paper 004 section 3.1: 39.7 +/- 10.1 mA)"
    print(line)
    out.tables.append(line)
    out.tables.append(
        print_table(
            "\nasync-ripple: per leg, ripple % simulated / paper",
            ("leg", "mA", *PROTOCOLS),
            [
                (
                    common.label(leg),
                    f"{metrics[f'{leg}-A16']['current_mA']:.0f}",
                    *(
                        f"{metrics[f'{leg}-{p}']['ripple_percent']:.2f} / "
                        f"{papers[leg]['table_3_1'][p]:.2f}"
                        for p in PROTOCOLS
                    ),
                )
                for leg in legs
            ],
        )
    )
    for p in PROTOCOLS:
        out.summary[p] = {
            k: mean_sd([metrics[f"{leg}-{p}"][k] for leg in legs])[0]
            for k in ("ripple_percent", "mean_torque_Nm")
        }
    return out


SCENARIO = Scenario(
    "async-ripple",
    "force ripple of asynchronous (A8-A16) and conventional (C20, C40) stimulation at one current",
    "paper 004 Ch. 3, Tables 3-1 and 3-2",
    ("open-loop",),
    "open-loop",
    plan,
    report,
    participants=common.legs("ripple"),
    regression=({"controller": "open-loop", "participants": ("downey-ripple-e",)},),
)
