"""async-rise: paper 004 Ch. 4 (Downey 2015), RISE with channel transitions tracking the knee under
asynchronous (A16) and conventional (C64) stimulation until tracking fails, Tables 4-1 and 4-2.

    fesmj run async-rise [--participant downey-tracking-a-l ...] [--duration S] [--rerun ...]

Controller: :class:`~fesmj.controllers.AsyncRISE` (eqs 4-9, 4-10, 4-15, 4-16, 4-24, 4-25), pulse
width per channel. Everything else (legs, rig, trajectory, gains and currents, SRT) is
:mod:`.async_tracking`'s. ``--duration`` sets every trial's length (default 150 s for C64, 300 s for
A16; an SRT not reached by then is censored). The paper's rows: each leg's ``[paper.table_4_1]``,
``[paper.table_4_2]``.
"""

from __future__ import annotations

from fesmj.experiment.report import Report
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.scenarios.asynchronous import common, tracking

CONTROLLER = "async-rise"


def plan(options: RunOptions):
    return tracking.plan(SCENARIO.name, CONTROLLER, options, SCENARIO.participant_names(options))


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    return tracking.report(
        SCENARIO.name,
        CONTROLLER,
        ("table_4_1", "table_4_2"),
        metrics,
        SCENARIO.participant_names(options),
    )


SCENARIO = Scenario(
    "async-rise",
    "RISE with channel transitions, knee tracking under A16 vs C64 until tracking fails",
    "paper 004 Ch. 4, Tables 4-1 and 4-2",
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
