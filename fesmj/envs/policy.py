"""Any fesmj controller as a policy of an environment, so baselines and learned agents share one
interface: ``policy(observation) -> action``.

:func:`as_policy` binds the controllers (a :class:`~fesmj.parts.controller.Controller`, several, or
None for the ones the environment's task replaced, built from the scenario's spec) to the
environment's rig at the agent's control period, reads the time and the sensor readings from the
observation (float64, so bit for bit what a controller in the trial reads) and returns the
normalised action that asks for exactly the controllers' commands. Run through the environment, a
controller therefore gives the record of ``run_trial`` of the scenario's spec
(``tests/test_envs.py`` checks it bit for bit on every rig).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fesmj.errors import ParameterError
from fesmj.experiment import registry
from fesmj.parts.controller import Controller, ControlStack


class ControllerPolicy:
    """``policy(observation) -> action`` computing fesmj controllers' laws; resets them at t = 0."""

    def __init__(self, controllers: Any, env: Any):
        self.env = env.unwrapped
        if controllers is None:
            controllers = {
                c["name"]: registry.build({k: v for k, v in c.items() if k != "name"})
                for c in self.env.replaced
            }
        self.stack = ControlStack(controllers)
        sim = self.env.sim
        self.stack.bind(
            sim.rig, sim.timestep, self.env.period, sim.stimulator.units, list(self.env.outputs)
        )
        if any(e != self.env.every for e in self.stack.every):
            raise ParameterError(
                "control_period",
                [e * sim.timestep for e in self.stack.every],
                f"the environment's agent period ({self.env.period:g} s) for every controller",
            )
        self.n_readings = len(sim.rig.sensor_names)
        self._index = [
            list(self.env.outputs).index(o) for c in self.stack.controllers for o in c.outputs
        ]

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        t = float(observation[0])
        if t == 0.0:
            self.stack.reset()
        readings = [float(v) for v in observation[1 : 1 + self.n_readings]]
        commands = np.zeros(len(self.env.outputs))
        j = 0
        for c in self.stack.controllers:
            for v in c.compute(t, readings):
                commands[self._index[j]] = v
                j += 1
        return self.env.actions(commands)


def as_policy(
    controller: Controller | Sequence[Controller] | Mapping[str, Controller] | None, env: Any
) -> ControllerPolicy:
    """``controller`` (None: the task's own, from the scenario) as a policy of ``env``."""
    return ControllerPolicy(controller, env)
