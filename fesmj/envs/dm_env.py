"""The same tasks as dm_control environments: ``dm_control.rl.control.Environment`` with a
:class:`FesPhysics` (a ``control.Physics`` whose ``step`` runs fesmj's step, the FES pipeline and
the compiled loop, on the task's trial) and a :class:`FesTask` (``control.Task``: action, reward
and observation of :mod:`fesmj.envs.gym_env`), with ``dm_env`` specs::

    from fesmj.envs.dm_env import load
    env = load("LegTracking-v0", participant="subject1-rl", duration=2.0)
    step = env.reset()
    step = env.step(np.array([0.4]))     # step.observation: time, readings, reference
                                         # (and fatigue, with observe_fatigue=True)

One environment step is one agent period (the task's control period); the episode ends at the
protocol's duration (``time_limit``). A diverging simulation raises ``control.PhysicsError`` with
fesmj's message, as dm_control's own physics does.
"""

from __future__ import annotations

import collections
from typing import Any

import gymnasium as gym
import numpy as np
from dm_control.rl import control
from dm_env import specs

from fesmj.envs.agent import sense
from fesmj.envs.gym_env import FesEnv
from fesmj.errors import FesmjError


class FesPhysics(control.Physics):
    """A fesmj trial as dm_control physics: ``step(n)`` advances ``n`` physics steps of the trial
    (:meth:`fesmj.engine.simulation.Simulation.step`)."""

    def __init__(self, env: FesEnv):
        self.env = env

    @property
    def sim(self):
        return self.env._sim  # the environment's own reference: its kept arrays stay valid

    def step(self, n_sub_steps: int = 1) -> None:
        try:
            self.env._readings = sense(self.sim, int(n_sub_steps))
        except FesmjError as exc:
            raise control.PhysicsError(str(exc)) from exc

    def time(self) -> float:
        return self.sim.time

    def timestep(self) -> float:
        return self.sim.timestep

    def reset(self) -> None:
        self.sim.reset()
        self.env._readings = sense(self.sim)

    def after_reset(self) -> None:
        pass

    def render(self, height: int = 240, width: int = 320) -> np.ndarray:
        """An RGB frame (``mujoco.Renderer``; ``MUJOCO_GL=egl`` or ``osmesa`` headless)."""
        from fesmj.envs.render import Renderer

        renderer = Renderer(self.sim.model, height, width)
        try:
            return renderer.render(self.sim.data)
        finally:
            renderer.close()


class FesTask(control.Task):
    """The task's action (normalised stimulation per output), observation and reward."""

    def __init__(self, env: FesEnv):
        self.env = env
        self._fraction = np.zeros(len(env.outputs))

    def initialize_episode(self, physics: FesPhysics) -> None:
        self._fraction = np.zeros(len(self.env.outputs))

    def before_step(self, action: Any, physics: FesPhysics) -> None:
        commands = self.env.commands(action)
        self.env.hold(commands.tolist())
        self._fraction = commands / self.env.limits

    def action_spec(self, physics: FesPhysics) -> specs.BoundedArray:
        space = self.env.action_space
        assert isinstance(space, gym.spaces.Box)
        return specs.BoundedArray(
            space.shape, np.float64, space.low, space.high, name="stimulation"
        )

    def observation_spec(self, physics: FesPhysics) -> collections.OrderedDict:
        n = len(self.env.sim.rig.sensor_names)
        refs = 2 * (1 + len(self.env.lookahead))
        out = collections.OrderedDict(
            time=specs.Array((1,), np.float64, name="time"),
            readings=specs.Array((n,), np.float64, name="readings"),
            reference=specs.Array((refs,), np.float64, name="reference"),
        )
        if self.env.hidden is not None:
            shape = (len(self.env.hidden.names),)
            out["fatigue"] = specs.Array(shape, np.float64, name="fatigue")
        return out

    def get_observation(self, physics: FesPhysics) -> collections.OrderedDict:
        obs = self.env._observation()
        n = len(self.env.sim.rig.sensor_names)
        refs = 1 + n + 2 * (1 + len(self.env.lookahead))
        out = collections.OrderedDict(
            time=obs[:1], readings=obs[1 : 1 + n], reference=obs[1 + n : refs]
        )
        if self.env.hidden is not None:
            out["fatigue"] = obs[refs:]
        return out

    def get_reward(self, physics: FesPhysics) -> float:
        return self.env.reward(self.env._observation(), self._fraction)


def load(task_id: str, **options: Any) -> control.Environment:
    """The dm_control environment of ``task_id`` (``"LegTracking-v0"`` or
    ``"fesmj/LegTracking-v0"``; ``options`` as :class:`~fesmj.envs.gym_env.FesEnv`'s)."""
    env = FesEnv(task_id if task_id.startswith("fesmj/") else f"fesmj/{task_id}", **options)
    env.reset()
    return control.Environment(
        FesPhysics(env),
        FesTask(env),
        time_limit=env.spec_of_trial.duration,
        n_sub_steps=env.every,
    )
