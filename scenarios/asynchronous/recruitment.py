"""async-recruitment: paper 004 section 5.4.5 (Downey 2015), the control effectiveness of each
asynchronous channel and of conventional stimulation, Table 5-1.

    fesmj run async-recruitment [--participant downey-tracking-a-l ...] [--rerun ...]

Legs: the eight tracking legs ``downey-tracking-*``
(:mod:`fesmj.scenarios.asynchronous.virtual_legs`); isometric rig of :mod:`.async_common`. Per leg
and channel (each asynchronous channel alone, then the conventional one), on a rested muscle: pulses
at 64 Hz and 70 mA, the pulse width ramped from the RehaStim's 20 us by 1 us per pulse (64 us/s: the
paper gives the 1 us step, not its rate) to 500 us; the ramp counts up to the first 25 N m
(section 5.4.5: "until the torque reached 25 N m"; the paper's other stop, mild discomfort, is not
modelled). Effectiveness: :func:`~.async_common.control_effectiveness`.

The tracking legs were generated to match their own rows of Table 5-1 (on the static recruitment
curve, :func:`fesmj.scenarios.asynchronous.virtual_legs.fit_table_5_1`); this scenario measures them
the paper's way, with twitch dynamics, fatigue during the ramp and load-cell noise, so it checks the
chain, and the remaining differences are the dynamics' (and where a leg's strength cannot give a
channel its published slope: the generator caps the coupling, see the model README).

Metrics per trial (``<leg>-<channel>``, channels ``conventional``, ``ch1`` .. ``ch4``):
``effectiveness_Nm_per_us``, ``ramp_torque_Nm``. Summary rows: ``<channel>`` (median
over the legs run) with ``effectiveness_Nm_per_us``. The paper's rows: each leg's
``[paper.table_5_1]``.
"""

from __future__ import annotations

import numpy as np

from fesmj.experiment.report import Comparison, Report, print_table
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec
from fesmj.participant import load_participant
from fesmj.scenarios.asynchronous import common
from fesmj.scenarios.asynchronous import multichannel as asy

CHANNELS = ("conventional", *asy.CHANNELS)
CURRENT, FREQUENCY, STEP = 70.0, 64.0, 1.0  #: mA, Hz, us per pulse (section 5.4.5)
START, TOP = 20.0, 500.0  #: us: the RehaStim's pulse-width range
RAMP = (TOP - START) / (STEP * FREQUENCY)  #: s from 20 to 500 us


def ramp_spec(leg: str, channel: str, seed: int) -> TrialSpec:
    """The pulse-width ramp of ``channel`` alone (``conventional``: the conventional electrode)."""
    conventional = channel == "conventional"
    p = asy.protocol(f"{'C' if conventional else 'A'}{FREQUENCY:g}")
    rate = STEP * FREQUENCY
    schedule = {"type": "trapezoids", "trains": [[0.0, (TOP - 0.0) / rate, 0.5, 0.0, TOP]]}
    metric = {
        "type": "async_effectiveness",
        "channel": asy.CONVENTIONAL if conventional else channel,
    }
    return common.isometric_trial(
        SCENARIO.name,
        f"{leg}-{channel}",
        leg,
        p,
        schedule,
        TOP / rate + 0.5,
        modulation="pulse_width",
        fixed=CURRENT,
        seed=seed,
        metrics=[metric],
        channels=None if conventional else [channel],
        tags={"channel": channel},
    )


def plan(options: RunOptions) -> list[TrialSpec]:
    return [
        ramp_spec(leg, c, options.seed)
        for leg in SCENARIO.participant_names(options)
        for c in CHANNELS
    ]


def quartiles(values) -> tuple[float, float, float]:
    q = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return float(q[0]), float(q[1]), float(q[2])


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    legs = SCENARIO.participant_names(options)
    papers = {leg: load_participant(common.RIG, leg).paper["table_5_1"] for leg in legs}
    key = "effectiveness_Nm_per_us"
    out = Report()
    rows = [
        (c, [metrics[f"{leg}-{c}"][key] for leg in legs], [papers[leg][c] for leg in legs])
        for c in CHANNELS
    ]
    out.tables.append(
        common.side_by_side(
            f"\nasync-recruitment ({len(legs)} legs): control effectiveness (N m/us) at "
            f"{CURRENT:g} mA, {FREQUENCY:g} Hz, paper 004 Table 5-1",
            rows,
            stat="median",
        )
    )
    out.tables.append(
        print_table(
            "\nasync-recruitment: per leg, simulated / paper (N m/us)",
            ("leg", *CHANNELS),
            [
                (
                    common.label(leg),
                    *(f"{metrics[f'{leg}-{c}'][key]:.3f} / {papers[leg][c]:.3f}" for c in CHANNELS),
                )
                for leg in legs
            ],
        )
    )
    out.comparisons.append(
        Comparison(
            "control effectiveness (median over legs)",
            key,
            [(c, quartiles(sim)[1], quartiles(pap)[1], None) for c, sim, pap in rows],
            statistic="median",
        )
    )
    for c, sim, _ in rows:
        out.summary[c] = {key: quartiles(sim)[1]}
    return out


SCENARIO = Scenario(
    "async-recruitment",
    "control effectiveness of each asynchronous channel and of conventional "
    "stimulation (pulse-width recruitment curves, 70 mA, 64 Hz)",
    "paper 004 section 5.4.5, Table 5-1",
    ("open-loop",),
    "open-loop",
    plan,
    report,
    participants=common.legs("tracking"),
    regression=({"controller": "open-loop", "participants": ("downey-tracking-c-r",)},),
)
