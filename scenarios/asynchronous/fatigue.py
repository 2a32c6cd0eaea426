"""async-fatigue: paper 004 Ch. 2 (Downey 2015), isometric quadriceps fatigue under low- and
high-frequency asynchronous (A8, A16) and conventional (C32, C64) stimulation, Tables 2-2..2-5.

    fesmj run async-fatigue [--participant downey-sci-a-l ...] [--duration S] [--rerun ...]

Legs: the SCI cohort ``downey-sci-*`` and the able-bodied cohort ``downey-ab-*`` (eight legs each;
:mod:`fesmj.scenarios.asynchronous.virtual_legs`); ``--participant`` picks legs of either (one
cohort: its legs' names). Isometric rig of :mod:`.async_common` (knee locked at 90 deg flexion).

Protocol per leg (one :class:`~fesmj.experiment.scenario.Task`: later steps depend on measured
torques):

1. desired torque (section 2.1.4), from C64 contractions (5-s trains: 1 s up, 3 s hold, 1 s down) on
   a rested muscle: SCI 20 N m if the torque at 100 mA reaches it, else 75 % of the torque at 100 mA
   (the paper's plateau criterion is not modelled: torque never plateaus below saturation here);
   able-bodied 10 % of the MVC (the leg's ``[estimates.lab]``), else 75 % of the torque at 126 mA;
2. per protocol, the current (RehaStim, 2 mA steps, at most 126 mA) whose first contraction comes
   nearest the desired torque (section 2.1.5.2), found by regula falsi over rested-muscle
   contractions (these probes are computed, not saved: each is one short trial);
3. the fatigue trial: 30 contractions of 5 s (1 s ramp up, 3 s hold, 1 s ramp down) every 10 s at
   that current, pulse width 350 us (the paper does not give it; Ch. 3's), on a rested muscle
   (the paper rested legs 20 min between protocols; here every trial starts fresh).

Metrics per trial (``<leg>-<protocol>``): ``async_contractions`` (plateau torque per contraction,
``fatigue_time_s``, ``fatigue_index``, ``first_torque_Nm``), ``current_mA``, ``target_Nm``,
``torque_mismatch`` (first / target - 1). ``--duration`` shortens the trial to whole 10-s cycles
(regression cases); the fatigue time is then censored at the duration.

Summary rows: ``<cohort>/<protocol>`` (cohort ``sci`` or ``able-bodied``, mean over the
legs run) and ``<protocol>`` (mean over all legs run), each with ``fatigue_time_s`` and
``fatigue_index``. The paper's per-leg rows are each leg's ``[paper.table_2_2]`` ..
``[paper.table_2_5]``.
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

PROTOCOLS = ("A8", "A16", "C32", "C64")
COHORTS = {
    "sci": "sci",
    "able-bodied": "ab",
}  #: the summary's cohort names -> fesmj.scenarios.asynchronous.virtual_legs cohorts
TABLES = {"sci": ("table_2_2", "table_2_3"), "able-bodied": ("table_2_4", "table_2_5")}
RISE, HOLD, FALL, PERIOD, CONTRACTIONS = 1.0, 3.0, 1.0, 10.0, 30  #: s; section 2.1.5
PULSE_WIDTH = 350.0  #: us (not in the paper; Ch. 3's)
CURRENTS = [2.0 * i for i in range(1, 64)]  #: mA: the RehaStim's 2 mA grid up to 126 mA
SCI_TARGET, SCI_PRETRIAL_MA, AB_TARGET_OF_MVC = 20.0, 100.0, 0.10  #: section 2.1.4


def cohort_of(leg: str) -> str:
    return next(name for name, c in COHORTS.items() if leg in common.legs(c))


def contraction_metric(n: int) -> dict[str, Any]:
    return {"type": "async_contractions", "n": n, "period": PERIOD, "rise": RISE, "hold": HOLD}


def contraction_spec(
    leg: str,
    protocol: str,
    current: float,
    n: int,
    seed: int,
    name: str | None = None,
    target: float | None = None,
):
    """``n`` contractions of ``protocol`` at ``current`` mA on ``leg`` (n = 1: a probe); a
    ``target`` (N m, the desired torque) and the fatigue criterion are drawn beside the torque."""
    p = asy.protocol(protocol)
    schedule = common.trapezoids(current, n, PERIOD, RISE, HOLD, FALL)
    duration = n * PERIOD if n > 1 else RISE + HOLD + FALL + 0.5
    return common.isometric_trial(
        SCENARIO.name,
        name or f"{leg}-{protocol}",
        leg,
        p,
        schedule,
        duration,
        fixed=PULSE_WIDTH,
        seed=seed,
        metrics=[contraction_metric(n)],
        tags={
            "cohort": cohort_of(leg),
            "current_mA": current,
            "levels": {
                **({} if target is None else {"desired torque": [common.TORQUE, target]}),
                f"{common.FATIGUE_CRITERION:.0%} of the first contraction": [
                    common.TORQUE,
                    "first_torque_Nm",
                    common.FATIGUE_CRITERION,
                ],
            },
        },
    )


def first_torque(leg: str, protocol: str, current: float, seed: int) -> float:
    """Plateau torque (N m) of one contraction on a rested muscle (a probe: not saved)."""
    spec = contraction_spec(leg, protocol, current, 1, seed, name=f"{leg}-{protocol}-probe")
    return run_trial(spec).metrics["first_torque_Nm"]


def desired_torque(leg: str, seed: int) -> float:
    """Section 2.1.4's desired torque of the leg (module docstring)."""
    if cohort_of(leg) == "sci":
        top = first_torque(leg, "C64", SCI_PRETRIAL_MA, seed)
        return SCI_TARGET if top >= SCI_TARGET else 0.75 * top
    mvc = load_participant(common.RIG, leg).estimates["lab"]["mvc_Nm"]
    top = first_torque(leg, "C64", CURRENTS[-1], seed)
    return AB_TARGET_OF_MVC * mvc if top >= AB_TARGET_OF_MVC * mvc else 0.75 * top


def matched_current(leg: str, protocol: str, target: float, seed: int) -> float:
    """The current of the 2 mA grid whose first contraction is nearest ``target`` N m
    (:func:`~.async_common.match_on_grid` over rested-muscle probes)."""
    return common.match_on_grid(
        lambda i: first_torque(leg, protocol, i, seed), target, 2.0, CURRENTS[-1]
    )


def fatigue_leg(item: dict[str, Any], runner) -> list[TrialResult]:
    """One leg: desired torque, then per protocol the matched current and the fatigue trial
    (saved)."""
    leg, n, seed = item["leg"], item["contractions"], item["seed"]
    target = desired_torque(leg, seed)
    out = []
    for protocol in PROTOCOLS:
        current = matched_current(leg, protocol, target, seed)
        result = runner(contraction_spec(leg, protocol, current, n, seed, target=target))
        result.metrics.update(
            current_mA=current,
            target_Nm=target,
            torque_mismatch=result.metrics["first_torque_Nm"] / target - 1.0,
        )
        out.append(result)
    return out


def contractions(options: RunOptions) -> int:
    if options.duration is None:
        return CONTRACTIONS
    return max(3, int(SCENARIO.duration(options) // PERIOD))


def plan(options: RunOptions) -> list[Task]:
    n = contractions(options)
    return [
        Task(
            fatigue_leg,
            {"leg": leg, "contractions": n, "seed": options.seed},
            n_trials=len(PROTOCOLS),
        )
        for leg in SCENARIO.participant_names(options)
    ]


METRICS = (("fatigue time (s)", "fatigue_time_s", 0), ("fatigue index", "fatigue_index", 1))


def report(metrics: dict[str, dict], options: RunOptions) -> Report:
    legs = SCENARIO.participant_names(options)
    out = Report()
    for cohort in COHORTS:
        mine = [leg for leg in legs if cohort_of(leg) == cohort]
        if not mine:
            continue
        papers = {leg: load_participant(common.RIG, leg).paper for leg in mine}
        for title, key, k in METRICS:
            table = TABLES[cohort][k]
            rows = [
                (
                    p,
                    [metrics[f"{leg}-{p}"][key] for leg in mine],
                    [papers[leg][table][p] for leg in mine],
                )
                for p in PROTOCOLS
            ]
            out.tables.append(
                common.side_by_side(
                    f"\nasync-fatigue, {cohort} ({len(mine)} legs): {title}, paper 004 "
                    f"Table {table[6:].replace('_', '-')}",
                    rows,
                )
            )
            out.comparisons.append(
                Comparison(
                    f"{title}, {cohort}",
                    key,
                    [(p, mean_sd(sim)[0], *mean_sd(pap)) for p, sim, pap in rows],
                    censored=tuple(
                        p
                        for p in PROTOCOLS
                        if key == "fatigue_time_s" and _censored(metrics, mine, p) > 0
                    ),
                )
            )
        for p in PROTOCOLS:
            out.summary[f"{cohort}/{p}"] = {
                key: mean_sd([metrics[f"{leg}-{p}"][key] for leg in mine])[0]
                for _, key, _ in METRICS
            } | {"fatigue_time_censored_legs": _censored(metrics, mine, p)}
        out.tables.append(_per_leg(cohort, mine, metrics, papers))
    for p in PROTOCOLS:
        out.summary[p] = {
            key: mean_sd([metrics[f"{leg}-{p}"][key] for leg in legs])[0] for _, key, _ in METRICS
        } | {"fatigue_time_censored_legs": _censored(metrics, legs, p)}
    return out


def _censored(metrics: dict[str, dict], legs: list[str] | tuple[str, ...], protocol: str) -> float:
    """How many of ``legs`` never fell below the criterion in ``protocol`` (fatigue time censored
    at the trial's end, as the paper's 300 s)."""
    return float(
        sum(metrics[f"{leg}-{protocol}"].get("fatigue_time_censored", 0.0) for leg in legs)
    )


def _time(m: dict[str, Any]) -> str:
    """A trial's fatigue time (s), ``+`` when censored at the trial's end."""
    return f"{m['fatigue_time_s']:.0f}{'+' if m.get('fatigue_time_censored') else ''}"


def _per_leg(
    cohort: str, legs: list[str], metrics: dict[str, dict], papers: dict[str, dict]
) -> str:
    ft, fi = TABLES[cohort]
    rows = []
    for leg in legs:
        m = {p: metrics[f"{leg}-{p}"] for p in PROTOCOLS}
        rows.append(
            (
                common.label(leg),
                *(f"{_time(m[p])} / {papers[leg][ft][p]:.0f}" for p in PROTOCOLS),
                *(f"{m[p]['fatigue_index']:.2f} / {papers[leg][fi][p]:.2f}" for p in PROTOCOLS),
                " ".join(f"{m[p]['current_mA']:.0f}" for p in PROTOCOLS),
                f"{m['C64']['target_Nm']:.1f}",
                f"{100 * max(abs(m[p]['torque_mismatch']) for p in PROTOCOLS):.0f}",
            )
        )
    head = (
        "leg",
        *(f"FT {p} sim/paper" for p in PROTOCOLS),
        *(f"FI {p}" for p in PROTOCOLS),
        "current mA",
        "target N m",
        "max mismatch %",
    )
    return print_table(
        f"\nasync-fatigue, {cohort}: per leg (fatigue time s, fatigue index; simulated / paper; "
        "'+': censored at the trial's end)",
        head,
        rows,
    )


SCENARIO = Scenario(
    "async-fatigue",
    "isometric fatigue under asynchronous (A8, A16) and conventional (C32, C64) "
    "stimulation, SCI and able-bodied legs",
    "paper 004 Ch. 2, Tables 2-2..2-5",
    ("open-loop",),
    "open-loop",
    plan,
    report,
    participants=common.legs("sci") + common.legs("ab"),
    default_duration=CONTRACTIONS * PERIOD,
    duration_needs=(
        (
            3 * PERIOD - 1e-9,
            "of three 10-s contraction cycles, the fewest this protocol runs: it runs 30 s",
        ),
    ),
    regression=(
        {"controller": "open-loop", "participants": ("downey-sci-c-r",), "duration": 150.0},
    ),
)
