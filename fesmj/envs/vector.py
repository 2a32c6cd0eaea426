"""N simulations of one task stepped together per agent step (``gymnasium.vector.VectorEnv``).

:class:`FesVectorEnv` holds one :class:`~fesmj.envs.gym_env.FesEnv` per participant (or per seed)
in this process and, per agent step, advances each simulation by the agent period: one compiled
block call per simulation (:mod:`fesmj.engine.compiled`; each call copies the parts' state in and
out), N such calls in a row, not one fused call over N models. Batched observations, rewards and
flags follow Gymnasium's vector API with its ``NextStep`` autoreset (the step after an episode's
end resets that simulation and returns its first observation, reward 0).

Across processes and machines: :func:`fesmj.envs.backends.make_vector`.
``benchmarks/bench_envs.py`` measures what a step costs beside the bare ``mj_step`` of the same
model.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fesmj.envs.gym_env import FesEnv
from fesmj.errors import ParameterError


def reset_seeds(seed: int | Sequence[int] | None, n: int) -> list[int | None]:
    """Each of ``n`` environments' reset seed, as Gymnasium's vector environments give them: None
    for all (each its own), ``seed + i`` for an int, or one per environment."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int):
        return [seed + i for i in range(n)]
    return list(seed)


class FesVectorEnv(VectorEnv):
    """``task_id`` on each of ``participants`` (None entries: the scenario's first) with
    ``seeds`` (one per environment; default 0, 1, ...); ``options``: :class:`FesEnv`'s."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task_id: str,
        participants: Sequence[str | None],
        seeds: Sequence[int] | None = None,
        **options: Any,
    ):
        if not participants:
            raise ParameterError("participants", participants, "one or more participants")
        seeds = list(range(len(participants))) if seeds is None else list(seeds)
        if len(seeds) != len(participants):
            raise ParameterError("seeds", seeds, f"one seed per participant ({len(participants)})")
        self.envs = [
            FesEnv(task_id, participant=p, seed=s, **options)
            for p, s in zip(participants, seeds, strict=True)
        ]
        self.seeds = seeds
        self.num_envs = len(self.envs)
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        if any(e.action_space != first.action_space for e in self.envs):
            raise ParameterError("participants", list(participants), "one action space for all")
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self._ended = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        seeds = reset_seeds(seed, self.num_envs)
        observations, each = self.reset_each(seeds)
        return observations, self.merge_infos(each)

    def reset_each(self, seeds: Sequence[int | None]) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Reset every environment (with its seed, None: its own); the observations and each
        environment's info (:class:`~fesmj.envs.ray_vector.RayVectorEnv` merges slices of them)."""
        observations: list[np.ndarray] = []
        infos: list[dict[str, Any]] = []
        for env, s in zip(self.envs, seeds, strict=True):
            obs, info = env.reset(seed=s)
            observations.append(obs)
            infos.append(info)
        self._ended[:] = False
        return np.stack(observations), infos

    def step(self, actions):
        *batch, each = self.step_each(actions)
        return (*batch, self.merge_infos(each))

    def step_each(self, actions) -> tuple[Any, ...]:
        """One agent step of every environment (an ended one resets: ``NextStep`` autoreset):
        observations, rewards, terminated, truncated and each environment's info."""
        actions = np.asarray(actions, dtype=np.float64)
        obs = np.empty((self.num_envs, *self.single_observation_space.shape))  # type: ignore[misc]
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = []
        for i, env in enumerate(self.envs):
            if self._ended[i]:
                obs[i], info = env.reset()
            else:
                obs[i], rewards[i], terminated[i], truncated[i], info = env.step(actions[i])
            infos.append(info)
        self._ended = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    def merge_infos(self, each: Sequence[dict[str, Any]]) -> dict[str, Any]:
        """Gymnasium's batched info dict of one info per environment (``VectorEnv._add_info``'s;
        built at once when every info is the usual ``{"time_s": float}``: 8.3 us for 64
        environments where ``_add_info`` takes 60 us, thread CPU time)."""
        times = [info.get("time_s") for info in each if len(info) == 1]
        if len(times) == self.num_envs == len(each) and all(type(t) is float for t in times):
            return {"time_s": np.array(times), "_time_s": np.ones(self.num_envs, dtype=np.bool_)}
        infos: dict[str, Any] = {}
        for i, info in enumerate(each):
            infos = self._add_info(infos, info, i)
        return infos

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
