"""The papers' tasks as environments: which scenario builds the trial, which of its controllers the
agent takes over, and at what rate it acts.

Each environment runs the trial its scenario runs (``fesmj run <scenario>``): the spec comes from
the scenario's own ``plan`` (:meth:`fesmj.experiment.scenario.Scenario.plan`, with the participant,
duration and seed asked for), so rig, participant, stimulator, measurement models, pattern,
protocol and metrics are the scenario's; only the controllers that drive the stimulation (and the
motors, where the task gives them to the agent) are replaced by one
:class:`~fesmj.envs.agent.AgentCommand` that holds the agent's latest command. The agent acts at
the replaced controllers' control period (the papers' controller rates: 1 kHz on the leg machine
and the arm, 500 Hz on the tricycle), or at ``control_period`` if given.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from fesmj.errors import ParameterError, UnknownNameError
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import Chain, TrialSpec

#: The controller name of the agent's stand-in in the environment's trial.
AGENT = "agent"


@dataclass(frozen=True)
class Task:
    """One environment: ``scenario`` and its ``controller`` (the baseline the agent replaces),
    ``protocol`` (the suffix of the scenario's trial name that picks one protocol, e.g. ``"-A"`` on
    the tricycle, ``"-A16"`` for paper 004's asynchronous stimulation; "" for the first trial),
    ``keep`` (controller types that stay in the trial: the tricycle's motor admittance controller
    unless the agent drives the motors), ``source`` (paper and table)."""

    env_id: str
    scenario: str
    controller: str
    protocol: str = ""
    keep: tuple[str, ...] = ()
    source: str = ""


TASKS = {
    t.env_id: t
    for t in (
        Task("LegTracking-v0", "leg-tracking", "rise", source="paper 002 Table II"),
        Task("LegFatigueTracking-v0", "leg-fatigue-2min", "pd", source="paper 001 Tables 3, 4"),
        Task("ArmTracking-v0", "arm-tracking", "pd-dc", source="paper 000 Table II"),
        Task(
            "TricycleCadence-v0",
            "tricycle-cadence",
            "adaptive-admittance",
            protocol="-A",
            keep=("adaptive-admittance",),
            source="paper 003 Table I, Protocol A",
        ),
        Task(
            "AsyncTracking-v0",
            "async-rise",
            "async-rise",
            protocol="-A16",
            source="paper 004 Ch. 4, Table 4-2 (A16)",
        ),
    )
}


def task(env_id: str) -> Task:
    name = env_id.removeprefix("fesmj/")
    if name not in TASKS:
        raise UnknownNameError("fesmj environment", env_id, [f"fesmj/{k}" for k in TASKS])
    return TASKS[name]


def scenario_spec(
    t: Task,
    participant: str | None,
    duration: float | None,
    seed: int,
    protocol: str | None = None,
) -> TrialSpec:
    """The trial the scenario runs for ``participant`` (None: the scenario's first), ``duration``
    (s; None: the protocol's) and ``seed``."""
    sc = registry.resolve("scenario", t.scenario)
    options = RunOptions(
        controller=t.controller if t.controller in sc.controllers else None,
        duration=duration,
        participants=None if participant is None else (participant,),
        seed=seed,
        progress=False,
    )
    specs = []
    for item in sc.plan(options):
        job = item[0] if isinstance(item, tuple) else item
        specs += list(job.specs) if isinstance(job, Chain) else [job]
    suffix = t.protocol if protocol is None else protocol
    chosen = [s for s in specs if isinstance(s, TrialSpec) and s.name.endswith(suffix)]
    if participant is not None:
        chosen = [s for s in chosen if s.participant == participant]
    if not chosen:
        raise ParameterError(
            "protocol",
            suffix,
            f"the suffix of a trial of '{t.scenario}': {[s.name for s in specs]}",
        )
    return chosen[0]


def agent_spec(
    spec: TrialSpec, keep: tuple[str, ...], control_period: float | None, view: bool = False
) -> tuple[TrialSpec, list[dict[str, Any]], float]:
    """``spec`` with its controllers except those of a type in ``keep`` replaced by one
    :class:`~fesmj.envs.agent.AgentCommand` (where the first of them was, driving all their
    outputs; with ``view``, recording the first one's reference and error for the view of
    ``fesmj run``); also the replaced controllers' components and the agent's period (s)."""
    replaced: list[dict[str, Any]] = [
        dict(c) for c in spec.controllers if c.get("type") not in keep
    ]
    if not replaced:
        raise ParameterError("keep", list(keep), "controller types that leave one to the agent")
    outputs: list[str] = []
    periods = set()
    for c in replaced:
        built = registry.build({k: v for k, v in c.items() if k != "name"})
        outputs += list(built.outputs)
        periods.add(built.control_period or spec.control_period or spec.timestep)
    if control_period is None and len(periods) != 1:
        raise ParameterError("control_period", None, f"one period for the agent ({periods})")
    period = float(control_period if control_period is not None else periods.pop())
    stand_in: dict[str, Any] = {
        "name": AGENT,
        "type": "agent-command",
        "outputs": outputs,
        "control_period": period,
    }
    first = registry.build({k: v for k, v in replaced[0].items() if k != "name"})
    if (
        view
        and "reference" in replaced[0]
        and isinstance(getattr(first, "angle_sensor", None), str)
    ):
        # the view of the replaced controller: its reference and error (AgentCommand)
        stand_in.update(reference=replaced[0]["reference"], angle_sensor=first.angle_sensor)
    controllers: list[Mapping[str, Any]] = []
    for kept in spec.controllers:
        if kept.get("type") in keep:
            controllers.append(kept)
        elif stand_in not in controllers:
            controllers.append(stand_in)
    return replace(spec, controllers=controllers), replaced, period
