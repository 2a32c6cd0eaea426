"""Trials as data: a frozen :class:`TrialSpec` says everything a trial depends on, and
:func:`run_trial` turns it into a :class:`TrialResult` (the record and the metrics), with no file
side effects. A spec is plain data (JSON-serialisable, picklable), so the same specs run serially,
on a process pool or on a Ray cluster with bit-identical results
(:mod:`fesmj.experiment.executors`).

A :class:`Chain` is a series of specs where each trial starts from the state the previous one left
(a fatigued muscle recovering over a rest), through a named carry rule (a ``carry`` of
:mod:`fesmj.experiment.registry`).
"""

from __future__ import annotations

import copy
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from fesmj.engine.compiled_parts import say_pending_notices
from fesmj.engine.record import TrialRecord, plain
from fesmj.engine.simulation import MAX_DURATION, Simulation
from fesmj.errors import ParameterError, UnknownNameError
from fesmj.experiment import registry
from fesmj.experiment.registry import build
from fesmj.experiment.spec_checks import STIMULATOR_SETTINGS, check_fields, check_plain
from fesmj.interrupts import interrupt_of
from fesmj.participant import load_participant
from fesmj.parts.events import Event
from fesmj.parts.stimulator import Stimulator


@dataclass(frozen=True)
class TrialSpec:
    """Everything one trial depends on.

    ``name`` (the record folder and the metrics key), ``rig``, ``participant`` (of that rig, or a
    TOML path) with ``overrides`` (dotted path -> value, :meth:`Participant.with_overrides`),
    ``duration`` (s), ``stimulator`` (:class:`Stimulator` keyword arguments), ``controllers`` (each
    a component mapping with a ``"name"``: ``{"name": "rise", "type": "rise", "ks": 16.8, ...}``,
    nested components such as the reference built too, :mod:`fesmj.experiment.registry`),
    ``measurements`` (sensor -> component), ``events`` (:meth:`fesmj.parts.events.Event.from_data`),
    ``pattern`` and ``routing``, ``spec_edits`` and ``initialize`` (:class:`~fesmj.rig.rig.Rig`),
    ``timestep``, ``control_period``, ``fatigue``, ``native``, ``seed``, ``metrics``
    (``{"type": <metric name>, **params}`` each), and free ``tags`` (labels such as the participant
    and protocol of a sweep row). Values are normalised to plain JSON data when the spec is made.
    """

    name: str
    rig: str
    participant: str
    duration: float
    stimulator: Mapping[str, Any]
    controllers: Sequence[Mapping[str, Any]] = ()
    overrides: Mapping[str, Any] = field(default_factory=dict)
    measurements: Mapping[str, Any] = field(default_factory=dict)
    events: Sequence[Mapping[str, Any]] = ()
    pattern: Mapping[str, Any] | None = None
    routing: Mapping[str, Any] = field(default_factory=dict)
    spec_edits: Sequence[Sequence[Any]] = ()
    initialize: Any = None
    timestep: float = 0.001
    control_period: float | None = None
    fatigue: bool = True
    native: bool | None = None
    seed: int = 0
    metrics: Sequence[Mapping[str, Any]] = ()
    scenario: str = ""
    tags: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_fields(self, MAX_DURATION)  # the types, before normalising ("rise" is no list)
        for f in fields(self):
            value = getattr(self, f.name)
            check_plain(f"TrialSpec.{f.name}", value)
            normal = json.loads(json.dumps(value, allow_nan=False))
            if isinstance(value, tuple) or f.name in (
                "controllers",
                "events",
                "spec_edits",
                "metrics",
            ):
                normal = tuple(normal) if normal is not None else ()
            object.__setattr__(self, f.name, normal)
        names = [c.get("name") for c in self.controllers]
        if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
            raise ParameterError(
                "TrialSpec.controllers", names, "one distinct 'name' per controller"
            )

    def to_dict(self) -> dict[str, Any]:
        return plain(asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrialSpec:
        """The spec :meth:`to_dict` gave (a saved record's ``meta["spec"]``); a key that is not a
        field, or a required field missing, is a :class:`~fesmj.errors.ParameterError`."""
        if not isinstance(data, Mapping):
            raise ParameterError("TrialSpec data", type(data).__name__, "a table of its fields")
        known = [f.name for f in fields(cls)]
        unknown = sorted(str(k) for k in data if k not in known)
        if unknown:
            raise ParameterError(
                "TrialSpec key", unknown[0], f"a field of TrialSpec: one of {known}"
            )
        required = [
            f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING
        ]
        missing = [k for k in required if k not in data]
        if missing:
            raise ParameterError(f"TrialSpec.{missing[0]}", None, "a value (required field)")
        return cls(**dict(data))

    def controller(self, name: str) -> dict[str, Any]:
        for c in self.controllers:
            if c["name"] == name:
                return copy.deepcopy(dict(c))
        raise UnknownNameError(
            "controller of the trial", name, [c["name"] for c in self.controllers]
        )

    def with_values(self, values: Mapping[str, Any]) -> TrialSpec:
        """A copy with values set by address: ``<controller>.<param>`` (a controller's keyword
        argument, e.g. ``rise.ks``), ``participant.<dotted path>`` (an override),
        ``stimulator.<setting>`` (a :class:`Stimulator` keyword argument, e.g.
        ``stimulator.frequency``), or a field of the spec (``duration``, ``seed``, ``name``)."""
        spec = self
        for address, value in values.items():
            check_plain(str(address), value)  # a NaN named by its address, not by its field
            head, _, rest = str(address).partition(".")
            if head == "participant" and rest:
                spec = replace(spec, overrides={**spec.overrides, rest: value})
            elif head == "stimulator" and rest:
                if rest not in STIMULATOR_SETTINGS:
                    raise UnknownNameError("stimulator setting", rest, list(STIMULATOR_SETTINGS))
                spec = replace(spec, stimulator={**spec.stimulator, rest: value})
            elif rest:
                ctl = spec.controller(head)
                if rest not in ctl:
                    raise UnknownNameError(
                        f"parameter of controller '{head}'",
                        rest,
                        [k for k in ctl if k not in ("name", "type")],
                    )
                ctl[rest] = value
                spec = replace(
                    spec, controllers=[ctl if c["name"] == head else c for c in spec.controllers]
                )
            elif head in {f.name for f in fields(self)}:
                spec = replace(spec, **{head: value})
            else:
                raise UnknownNameError(
                    "trial value",
                    str(address),
                    [f"{c['name']}.<param>" for c in spec.controllers]
                    + ["participant.<path>", "stimulator.<setting>"],
                )
        return spec


@dataclass
class TrialResult:
    """What a trial gives: its spec, the record (``None`` once saved by an executor's worker) and
    the metrics."""

    spec: TrialSpec
    record: TrialRecord | None
    metrics: dict[str, Any]
    rrd_paths: list[Any] = field(default_factory=list)


def seed_matters(spec: TrialSpec) -> bool:
    """Whether the spec's outcome depends on a seed: a component anywhere in its controllers takes
    a ``seed`` (NN initial weights), a measurement draws noise (``gaussian_noise`` with
    ``std > 0``) or a muscle's response varies (a ``variability`` table with ``cv > 0`` in the
    participant or its overrides)."""

    def draws(data: Any) -> bool:
        if isinstance(data, Mapping):
            if "seed" in data or (data.get("type") == "gaussian_noise" and data.get("std", 0) > 0):
                return True
            return any(draws(v) for v in data.values())
        if isinstance(data, (list, tuple)):
            return any(draws(v) for v in data)
        return False

    return (
        draws(list(spec.controllers))
        or draws(dict(spec.measurements))
        or draws(list(spec.events))
        or _response_varies(spec)
    )


def _response_varies(spec: TrialSpec) -> bool:
    """Whether a pool of the spec's participant (with its overrides) has a varying response."""
    participant = load_participant(spec.rig, spec.participant)
    if spec.overrides:
        participant = participant.with_overrides(spec.overrides)
    tables = [t for m in participant.muscles.values() for t in (m, *m.get("pools", ()))]
    return any(float(t.get("variability", {}).get("cv", 0.0)) > 0.0 for t in tables)


#: Built references (trajectories) by their data, in this process, at most :data:`REFERENCE_CACHE`:
#: a sweep's trials share a few references, and one can cost as much to build as a short trial's
#: steps (paper 002's sum of sinusoids finds its maximum on a 200 001-point grid: about 10 ms,
#: against 13 ms for the steps of a 2.5 s compiled leg trial). Each simulation gets its own deep
#: copy of the built object, the same floats as a fresh build, so records do not change (tested).
_REFERENCES: dict[str, Any] = {}
REFERENCE_CACHE = 64


def _reference(data: Mapping[str, Any]) -> Any:
    key = json.dumps(data, sort_keys=True)
    made = _REFERENCES.get(key)
    if made is None:
        made = build(data)
        if len(_REFERENCES) >= REFERENCE_CACHE:
            _REFERENCES.clear()
        _REFERENCES[key] = made
    try:
        return copy.deepcopy(made)
    except Exception:  # a registered reference that cannot be copied: build it each time
        _REFERENCES.pop(key, None)
        return build(data)


def build_simulation(spec: TrialSpec, record_to: str | Path | None = None) -> Simulation:
    """The :class:`Simulation` a spec describes (``record_to``: stream its record to Parquet parts
    with this path prefix)."""
    participant = load_participant(spec.rig, spec.participant)
    if spec.overrides:
        participant = participant.with_overrides(spec.overrides)
    controllers = {}
    for c in spec.controllers:
        data = {k: v for k, v in c.items() if k != "name"}
        if isinstance(data.get("reference"), Mapping) and "type" in data["reference"]:
            data["reference"] = _reference(data["reference"])
        controllers[c["name"]] = build(data)
    return Simulation(
        spec.rig,
        participant,
        Stimulator(**spec.stimulator),
        controllers,
        pattern=build(spec.pattern) if spec.pattern else None,
        routing=spec.routing or None,
        timestep=spec.timestep,
        control_period=spec.control_period,
        measurements={k: build(v) for k, v in spec.measurements.items()},
        events=[Event.from_data(e) for e in spec.events],
        fatigue=spec.fatigue,
        seed=spec.seed,
        initialize=spec.initialize,
        spec_edits=[(e[0], e[1]) for e in spec.spec_edits],
        native=spec.native,
        record_to=record_to,
    )


_PREPARED: set[str] = (
    set()
)  #: trial structures (roughly: rig, participant, component types) prepared here


def prepare(items: Sequence[Any]) -> None:
    """Load in this process what the first trial among ``items`` needs (lazy imports, numba and the
    compiled loop's machine code for its structure: about 1-2.5 s in a fresh process here, against
    20-40 ms for each trial after it) by running its first 0.1 s, quietly and in memory, so that
    worker processes forked from this one start warm
    (:class:`fesmj.experiment.executors.ProcessExecutor`), in every map, instead of each loading it
    again. Items are specs, chains or tuples whose first element is one (a scenario's
    ``(job, runner)``); anything else is ignored, and so is a trial that fails to build or run here
    (its worker reports the error)."""
    for item in list(items)[:1]:
        job = item[0] if isinstance(item, tuple) and item else item
        spec = job.specs[0] if isinstance(job, Chain) else job
        if not isinstance(spec, TrialSpec):
            continue
        key = json.dumps(
            [
                spec.rig,
                spec.participant,
                spec.native,
                spec.fatigue,
                spec.timestep,
                [c.get("type") for c in spec.controllers],
                spec.pattern,
                spec.routing,
                sorted(spec.measurements),
                [e.get("type") for e in spec.events],
            ],
            sort_keys=True,
            default=str,
        )
        if key in _PREPARED:  # done in this process already (a later map of a calibration, a sweep)
            continue
        _PREPARED.add(key)
        logger = logging.getLogger("fesmj")
        disabled, logger.disabled = logger.disabled, True  # its warnings are the worker's to give
        try:
            build_simulation(spec).run(min(spec.duration, 0.1))
        except Exception:
            pass
        finally:
            logger.disabled = disabled
            say_pending_notices()  # the Python-loop notice: once, here, not in every worker


def compute_metrics(spec: TrialSpec, record: TrialRecord, sim: Simulation) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in spec.metrics:
        fn = registry.resolve("metric", str(m.get("type")))
        out.update(fn(record, sim, **{k: v for k, v in m.items() if k != "type"}))
    return out


def run_trial(
    spec: TrialSpec,
    *,
    sinks: Sequence[Any] = (),
    progress: Callable[[float], None] | None = None,
    persist: Callable[[TrialRecord], None] | None = None,
    record_to: str | Path | None = None,
) -> TrialResult:
    """Run ``spec``: build, attach ``sinks``, run its duration, compute its metrics. ``persist`` (if
    given) gets the record with its metrics before any sink is closed (so a viewer that hangs cannot
    cost the record), or, if the trial fails (a diverging simulation, Ctrl-C, SIGTERM), what was
    recorded up to then, marked ``partial``, before the error propagates. Sinks are always closed;
    files are only what ``persist``, the sinks and a streamed record (``record_to``) write."""
    sim = build_simulation(spec, record_to)
    assert sim.recorder is not None  # Simulation.__init__ resets, which creates the recorder
    try:
        for sink in sinks:
            sim.add_sink(sink)
        try:
            record = sim.run(spec.duration, progress=progress)
        except BaseException as exc:
            if persist is not None:
                persist(
                    TrialRecord(
                        sim.recorder.columns(),
                        list(sim.fired),
                        {
                            **sim.metadata(),
                            "trial": spec.name,
                            "scenario": spec.scenario,
                            "partial": True,
                            "error": _reason(exc),
                            "time_s": sim.time,
                            "spec": spec.to_dict(),
                        },
                    )
                )
            raise
        record.meta.update(
            trial=spec.name, scenario=spec.scenario, partial=False, spec=spec.to_dict()
        )
        metrics = compute_metrics(spec, record, sim)
        record.metrics.update(metrics)
        if persist is not None:
            persist(record)
    finally:
        sim.close_sinks()
    return TrialResult(spec, record, metrics)


def _reason(exc: BaseException) -> str:
    stop = interrupt_of(exc)
    return f"interrupted by {stop.name}" if stop is not None else f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------- chains of trials


@dataclass(frozen=True)
class Chain:
    """Trials run in order, each spec adjusted by the carry rule ``carry`` (a registered ``carry``
    name with ``params``) from the result of the one before."""

    specs: tuple[TrialSpec, ...]
    carry: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "specs", tuple(self.specs))
        if not self.specs:
            raise ParameterError("Chain.specs", self.specs, "one or more trial specs")

    def with_values(self, values: Mapping[str, Any]) -> Chain:
        return replace(self, specs=tuple(s.with_values(values) for s in self.specs))


def run_chain(
    chain: Chain, run: Callable[[TrialSpec], TrialResult] = run_trial
) -> list[TrialResult]:
    carry = registry.resolve("carry", chain.carry)
    results: list[TrialResult] = []
    for spec in chain.specs:
        if results:
            spec = carry(results[-1], spec, **chain.params)
        results.append(run(spec))
    return results
