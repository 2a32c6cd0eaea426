"""async-switched: paper 004 Ch. 5 (Downey 2015), switched sliding-mode control with per-channel
gains tracking the knee under asynchronous (A16) and conventional (C64) stimulation until tracking
fails, Tables 5-2 and 5-3.

    fesmj run async-switched [--participant downey-tracking-a-l ...] [--duration S] [--rerun ...]

Controller: :class:`~fesmj.controllers.Switched` (eqs 5-2, 5-4..5-6, 5-12), per-channel gains
weighted by the inverse of each channel's effectiveness (Table 5-1). Everything else (legs, rig,
trajectory, gains and currents, SRT) is :mod:`.async_tracking`'s. ``--duration`` sets every trial's
length (default 150 s for C64, 300 s for A16; an SRT not reached by then is censored). The paper's
rows: each leg's ``[paper.table_5_2]``, ``[paper.table_5_3]``.
"""

from __future__ import annotations

from fesmj.experiment.report import Report
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.scenarios.asynchronous import common, tracking

CONTROLLER = "switched"


def plan(options: RunOptions):
    return tracking.plan(SCENARIO.name, CONTROLLER, options, SCENARIO.participant_names(options))


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    return tracking.report(
        SCENARIO.name,
        CONTROLLER,
        ("table_5_2", "table_5_3"),
        metrics,
        SCENARIO.participant_names(options),
    )


SCENARIO = Scenario(
    "async-switched",
    "switched sliding-mode control with per-channel gains, knee tracking under "
    "A16 vs C64 until tracking fails",
    "paper 004 Ch. 5, Tables 5-2 and 5-3",
    (CONTROLLER,),
    CONTROLLER,
    plan,
    report,
    participants=common.legs("tracking"),
    default_duration=None,
    regression=(
        {"controller": CONTROLLER, "participants": ("downey-tracking-b-r",), "duration": 120.0},
    ),
)
