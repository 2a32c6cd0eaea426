"""Any fesmj controller as a policy of an environment, so baselines and learned agents share one
interface: ``policy(observation) -> action``.

:func:`as_policy` binds the controllers (a :class:`~fesmj.parts.controller.Controller`, several, or
None for the ones the environment's task replaced, built from the scenario's spec) to the
environment's rig at the agent's control period, reads the time and the sensor readings from the
observation (float64, so bit for bit what a controller in the trial reads) and returns the
normalised action that asks for exactly the controllers' commands. Run through the environment, a
controller therefore gives the record of ``run_trial`` of the scenario's spec
(``tests/test_envs.py`` checks it bit for bit on every rig).

The binding needs the environment's rig, outputs and limits, so ``as_policy(controller, env)``
binds at once; ``as_policy(controller, env.spec)`` (Gymnasium's ``EnvSpec``, or an id such as
``"fesmj/LegTracking-v0"``) binds at the first call, to an environment ``gymnasium.make`` builds
from the spec in the process where the policy runs (so the unbound policy pickles: a worker builds
its own); ``as_policy(controller)`` waits for :meth:`ControllerPolicy.bind`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.envs.registration import EnvSpec

from fesmj.errors import ParameterError
from fesmj.experiment import registry
from fesmj.parts.controller import Controller, ControlStack


class ControllerPolicy:
    """``policy(observation) -> action`` computing fesmj controllers' laws; resets them at t = 0.
    ``env``: an environment (bound now), its spec or id (bound at the first call) or None (bound by
    :meth:`bind`)."""

    def __init__(self, controllers: Any, env: Any = None):
        self.controllers = controllers
        self.env: Any = None
        self.spec = env if isinstance(env, str | EnvSpec) else None
        if env is not None and self.spec is None:
            self.bind(env)

    def bind(self, env: Any) -> ControllerPolicy:
        """Bind the controllers to ``env``'s rig at its agent period; returns the policy."""
        self.env = env.unwrapped
        controllers = self.controllers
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
        return self

    def _bind_lazily(self) -> None:
        if self.spec is None:
            raise ParameterError(
                "env",
                None,
                "an environment or its spec to bind the controllers to: as_policy(controller, "
                "env), as_policy(controller, env.spec), or policy.bind(env) before the first call",
            )
        self.bind(gymnasium.make(self.spec))

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        if self.env is None:
            self._bind_lazily()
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
    controller: Controller | Sequence[Controller] | Mapping[str, Controller] | None,
    env: Any = None,
) -> ControllerPolicy:
    """``controller`` (None: the task's own, from the scenario) as a policy of ``env`` (an
    environment; its spec or id: bound at the first call; None: bound by ``policy.bind(env)``)."""
    return ControllerPolicy(controller, env)
