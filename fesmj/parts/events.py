"""Protocol events: what the experimenter does during a trial (add a load, push the hand).

An :class:`Event` runs its actions once, at the first sensor sample at or after time ``at``, or, if
``when`` is given, at the first sample after ``at`` where ``when(sim)`` is true; an event not fired
by ``until`` is dropped. Events fire between sensing and actuation of a step; fired ones are listed
in the record. Actions and conditions are either Python callables or named data (``ACTIONS``,
``CONDITIONS``) that a :class:`~fesmj.experiment.trial.TrialSpec` can carry, e.g.::

    {"name": "+4.5 kg", "at": 12.5, "until": 32.0,
     "when": {"type": "settled", "signal": "sensor/knee_angle", "tolerance": 0.026, "duration": 2.0,
              "reference": None},
     "actions": [{"type": "set_body_mass", "body": "weight_plates", "mass": 9.0}]}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from fesmj.errors import ParameterError, UnknownNameError, finite, positive
from fesmj.kernel import Kernel

#: What an event acts on: a :class:`fesmj.engine.simulation.Simulation` (the engine layer sits above
#: this one, so the type is named here, not imported).
Simulation = Any


@dataclass
class Event:
    """``name``; ``action(sim)`` (or several ``actions``); ``at`` (s); optional condition
    ``when(sim)``; ``until`` (s, None: no limit)."""

    name: str
    action: Callable[[Simulation], None] | None = None
    at: float = 0.0
    when: Callable[[Simulation], bool] | None = None
    until: float | None = None
    actions: Sequence[Callable[[Simulation], None]] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        self.at = finite("event at", self.at)
        self.until = math.inf if self.until is None else finite("event until", self.until)
        self.actions = tuple(self.actions) + ((self.action,) if self.action is not None else ())
        if not self.actions:
            raise ParameterError(f"event '{self.name}' action", None, "one or more actions")

    def due(self, t: float) -> bool:
        """Whether its time has come at time ``t`` (s): ``t + 1e-12 >= at`` (the 1e-12 s absorbs the
        rounding of ``t = k dt``). Both step loops decide with this and :meth:`expired`."""
        return t + 1e-12 >= self.at

    def expired(self, t: float) -> bool:
        """Whether it is dropped unfired at time ``t`` (s): ``t > until``."""
        assert self.until is not None  # __post_init__ turns None into inf
        return t > self.until

    def fire(self, sim: Simulation) -> None:
        for action in self.actions:
            action(sim)

    @classmethod
    def from_data(cls, data: Mapping[str, Any]) -> Event:
        """An event from named data (module docstring)."""
        data = dict(data)
        if not isinstance(data.get("name"), str) or not data["name"]:
            raise ParameterError(
                "event name", data.get("name"), "a non-empty string (every event is named)"
            )
        when = data.pop("when", None)
        actions = [_action(a) for a in data.pop("actions", ())]
        return cls(
            name=data.pop("name"),
            at=data.pop("at", 0.0),
            until=data.pop("until", None),
            when=None if when is None else _condition(when),
            actions=actions,
            **data,
        )


def settled(p: list[float], s: list[float], t: float, value: float) -> bool:
    """Kernel of :class:`Settled`: ``p = [tolerance, duration, reference]`` (reference NaN: the
    value where the window began), ``s = [since (NaN before the first sample), centre]``."""
    reference = p[2]
    free = reference != reference
    centre = s[1] if free else reference
    if s[0] != s[0] or abs(value - centre) > p[0]:
        s[0], s[1] = t, value
        return False
    return t - s[0] >= p[1] - 1e-12


class Settled(Kernel):
    """Condition for :class:`Event`: ``signal`` (``"controller/<name>/<signal>"`` or
    ``"sensor/<name>"``) has stayed within ``tolerance`` of ``reference`` for ``duration`` seconds.
    With ``reference=None`` the band is centred on the value where the window began, i.e. the signal
    has stopped changing: ``Settled("sensor/knee_angle", radians(1.5), 2.0, reference=None)`` = the
    limb has stabilised."""

    kernel = staticmethod(settled)

    def __init__(
        self, signal: str, tolerance: float, duration: float, reference: float | None = 0.0
    ):
        self.signal = signal
        self.tolerance, self.duration = (
            positive("tolerance", tolerance),
            positive("duration", duration),
        )
        self.reference = reference
        self.p = [
            self.tolerance,
            self.duration,
            math.nan if reference is None else finite("reference", reference),
        ]
        self.s = [math.nan, 0.0]

    def reset(self) -> None:
        self.s[:] = [math.nan, 0.0]

    def __call__(self, sim: Simulation) -> bool:
        return settled(self.p, self.s, sim.time, sim.value(self.signal))


# ---------------------------------------------------------------- named actions and conditions


def set_body_mass(sim: Simulation, body: str, mass: float) -> None:
    sim.rig.set_body_mass(body, mass)


def set_geom_rgba(sim: Simulation, geom: str, rgba: Sequence[float]) -> None:
    sim.set_geom_rgba(geom, rgba)


def joint_axis_torque(sim: Simulation, body: str, joint: str, torque: float) -> None:
    """A pure torque ``torque`` (N m) about ``joint``'s axis applied to ``body`` (``xfrc_applied``;
    positive turns the joint towards positive angles); 0 releases it. fesmj writes ``qfrc_applied``
    itself every step for the passive moments, so loads go through ``xfrc_applied``."""
    m, d = sim.rig.model, sim.rig.data
    b = m.body(body).id
    axis = d.xaxis[m.joint(joint).id]
    d.xfrc_applied[b, :] = 0.0
    d.xfrc_applied[b, 3:6] = torque * axis


ACTIONS: dict[str, Callable[..., None]] = {
    "set_body_mass": set_body_mass,
    "set_geom_rgba": set_geom_rgba,
    "joint_axis_torque": joint_axis_torque,
}
CONDITIONS: dict[str, Callable[..., Callable[[Simulation], bool]]] = {"settled": Settled}


def _action(data: Mapping[str, Any]) -> Callable[[Simulation], None]:
    kind, kwargs = _kind(data, ACTIONS, "event action")
    fn = ACTIONS[kind]
    return lambda sim: fn(sim, **kwargs)


def _condition(data: Mapping[str, Any]) -> Callable[[Simulation], bool]:
    kind, kwargs = _kind(data, CONDITIONS, "event condition")
    return CONDITIONS[kind](**kwargs)


def _kind(
    data: Mapping[str, Any], registry: Mapping[str, Any], what: str
) -> tuple[str, dict[str, Any]]:
    kwargs = dict(data)
    kind = kwargs.pop("type", None)
    if kind not in registry:
        raise UnknownNameError(what, str(kind), registry)
    return kind, kwargs
