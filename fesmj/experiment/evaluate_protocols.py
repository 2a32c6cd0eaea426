"""What ``fesmj evaluate`` scores a controller with: the :class:`Protocol` a scenario declares as
its ``evaluation`` (its built-in controllers, the metrics that rank them, the papers' published
values, read from the scenario's own tables), and per rig the :class:`Rig` a sample controller is
built for.

Which scenarios declare one: those that build a controller from a reference and gains. The
joint-tracking leg scenarios of paper 002 (``leg-tracking``, ``leg-trajectories``,
``leg-step-load``) run any registered controller by its own name (``open_to_registered``). Paper
000's arm scenarios and paper 003's tricycle build only their own controllers, so the user's
controller takes a built-in one's place (its *slot*): it is built as ``Class(reference, **setup,
**params)`` with the slot's reference and the set-up arguments of the slot's component its
constructor names (the arm: Table I's ``thresholds``, ``saturations`` (us) and the EMD ``tau``
(s); the tricycle: ``channel`` (``u_h_left`` / ``u_h_right``), ``angle_sensor``,
``velocity_sensor``, ``t_on`` (s), ``rho`` (the comfort limit, us), ``align``), and it runs under
the slot's name, so the scenario's report finds it where it finds the built-in (the tricycle's
metrics read the rig's signals). Paper 001's fatigue scenarios (``leg-fatigue-30s``,
``leg-fatigue-2min``) declare none: their controllers are built from the paper's identified
estimates and their metrics rerun paper 001's fatigue estimator on the controller's output, which a
user's controller does not have. A user's package can register a scenario with its own
``evaluation``; :func:`protocols` finds it through the registry.

Each :class:`Protocol` has its metrics (the first ranks: lower is better), a ``score`` that reads
a controller's numbers from the scenario's own ``summary`` rows, and the paper's values of the
controllers the paper reports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Metric:
    """A column: its ``key`` in ``evaluate.json`` (units in the name) and its ``label`` (units in
    brackets)."""

    key: str
    label: str


@dataclass(frozen=True)
class Rig:
    """What a controller on a rig drives: its ``outputs`` (stimulation channels or pattern
    inputs), the stimulator's ``units``, the ``signals`` the protocols' metrics read, a reference
    and set-up arguments to build a sample instance with, and the ``order`` its papers' protocols
    are reported in (scenario names; another scenario's evaluation on the rig comes after them)."""

    name: str
    outputs: tuple[str, ...]
    units: str
    signals: tuple[str, ...]
    reference: Mapping[str, Any]
    setup: Mapping[str, Any] = field(default_factory=dict)
    order: tuple[str, ...] = ()


@dataclass(frozen=True)
class Protocol:
    """One scenario as ``fesmj evaluate`` runs it (see the module docstring)."""

    scenario: str
    rig: str
    title: str
    builtins: tuple[str, ...]  #: the ``--controller`` values of the built-in controllers
    labels: Mapping[str, str]  #: builtin -> its row label
    metrics: tuple[Metric, ...]  #: the first ranks (lower is better)
    score: Callable[[Mapping[str, Any], str], dict[str, float]]
    paper: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    paper_source: str = ""
    run_as: str | None = None  #: the built-in whose slot a user's controller takes (None: own name)
    slots: tuple[str, ...] = ()  #: the component names it replaces
    setup_keys: tuple[str, ...] = ()  #: the slot's set-up arguments passed if the class names them
    quick_duration: float | None = None  #: ``--quick``'s duration (None: the scenario's default)
    note: str = ""  #: what a reader of the table needs to know (printed under its heading)

    @property
    def primary(self) -> Metric:
        return self.metrics[0]


def mean_of(values) -> float:
    """The mean of ``values``; NaN if any is missing (None or NaN: a window the trial did not
    reach, a response that never settled)."""
    values = [math.nan if v is None else float(v) for v in values]
    return sum(values) / len(values) if values and all(map(math.isfinite, values)) else math.nan


def picked(keys: tuple[str, ...]) -> Callable[[Mapping[str, Any], str], dict[str, float]]:
    """A :attr:`Protocol.score` that reads ``keys`` from the controller's own ``summary`` row."""

    def score(summary: Mapping[str, Any], row: str) -> dict[str, float]:
        return {k: float(summary[row][k]) for k in keys}

    return score


RIGS: dict[str, Rig] = {
    "leg": Rig(
        "leg",
        ("quadriceps",),
        "mA",
        ("error",),
        {"type": "sinusoid", "low": 0.1745, "high": 0.8727, "period": 4.0},
        order=("leg-tracking", "leg-trajectories", "leg-step-load"),
    ),
    "arm": Rig(
        "arm",
        ("biceps", "triceps"),
        "us",
        ("error", "u_biceps", "u_triceps"),
        {"type": "sinusoid", "low": 0.0, "high": 1.0472, "period": 4.0},
        {
            "thresholds": {"biceps": 160.0, "triceps": 170.0},
            "saturations": {"biceps": 420.0, "triceps": 450.0},
            "tau": 0.1,
        },
        order=("arm-tracking", "arm-disturbance", "arm-fatigue"),
    ),
    "tricycle": Rig(
        "tricycle",
        ("u_h_left", "u_h_right"),
        "us",
        (),  # its metrics read the rig's signals (pattern/u_h_<side>, crank velocities, motors)
        {"type": "cadence-ramp", "cadence_rpm": 50.0, "ramp": 20.0, "start": 0.0},
        {
            "channel": "u_h_left",
            "angle_sensor": "crank_left_angle",
            "velocity_sensor": "crank_left_velocity",
            "t_on": 20.0,
            "rho": 400.0,
            "align": True,
        },
        order=("tricycle-cadence",),
    ),
}


def every_protocol() -> list[Protocol]:
    """The evaluation protocols of every registered scenario (its ``evaluation``), in the
    registry's order."""
    from fesmj.experiment import registry

    found = []
    for name in registry.names("scenario"):
        protocol = getattr(registry.resolve("scenario", name), "evaluation", None)
        if protocol is not None:
            found.append(protocol)
    return found


def protocols(rig: str, only: tuple[str, ...] = ()) -> list[Protocol]:
    """The protocols of ``rig`` (or the named ones among them)."""
    from fesmj.errors import ParameterError

    if rig not in RIGS:
        raise ParameterError("--rig", rig, " | ".join(RIGS))
    order = {name: i for i, name in enumerate(RIGS[rig].order)}
    mine = sorted(
        (p for p in every_protocol() if p.rig == rig),
        key=lambda p: order.get(p.scenario, len(order)),
    )
    unknown = [s for s in only if s not in {p.scenario for p in mine}]
    if unknown:
        raise ParameterError(
            "--protocol",
            unknown[0],
            f"a protocol of the {rig}: {', '.join(p.scenario for p in mine)}",
        )
    return [p for p in mine if not only or p.scenario in only]
