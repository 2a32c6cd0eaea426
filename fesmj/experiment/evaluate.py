"""``fesmj evaluate``: a user's controller on every protocol of a rig's papers and every participant
of their cohorts, scored with the papers' metrics and ranked against the papers' controllers.

:func:`run_evaluation` runs each protocol (:mod:`fesmj.experiment.evaluate_protocols`) once per
controller through the public :meth:`Scenario.run <fesmj.experiment.scenario.Scenario.run>` with
``RunOptions(controller=..., out=<its own folder>)``, reads the scores from the returned summary
(:attr:`Protocol.score`) and ranks the controllers by the protocol's first metric (lower is better;
a missing value ranks last). The user's controller (:mod:`fesmj.experiment.evaluate_load`) is
built into each trial by :func:`swapped`: the scenario's plan with the user's class in the
protocol's slot. :mod:`fesmj.experiment.evaluate_report` writes ``evaluate.md``, ``evaluate.json``
and a chart per protocol.

``quick``: one participant per protocol and the short durations of
:attr:`Protocol.quick_duration`, for trying a controller out; the numbers are then not comparable
to the papers', and the report says so in its header.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import io
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fesmj.experiment import registry
from fesmj.experiment.evaluate_load import UserController, constructor_parameters
from fesmj.experiment.evaluate_protocols import Protocol
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.experiment.trial import TrialSpec


@dataclass
class Entry:
    """One controller's row of a protocol: its label, name, whether it is the user's, its scores
    (metric key -> number), the paper's values for it and the wall time of its run (s)."""

    label: str
    controller: str
    user: bool
    scores: dict[str, float]
    paper: Mapping[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    trials: int = 0


@dataclass
class ProtocolResult:
    """A protocol's ranked entries and what it ran: participants and duration (s)."""

    protocol: Protocol
    participants: tuple[str, ...]
    duration: float
    entries: list[Entry] = field(default_factory=list)


@dataclass
class Settings:
    """How the runs go: ``records`` (each controller's runs under ``records/<controller>/``), the
    executor, ``quick``, the seed and the step loop."""

    records: Path
    executor: str = "process"
    workers: int | None = None
    address: str | None = None
    quick: bool = False
    seed: int = 0
    loop: str | None = None


@dataclass
class Evaluation:
    """Everything the report needs."""

    rigs: tuple[str, ...]
    user: UserController | None
    settings: Settings
    command: str
    version: str
    commit: str
    date: str
    results: list[ProtocolResult] = field(default_factory=list)
    seconds: float = 0.0


def rank_key(protocol: Protocol) -> Callable[[Entry], tuple[int, float]]:
    """Sort key: the primary metric ascending, missing (NaN) values last."""

    def key(entry: Entry) -> tuple[int, float]:
        v = entry.scores.get(protocol.primary.key, math.nan)
        return (0, v) if math.isfinite(v) else (1, 0.0)

    return key


def _swap_spec(spec: TrialSpec, protocol: Protocol, user: UserController) -> TrialSpec:
    accepted, _, _ = constructor_parameters(user.cls)
    slots = protocol.slots or (user.name,)
    controllers = []
    for c in spec.controllers:
        if c["name"] in slots:
            setup = {
                k: c[k]
                for k in protocol.setup_keys
                if k in c and k in accepted and k not in user.params
            }
            c = {
                "name": c["name"],
                "type": user.name,
                "reference": c["reference"],
                **setup,
                **user.params,
            }
        controllers.append(c)
    return dataclasses.replace(spec, controllers=controllers)


def swapped(scenario: Scenario, protocol: Protocol, user: UserController) -> Scenario:
    """``scenario`` whose plan builds ``user``'s class in the protocol's slots (or, on a scenario
    open to registered controllers, in the component named after it) with its parameters."""
    plan = scenario.plan

    def swapped_plan(options: RunOptions) -> list[Any]:
        return [
            _swap_spec(job, protocol, user) if isinstance(job, TrialSpec) else job
            for job in plan(options)
        ]

    return dataclasses.replace(scenario, plan=swapped_plan)


def participants_of(scenario: Scenario, quick: bool) -> tuple[str, ...] | None:
    """The whole cohort (the scenario's participants), or with ``quick`` its first default one."""
    if not scenario.participants:
        return None
    if quick:
        first = (scenario.default_participants or scenario.participants)[0]
        return (first,)
    return tuple(scenario.participants)


def run_one(
    scenario: Scenario, protocol: Protocol, controller: str, folder: Path, settings: Settings
) -> tuple[dict[str, Any], float, int, tuple[str, ...], float]:
    """One run of ``scenario`` with ``controller`` into ``folder``: its summary, the wall time (s),
    its trial count, participants and duration (s). The scenario's printed tables are swallowed
    (the evaluation prints its own)."""
    options = RunOptions(
        controller=controller,
        duration=protocol.quick_duration if settings.quick else None,
        participants=participants_of(scenario, settings.quick),
        seed=settings.seed,
        out=folder,
        rerun="none",
        progress=False,
        executor=settings.executor,
        workers=settings.workers,
        address=settings.address,
        csv=False,
        figures=False,
        loop=settings.loop,
    )
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        result = scenario.run(options)
    seconds = time.perf_counter() - start
    return (
        result.summary,
        seconds,
        len(result.metrics),
        scenario.participant_names(options),
        scenario.duration(options),
    )


def evaluate_protocol(
    protocol: Protocol,
    user: UserController | None,
    settings: Settings,
    say: Callable[[str], None],
) -> ProtocolResult:
    """Run the protocol's built-in controllers and the user's, and rank them."""
    scenario = registry.resolve("scenario", protocol.scenario)
    runs: list[tuple[str, str, bool, Scenario, str]] = [
        (protocol.labels[c], c, False, scenario, c) for c in protocol.builtins
    ]
    if user is not None:
        run_as = protocol.run_as or user.name
        runs.append((user.name, user.name, True, swapped(scenario, protocol, user), run_as))
    result: ProtocolResult | None = None
    for label, name, mine, sc, run_as in runs:
        folder = settings.records / name
        summary, seconds, trials, who, duration = run_one(sc, protocol, run_as, folder, settings)
        if result is None:
            result = ProtocolResult(protocol, who, duration)
        paper = {} if mine else protocol.paper.get(name, {})
        scores = protocol.score(summary, run_as)
        result.entries.append(Entry(label, name, mine, scores, paper, seconds, trials))
        primary = scores.get(protocol.primary.key, math.nan)
        say(
            f"evaluate: {protocol.scenario}: {label}: {protocol.primary.label} {primary:.3g} "
            f"({trials} trials, {seconds:.1f} s)"
        )
    assert result is not None  # every protocol has a built-in controller
    result.entries.sort(key=rank_key(protocol))
    return result


def run_evaluation(
    protocols: list[Protocol],
    rigs: tuple[str, ...],
    user: UserController | None,
    settings: Settings,
    command: str,
    version: str,
    say: Callable[[str], None] | None = None,
) -> Evaluation:
    """Every protocol in ``protocols`` with the built-in controllers and ``user``'s (None: only the
    built-in ones, the benchmark's reference table)."""
    from fesmj.experiment.fidelity import git_commit

    say = say or (lambda line: print(line, file=sys.stderr, flush=True))
    evaluation = Evaluation(
        rigs,
        user,
        settings,
        command,
        version,
        git_commit(),
        datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    )
    start = time.perf_counter()
    for protocol in protocols:
        evaluation.results.append(evaluate_protocol(protocol, user, settings, say))
    evaluation.seconds = time.perf_counter() - start
    return evaluation
