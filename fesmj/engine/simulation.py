"""One virtual experiment: a rig, a participant's muscles, a stimulator, a stimulation pattern and a
stack of controllers, stepped together with recording, events, sinks and exact save / restore.

Why a Python loop around ``mj_step1``/``mj_step2`` (figures: ``benchmarks/bench_loop.py``): MuJoCo's
``mjcb_*`` callbacks are process-global (they fire for every model in the process and break model
compilation while set), and a Python callback adds microseconds per call on top of the same work.
Splitting the step instead gives the controllers the sensors of the *current* state (``mj_step1``
computes positions, velocities and sensors), lets the muscles write this step's tensions into
``d.ctrl``, and then ``mj_step2`` applies actuation and integrates. Each :class:`Simulation` owns
its rig and sets no global state, so any number coexist in one process. The data flow of one step:
``docs/architecture.md``; the loops: :mod:`fesmj.engine.python_loop` and
:mod:`fesmj.engine.compiled`; the checks at every recorded block and save / restore:
:mod:`fesmj.engine.checkpoint`.
"""

from __future__ import annotations

import logging
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from fesmj.engine import checkpoint, describe
from fesmj.engine.arguments import check_arguments
from fesmj.engine.checkpoint import Snapshot
from fesmj.engine.compiled import advance, check_loop, choose
from fesmj.engine.plan import LoopState, build_plan
from fesmj.engine.record import Recorder, TrialRecord
from fesmj.errors import (
    ComponentError,
    FesmjError,
    ParameterError,
    SimulationFailedError,
    UnknownNameError,
    culprit,
    positive,
    whole_multiple,
)
from fesmj.kernel import part_state, restore_part
from fesmj.participant import Participant
from fesmj.parts.controller import Controller, ControlStack
from fesmj.parts.events import Event
from fesmj.parts.muscle import Muscle, optimal_path_length
from fesmj.parts.muscle.pool import NATIVE_BY_DEFAULT
from fesmj.parts.muscle.routing import route, set_pulse_rates
from fesmj.parts.muscle.stages import check_stages
from fesmj.parts.muscle.variability import seed_random_stages
from fesmj.parts.pattern import Direct, Pattern, check_pattern
from fesmj.parts.stimulator import Stimulator
from fesmj.rig.rig import Initializer, Rig

log = logging.getLogger("fesmj")

#: Longest stretch of simulated time one :meth:`Simulation.run` or :meth:`Simulation.step` call (and
#: one trial, :class:`fesmj.experiment.trial.TrialSpec`) accepts (s): six hours, far beyond any
#: published FES protocol (their longest sessions are tens of minutes); a typo such as
#: ``run(1e12)`` fails at once instead of filling the memory for ever.
MAX_DURATION = 6 * 3600.0


class Simulation:
    """One virtual experiment.

    Parameters
    ----------
    model: rig name (``fesmj list``), MJCF path or ``mujoco.MjSpec``.
    participant: the virtual participant (muscle and passive joint parameters).
    stimulator: the stimulator; each channel drives the pools of the muscle of the same name, or
        the pools that name it (``Pool.channels``), unless ``routing`` says otherwise.
    controllers: a :class:`Controller`, a sequence of them or a mapping ``name -> controller``
        (:class:`~fesmj.parts.controller.ControlStack`).
    pattern: the stimulation pattern between controllers and stimulator (default
        :class:`~fesmj.parts.pattern.Direct`).
    routing: ``channel -> "muscle" | "muscle/pool" | [targets]``, overriding the default routing.
    timestep: physics step (s), default 1 ms; control_period: the controllers' default period (s).
    measurements: sensor name -> measurement model (e.g. :class:`~fesmj.parts.sensors.Encoder`).
    events: protocol events (load changes, disturbances).
    muscles: replace the participant's default muscles by name (custom components).
    fatigue: build the participant's muscles with (True) or without fatigue.
    seed: seeds the generator used by measurement noise and by events that want randomness.
    initialize, spec_edits: see :class:`~fesmj.rig.rig.Rig`.
    native: run delay and activation in MuJoCo where a pool can (default
        :data:`~fesmj.parts.muscle.pool.NATIVE_BY_DEFAULT`).
    chunk: rows per recorded block; divergence (non-finite values, MuJoCo warnings) is checked and
        sinks are fed once per block, so a warning is located within ``chunk`` steps.
    record_to: stream the record to Parquet files with this path prefix as the trial runs (memory
        stays flat; :class:`~fesmj.engine.record.Recorder`) instead of keeping it in memory.
    loop: ``"auto"`` (the compiled loop, :mod:`fesmj.engine.compiled`, when every part has a kernel
        and numba is installed, else the Python loop with a warning naming the part), ``"python"``
        or ``"compiled"``; None: the environment variable ``FESMJ_LOOP`` (``fesmj run --loop``) or
        "auto".
    """

    def __init__(
        self,
        model: str | Path | mujoco.MjSpec,
        participant: Participant,
        stimulator: Stimulator,
        controllers: Controller | Sequence[Controller] | Mapping[str, Controller] | None = None,
        *,
        pattern: Pattern | None = None,
        routing: Mapping[str, str | Sequence[str]] | None = None,
        timestep: float = 0.001,
        control_period: float | None = None,
        measurements: Mapping[str, Callable[[float, np.random.Generator], float]] | None = None,
        events: Sequence[Event] = (),
        muscles: Iterable[Muscle] = (),
        fatigue: bool = True,
        seed: int = 0,
        initialize: Initializer = None,
        spec_edits: Iterable[Any] = (),
        native: bool | None = None,
        chunk: int = 250,
        record_to: str | Path | None = None,
        loop: str | None = None,
    ):
        events, muscles = check_arguments(
            model, participant, stimulator, measurements, events, muscles
        )
        self.participant, self.stimulator = participant, stimulator
        self.timestep = positive("timestep", timestep)
        self.control_period = (
            self.timestep
            if control_period is None
            else whole_multiple("control_period", control_period, self.timestep, "physics timestep")
            * self.timestep
        )
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ParameterError("seed", seed, "an integer >= 0")
        self.seed, self.loop = int(seed), check_loop(loop)
        self.events = list(events)
        self.sinks: list[Any] = []
        self._record_to = None if record_to is None else Path(record_to)
        self.stack = ControlStack(controllers)
        self.pattern = check_pattern(pattern if pattern is not None else Direct())
        self.muscles = self._muscles(participant, muscles, fatigue)
        native = NATIVE_BY_DEFAULT if native is None else bool(native)
        for what, part in (
            [("stimulator", stimulator), ("pattern", self.pattern)]
            + [("controller", c) for c in self.stack.controllers]
            + [("muscle", mu) for mu in self.muscles]
        ):
            self._claim(what, part)

        self.rig = Rig(
            model,
            timestep=self.timestep,
            spec_edits=spec_edits,
            initialize=initialize,
            configure=lambda spec: self._configure(spec, native),
        )
        self.model_name, self.model, self.data = self.rig.name, self.rig.model, self.rig.data
        targets = route(self.muscles, stimulator.channels, dict(routing or {}))
        set_pulse_rates(targets, stimulator)
        for mu in self.muscles:
            aid = self.model.actuator(mu.name).id
            length = optimal_path_length(self.model, aid, mu.optimal_pose, self.rig.joint_id)
            mu.bind(self.model, self.data, length)
        passive = [
            (*self.rig.one_dof_joint(j), fm) for j, fm in participant.passive_moments().items()
        ]
        self.warnings: list[str] = []
        for message in stimulator.advisories():
            self.warn(message)
        stimulator.bind(self.timestep)
        self.pattern.bind(self.rig, stimulator.channels)
        self.motor_names = self._motor_names()
        self.stack.bind(
            self.rig,
            self.timestep,
            self.control_period,
            stimulator.units,
            list(self.pattern.inputs) + self.motor_names,
        )
        self.plan = build_plan(
            rig=self.rig,
            stack=self.stack,
            pattern=self.pattern,
            stimulator=stimulator,
            muscles=self.muscles,
            targets=targets,
            measurements=self._measurements(dict(measurements or {})),
            passive=passive,
            passive_names=list(participant.passive_moments()),
            motor_names=self.motor_names,
            timestep=self.timestep,
            chunk=chunk,
        )
        self.column_names = list(self.plan.columns)
        self.state = LoopState()
        self._event_initial = [part_state(ev.when) for ev in self.events]
        self.reset()
        self._compiled = choose(self, self.loop)

    # ---------------------------------------------------------------- building
    @staticmethod
    def _muscles(participant: Participant, custom: Iterable[Muscle], fatigue: bool) -> list[Muscle]:
        built = {m.name: m for m in participant.build_muscles(fatigue=fatigue)}
        for mu in custom:
            if mu.name not in built:
                raise UnknownNameError("muscle", mu.name, built)
            check_stages(mu)
            built[mu.name] = mu
        return list(built.values())

    def _motor_names(self) -> list[str]:
        """The rig's actuators that are neither muscles nor their native-dynamics helpers."""
        helpers = {
            mu.native_actuator(i) for mu in self.muscles for i, p in enumerate(mu.pools) if p.native
        }
        names = {mu.name for mu in self.muscles}
        return [a for a in self.rig.actuator_names if a not in names and a not in helpers]

    def _configure(self, spec: mujoco.MjSpec, native: bool) -> None:
        actuators = [a.name for a in spec.actuators]
        for mu in self.muscles:
            if mu.name not in actuators:
                raise UnknownNameError("actuator (muscle)", mu.name, actuators)
            mu.configure(spec, self.timestep, native)

    def _claim(self, what: str, part: Any) -> None:
        owner = getattr(part, "_fesmj_owner", None)
        if owner is not None and owner() is not None and owner() is not self:
            raise ParameterError(
                what,
                type(part).__name__,
                "an object not used by another live Simulation (build a new one per simulation)",
            )
        part._fesmj_owner = weakref.ref(self)

    def _measurements(self, measurements: dict[str, Any]) -> list[tuple[int, Any, int]]:
        out, seen = [], set()
        for name, fn in measurements.items():
            i = self.rig.sensor_index(name)
            source = getattr(fn, "source", None)
            src = i if source is None else self.rig.sensor_index(source)
            if source is not None and source in measurements and source not in seen:
                raise ParameterError(
                    f"measurements['{name}'].source",
                    source,
                    "a sensor whose own measurement model is listed before this one",
                )
            bind = getattr(fn, "bind", None)
            if bind is not None:
                bind(self.stack.sample_every * self.timestep)
            out.append((i, fn, src))
            seen.add(name)
        return out

    def column_units(self) -> dict[str, str]:
        """The SI unit of every record column whose unit is known (``meta["units"]``):
        :func:`fesmj.engine.describe.column_units`."""
        return describe.column_units(self)

    def parts(self) -> dict[str, Any]:
        """Every stateful part of the trial by a stable name (what a snapshot saves)."""
        self._sync()
        out: dict[str, Any] = {"stimulator": self.stimulator, "pattern": self.pattern}
        out.update({f"controller/{n}": c for n, c in self.stack.entries})
        for mu in self.muscles:
            out.update({f"muscle/{mu.name}/{k}": v for k, v in mu.parts().items()})
        out.update(
            {f"measurement/{self.rig.sensor_names[i]}": fn for i, fn, _ in self.plan.measurements}
        )
        out.update(
            {f"event/{i}": ev.when for i, ev in enumerate(self.events) if ev.when is not None}
        )
        return out

    # ---------------------------------------------------------------- lookups
    def sensor_index(self, name: str) -> int:
        return self.rig.sensor_index(name)

    def value(self, name: str) -> float:
        """Current value of ``"sensor/<sensor>"`` (as the controllers read it),
        ``"controller/<controller>/<signal>"`` or ``"pattern/<signal>"``."""
        self._sync()
        kind, _, key = name.partition("/")
        if kind == "sensor" and key in self.rig.sensor_names:
            return self.state.readings[self.rig.sensor_index(key)]
        if kind == "controller":
            ctl, _, signal = key.partition("/")
            for n, c in self.stack.entries:
                if n == ctl and signal in c.signal_names:
                    return c.signals[c.signal_names.index(signal)]
        if kind == "pattern" and key in self.pattern.signal_names:
            return self.pattern.signals[self.pattern.signal_names.index(key)]
        choices = (
            [f"sensor/{n}" for n in self.rig.sensor_names]
            + self.stack.column_names()
            + [f"pattern/{s}" for s in self.pattern.signal_names]
        )
        raise UnknownNameError("signal", name, choices)

    @property
    def time(self) -> float:
        return self.state.k * self.timestep

    @property
    def step_index(self) -> int:
        return self.state.k

    # ---------------------------------------------------------------- model changes during a trial
    def set_body_mass(self, body: str, mass: float) -> None:
        """Change a body's mass (e.g. the load on the weight bar), scaling its inertia with it."""
        self.rig.set_body_mass(body, mass)

    def set_geom_rgba(self, geom: str, rgba: Sequence[float]) -> None:
        """Change a geom's colour (e.g. show an added weight plate); sinks are told."""
        self.rig.set_geom_rgba(geom, rgba)
        gid = self.model.geom(geom).id
        for sink in list(self.sinks):
            self._guard(sink, "geom_changed", self.time, gid)

    # ---------------------------------------------------------------- lifecycle
    def reset(self) -> None:
        """Back to t = 0: physics at the initial state, model edits undone, every part
        re-initialised."""
        self.rig.reset()
        loop = getattr(self, "_compiled", None)  # None while the simulation is being built
        if loop is not None:
            loop.forget()  # every part's lists change
        for mu in self.muscles:
            mu.reset()
        self.stimulator.reset()
        self.stack.reset()
        self.pattern.reset()
        for _, fn, _ in self.plan.measurements:
            getattr(fn, "reset", lambda: None)()
        # strict=False: events is a public list, and one added after construction has no saved
        # initial state
        for ev, initial in zip(self.events, self._event_initial, strict=False):
            restore_part(ev.when, initial)
        self.rng = np.random.default_rng(self.seed)
        seed_random_stages(self.muscles, self.seed)
        self._failure: SimulationFailedError | None = None  # a consistent state again
        previous: Recorder | None = getattr(self, "recorder", None)  # None: being built
        if previous is not None:
            previous.discard()
        self.recorder: Recorder = Recorder(self.column_names, self.plan.chunk, self._record_to)
        self.fired: list[tuple[str, float]] = []
        self.state.k, self.state.sensed = 0, False
        self.state.readings = [0.0] * len(self.rig.sensor_names)
        self.state.pending = list(range(len(self.events)))
        for values in (self.plan.values, self.plan.commands, self.plan.motor_values):
            values[:] = [0.0] * len(values)
        self._warnings = checkpoint.warning_counts(self)

    def add_sink(self, sink: Any) -> None:
        """Attach a sink (e.g. :class:`fesmj.view.rerun_sink.RerunSink`): it gets every recorded
        block."""
        self._sync()  # a batch (fesmj.engine.batch) steps no simulation with a sink
        sink.start(self)
        self.sinks.append(sink)

    def close_sinks(self) -> None:
        self._sync()
        self._flush()
        for sink in list(self.sinks):
            self._guard(sink, "close")
        self.sinks.clear()

    def run(self, duration: float, progress: Callable[[float], None] | None = None) -> TrialRecord:
        """Advance ``duration`` seconds from the current time and return the whole record so far."""
        if positive("duration", duration) > MAX_DURATION:
            raise ParameterError("duration", duration, f"seconds in (0, {MAX_DURATION:g}]")
        n = round(duration / self.timestep)
        if n < 1:
            raise ParameterError("duration", duration, f">= one physics step ({self.timestep:g} s)")
        for message in self.stack.advisories(self.rig, self.time, n, self.timestep):
            self.warn(message)
        self.step(n, progress)
        self._flush()
        return self.record()

    def warn(self, message: str) -> None:
        """Log a warning once and keep it in the record's metadata (``meta["warnings"]``): for
        what is legal but suspicious (a reference beyond the joint's range, a coarse stimulator)."""
        if message not in self.warnings:
            self.warnings.append(message)
            log.warning("%s", message)

    def step(
        self, n: int = 1, progress: Callable[[float], None] | None = None, sense: bool = False
    ) -> None:
        """Advance ``n`` physics steps (the compiled loop, :mod:`fesmj.engine.compiled`, or the
        Python loop, :func:`fesmj.engine.python_loop.run_steps`). With ``sense``, then take the
        next step's sensor sample, as the loops do at the top of a step (``mj_step1``, the readings
        through the measurement models, the events due): ``state.readings`` is then what the
        controllers read at step ``k`` (``state.sensed``), and the next call carries on from
        there; an environment's agent observes this way without stepping twice (a step that is no
        sensor sample: nothing). A part that raises something other
        than a fesmj error (a custom stage, a controller's law) is reported as a
        :class:`~fesmj.errors.ComponentError` naming the part and the simulated time; after a
        failure, stepping raises :class:`~fesmj.errors.SimulationFailedError` until a reset. ``n``
        is at most :data:`MAX_DURATION` of simulated time."""
        if self._failure is not None:  # the state a failed step left (half a step, NaN): refuse
            raise self._failure
        self._sync()  # a batch's simulation back first (whichever loop runs, a part swapped)
        most = round(MAX_DURATION / self.timestep)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= n <= most:
            raise ParameterError(
                "n", n, f"a whole number of steps in [0, {most}] ({MAX_DURATION:g} s)"
            )
        try:
            advance(self, n, progress, sense)
        except FesmjError as exc:  # Ctrl-C / SIGTERM are no failure: they stop between blocks
            self._failure = SimulationFailedError(str(exc), self.time)
            raise
        except Exception as exc:
            error = ComponentError(culprit(exc, self.parts()), self.time, exc)
            self._failure = SimulationFailedError(str(error), self.time)
            raise error from exc

    def record(self) -> TrialRecord:
        """The record so far (flushed), with :meth:`metadata`."""
        self._sync()
        self._flush()
        return TrialRecord(self.recorder.columns(), list(self.fired), self.metadata())

    def metadata(self) -> dict[str, Any]:
        """What a record says about its simulation: :func:`fesmj.engine.describe.metadata`."""
        self._sync()
        return describe.metadata(self)

    def fire_events(self, t: float) -> None:
        """Fire the pending events due at time ``t`` (s) and drop those expired (called by the loops
        at each sensor sample while events are pending)."""
        pending = self.state.pending
        for i in list(pending):
            ev = self.events[i]
            if ev.expired(t):
                pending.remove(i)
            elif ev.due(t) and (ev.when is None or ev.when(self)):
                ev.fire(self)
                self.fired.append((ev.name, t))
                pending.remove(i)

    # ---------------------------------------------------------------- divergence checks and sinks
    # fesmj.engine.checkpoint: the loops call sim._flush() at every recorded block
    _flush = checkpoint.flush
    _guard = checkpoint.guard

    # ---------------------------------------------------------------- save / restore
    def _sync(self) -> None:
        """The parts' lists and the record up to date after batch calls
        (:meth:`CompiledLoop.sync <fesmj.engine.compiled.CompiledLoop.sync>`)."""
        loop = getattr(self, "_compiled", None)  # None while the simulation is being built
        if loop is not None and loop.dirty:
            loop.sync()

    def snapshot(self) -> Snapshot:
        """Capture the full trial state: physics (incl. actuator delay history) and model edits,
        every part's state (kernel arrays or attribute copies), events, random generator and record
        length."""
        self._sync()
        return checkpoint.take(self)

    def restore(self, snap: Snapshot) -> None:
        """Return to a :meth:`snapshot`; the record is truncated to that point."""
        checkpoint.restore(self, snap)
        self._failure = None
