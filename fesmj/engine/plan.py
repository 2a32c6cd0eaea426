"""The step plan: one physics step of a simulation, described once.

:class:`~fesmj.engine.simulation.Simulation` builds a :class:`StepPlan` when it is assembled (its
parts bound, the model compiled) and never changes it; both step loops read it, the Python loop
(:mod:`fesmj.engine.python_loop`, the reference) and the compiled one
(:mod:`fesmj.engine.compiled_source` generates its block from it). What changes from step to step
is in :class:`LoopState` (and in each part's own state).

One physics step k (t = k dt), in this order:

1. ``mj_step1``: positions, velocities and sensors of the current state;
2. every ``sample_every`` steps (the controllers' greatest common period): the sensors are read
   into ``state.readings`` through the ``measurements`` (sensor index, model, source index), due
   protocol events fire (:meth:`fesmj.parts.events.Event.due` / ``expired``), each controller
   whose ``every`` has come computes its outputs into the pattern's input ``values`` or the
   ``motor_values`` (its :class:`ControllerSlot` says where each goes), the ``motors`` take their
   values into ``d.ctrl``, and the ``pattern`` turns ``values`` into one command per stimulator
   channel (``commands``; the same list as ``values`` for a direct pattern);
3. at the stimulator's pulse times: each pulsing channel latches its command, the device limits
   apply, and the delivered value goes to the pools the channel drives (``targets``: per channel,
   (muscle, pool index, slot));
4. every muscle advances its pools and writes its tension into ``d.ctrl``
   (:func:`fesmj.parts.muscle.force.pool_force`); the ``passive`` joint moments (dof, qpos
   address, moment model) go into ``d.qfrc_applied``;
5. ``mj_step2``: actuation and integration; the step's row is recorded in the order of
   :data:`RECORD_SECTIONS` (``columns``; ``sections`` gives each section's column span); every
   ``chunk`` rows the block is checked and handed to the sinks (:mod:`fesmj.engine.checkpoint`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

#: The record row, section by section: one column of time, then the sensors (as the controllers
#: read them), the controllers' signals, the pattern's signals, the channel commands, the
#: delivered stimulation, the motor commands, the muscles' signals, joint positions, joint
#: velocities, actuator torques at the joints and passive joint torques.
RECORD_SECTIONS = (
    "time",
    "sensors",
    "controllers",
    "pattern",
    "commands",
    "delivered",
    "motors",
    "muscles",
    "positions",
    "velocities",
    "actuator_torques",
    "passive_torques",
)


@dataclass(frozen=True)
class ControllerSlot:
    """One controller of the stack: ``every`` physics steps between its computations, and where
    each of its outputs goes, ``("signal", i)`` (the pattern's input ``i``) or ``("motor", j)``;
    ``in_order``: its outputs are the pattern's inputs, all of them, in order (the loops copy them
    in one slice)."""

    controller: Any
    every: int
    outputs: tuple[tuple[str, int], ...]
    in_order: bool


@dataclass
class LoopState:
    """What the step loops carry from step to step and between calls: the step index ``k``, the
    sensor ``readings`` of the last sample, the indices of the events still ``pending``, and
    whether step ``k``'s sensor sample is ``sensed`` already (``Simulation.step(n, sense=True)``:
    ``mj_step1``, the readings through the measurement models and the events due have run for
    step ``k``; the next step carries on with its controllers, as the loops do after an event)."""

    k: int = 0
    readings: list[float] = field(default_factory=list)
    pending: list[int] = field(default_factory=list)
    sensed: bool = False


@dataclass(frozen=True)
class StepPlan:
    """What one physics step runs, in which order, and where each value lives (module docstring).
    ``values``, ``commands`` and ``motor_values`` are the lists the parts exchange through (zeroed
    in place on reset, never replaced)."""

    timestep: float
    sample_every: int
    chunk: int
    measurements: tuple[tuple[int, Any, int], ...]
    controllers: tuple[ControllerSlot, ...]
    motors: tuple[tuple[int, int], ...]
    pattern: Any
    stimulator: Any
    targets: tuple[Any, ...]
    muscles: tuple[Any, ...]
    passive: tuple[tuple[int, int, Any], ...]
    passive_names: tuple[str, ...]
    columns: tuple[str, ...]
    sections: Mapping[str, tuple[int, int]]
    values: list[float]
    commands: list[float]
    motor_values: list[float]

    def span(self, section: str) -> tuple[int, int]:
        """The columns ``[start, stop)`` of a record section (:data:`RECORD_SECTIONS`)."""
        return self.sections[section]


def record_columns(
    rig, stack, pattern, stimulator, motor_names: Sequence[str], muscles, passive_names
) -> tuple[tuple[str, ...], dict[str, tuple[int, int]]]:
    """The record's column names and each section's span, in the order of
    :data:`RECORD_SECTIONS`."""
    parts = {
        "time": ["time"],
        "sensors": [f"sensor/{n}" for n in rig.sensor_names],
        "controllers": list(stack.column_names()),
        "pattern": [f"pattern/{s}" for s in pattern.signal_names],
        "commands": [f"stim/{c}/command" for c in stimulator.channels],
        "delivered": [f"stim/{c}/delivered" for c in stimulator.channels],
        "motors": [f"motor/{a}/command" for a in motor_names],
        "muscles": [c for mu in muscles for c in mu.signal_names()],
        "positions": [f"joint/{n}" for n in rig.qpos_names],
        "velocities": [f"joint/{n}/velocity" for n in rig.dof_names],
        "actuator_torques": [f"joint/{n}/actuator_torque" for n in rig.dof_names],
        "passive_torques": [f"joint/{j}/passive_torque" for j in passive_names],
    }
    columns: list[str] = []
    sections = {}
    for name in RECORD_SECTIONS:
        sections[name] = (len(columns), len(columns) + len(parts[name]))
        columns += parts[name]
    return tuple(columns), sections


def build_plan(
    *,
    rig,
    stack,
    pattern,
    stimulator,
    muscles,
    targets,
    measurements,
    passive,
    passive_names,
    motor_names: Sequence[str],
    timestep: float,
    chunk: int,
) -> StepPlan:
    """The plan of a simulation whose parts are bound (its controllers to their periods and
    outputs, its pattern to the channels)."""
    inputs, motors = list(pattern.inputs), list(motor_names)
    values = [0.0] * len(inputs)
    slots = []
    for controller, every in zip(stack.controllers, stack.every, strict=True):
        outputs = tuple(
            ("signal", inputs.index(o)) if o in inputs else ("motor", motors.index(o))
            for o in controller.outputs
        )
        in_order = outputs == tuple(("signal", i) for i in range(len(values)))
        slots.append(ControllerSlot(controller, every, outputs, in_order))
    columns, sections = record_columns(
        rig, stack, pattern, stimulator, motors, muscles, passive_names
    )
    return StepPlan(
        timestep=timestep,
        sample_every=stack.sample_every,
        chunk=int(chunk),
        measurements=tuple(measurements),
        controllers=tuple(slots),
        motors=tuple((rig.model.actuator(a).id, i) for i, a in enumerate(motors)),
        pattern=pattern,
        stimulator=stimulator,
        targets=tuple(targets),
        muscles=tuple(muscles),
        passive=tuple(passive),
        passive_names=tuple(passive_names),
        columns=columns,
        sections=sections,
        values=values,
        commands=values if pattern.direct else [0.0] * stimulator.n_channels,
        motor_values=[0.0] * len(motors),
    )
