"""The agent's place in a simulation: a controller that holds the agent's latest command, and the
sensor readings a controller would read at the current step.

:class:`AgentCommand` is a built-in controller (:class:`~fesmj.parts.controller.KernelController`)
whose kernel copies its state (the agent's command, one value per output, in the stimulator's or
the motor's units) to its outputs every control period, so the compiled loop
(:mod:`fesmj.engine.compiled`) runs every physics step between two agent steps: an environment
writes the command into ``s`` and calls :meth:`fesmj.engine.simulation.Simulation.step`, which
copies the parts' state into the block on each call.

:func:`peek_readings` gives the readings the loop's controllers see at the current step ``k`` (after
``mj_step1``, through the trial's measurement models) without changing the trial: ``mj_step1``
computes positions, velocities and sensors from the state alone (the step that follows recomputes
the same values), and what the measurement models change is put back after they run (the state
of those that keep one, the random generator if one may draw from it). So an agent deciding at
step ``k`` reads exactly what a fesmj controller at step ``k`` reads (tested bit for bit in
``tests/test_envs.py`` and ``tests/test_envs_peek.py``). The environments use :func:`sense`
instead where they can: the step loops take step ``k``'s sensor sample themselves and stop there,
so the step that follows carries on without computing it again (what the peek costs: about 3 us
of an agent step, 2 of them the second ``mj_step1``).
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco

from fesmj.errors import ParameterError
from fesmj.kernel import part_state, restore_part
from fesmj.parts.controller import KernelController, bind_reference
from fesmj.parts.sensors import GaussianNoise, measurement_has_kernel

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation
    from fesmj.parts.trajectories import Trajectory
    from fesmj.rig.rig import Rig


def agent_command_kernel(p, s, t, reference, readings, out, signals) -> None:
    """Kernel: ``out[i] = s[i]``, the agent's latest command per output (stimulator or motor
    units); tracking a reference, also the signals ``q_d``, ``error = q_d - q`` (rad, ``q`` the
    reading ``p[0]``) and each command."""
    for i in range(len(out)):
        out[i] = s[i]
    if len(signals) > 0:
        signals[0] = reference[0]
        signals[1] = reference[0] - readings[int(p[0])]
        for i in range(len(out)):
            signals[2 + i] = s[i]


class AgentCommand(KernelController):
    """Drives ``outputs`` (stimulation channels, inputs of the trial's pattern or motors) with the
    command an agent set last (``s``, one value per output; 0 after a reset), every
    ``control_period`` (s; None: the simulation's).

    Given the ``reference`` (a trajectory) and ``angle_sensor`` of the controller it stands in for,
    it records what that controller's view shows (``fesmj run``'s Rerun view and figures): ``q_d``
    beside the angle in the tracking plot, the ``error`` q_d - q (rad) and each output's command
    (``command_<output>``, in the control plot); these signals change nothing in the trial. Without
    them it records no signals."""

    name = "agent"
    kernel = agent_command_kernel
    _handles = ("reference_at",)  # the reference's bound call, set by bind (not state)
    plot_groups = {"q_d": "tracking"}

    def __init__(
        self,
        outputs: Sequence[str],
        control_period: float | None = None,
        units: str = "",
        reference: Trajectory | None = None,
        angle_sensor: str | None = None,
    ):
        self.outputs = tuple(str(o) for o in outputs)
        self.control_period = control_period
        self.units = units
        if (reference is None) != (angle_sensor is None):
            raise ParameterError(
                "agent-command angle_sensor", angle_sensor, "given with a reference, and only then"
            )
        self.reference, self.angle_sensor = reference, angle_sensor
        if reference is not None:
            self.signal_names = ("q_d", "error", *(f"command_{o}" for o in self.outputs))
            self.signal_units = {"q_d": "rad", "error": "rad"}
        self.p = [0.0]
        self.s = [0.0] * len(self.outputs)

    def bind(self, rig: Rig, period: float) -> None:
        if self.angle_sensor is not None:
            self.p[0] = float(rig.sensor_index(self.angle_sensor))
            bind_reference(self, period)
        super().bind(rig, period)

    def reset(self) -> None:
        super().reset()
        self.s[:] = [0.0] * len(self.outputs)

    def command(self, values: Sequence[float]) -> None:
        """Hold ``values`` (one per output, finite) from the next control step on."""
        self.s[:] = [float(v) for v in values]


def sense(sim: Simulation, n: int = 0) -> list[float]:
    """Advance ``sim`` by ``n`` physics steps and return the readings the controllers read at the
    step it stops at: the loops take that step's sensor sample and carry on from it at the next
    call (``Simulation.step(n, sense=True)``: no second ``mj_step1``, nothing to put back); at a
    step that is no sensor sample, :func:`peek_readings`. A copy: the loops reuse the list."""
    sim.step(n, sense=True)
    if sim.state.sensed:
        return sim.state.readings[:]
    return peek_readings(sim)


def _peek_plan(sim: Simulation) -> tuple[list, bool]:
    """What :func:`peek_readings` must put back after the measurement models run: the models that
    keep state, and whether any may draw from the random generator. A model with a kernel other
    than :class:`~fesmj.parts.sensors.GaussianNoise` computes what its kernel does, without the
    generator (:func:`~fesmj.parts.sensors.measurement_has_kernel`), and one with an empty ``s``
    keeps no state (an encoder's counts); anything else is put back. Worked out once per
    simulation (its plan never changes)."""
    plan = _PEEK.get(sim)
    if plan is None:
        fns = [fn for _, fn, _ in sim.plan.measurements]
        pure = [measurement_has_kernel(fn) and not isinstance(fn, GaussianNoise) for fn in fns]
        stateful = [
            fn for fn, p in zip(fns, pure, strict=True) if not (p and not getattr(fn, "s", ()))
        ]
        plan = _PEEK[sim] = (stateful, not all(pure))
    return plan


_PEEK: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def peek_readings(sim: Simulation) -> list[float]:
    """The sensor readings (measured, as the controllers read them) at the simulation's current
    step, with the trial unchanged (module docstring)."""
    mujoco.mj_step1(sim.model, sim.data)
    readings = sim.data.sensordata.tolist()
    measures = sim.plan.measurements
    if measures:
        stateful, draws = _peek_plan(sim)
        saved = [part_state(fn) for fn in stateful]
        drawn = sim.rng.bit_generator.state if draws else None
        for i, fn, src in measures:
            readings[i] = fn(readings[src], sim.rng)
        for fn, state in zip(stateful, saved, strict=True):
            restore_part(fn, state)
        if drawn is not None:
            sim.rng.bit_generator.state = drawn
    return readings
