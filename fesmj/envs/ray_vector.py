"""N simulations of one task on Ray actors, as one ``gymnasium.vector.VectorEnv``: on the cores of
this machine (a local Ray instance) or on the machines of a Ray cluster.

:class:`RayVectorEnv` splits the N environments into ``actors`` contiguous slices (default: one per
CPU of the instance or cluster, at most N); each Ray actor holds one slice as a
:class:`~fesmj.envs.vector.FesVectorEnv` and steps it in its own process, so a machine's cores step
N environments in parallel with one round trip per actor and agent step, however many environments
an actor holds. The slices' results are concatenated in order, so the batch is the one
:class:`~fesmj.envs.vector.FesVectorEnv` (and Gymnasium's ``SyncVectorEnv``) gives for the same
environments, step for step (``tests/test_envs_ray.py``); autoreset is ``NextStep`` within each
slice.

Ray is reached through fesmj's Ray executor (:class:`~fesmj.experiment.executors.RayExecutor`):
without ``address`` it starts a local instance of ``actors`` CPUs whose servers listen on
127.0.0.1 only, without a dashboard; ``address`` (``"auto"``, ``"HEAD:6379"``) joins a running
cluster; a Ray already initialised in this process is used as it is. The actors see this process's
``FESMJ_*`` variables (``FESMJ_LOOP``, ``FESMJ_COMPILED_CACHE``); each loads the compiled loop from
the on-disk cache. :meth:`RayVectorEnv.close` ends the actors, and the local instance if this
environment started it. ``pip install 'fesmj[ray]'``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fesmj.envs.vector import FesVectorEnv, environment_seeds, reset_seeds
from fesmj.errors import ParameterError
from fesmj.experiment.executors import RayExecutor, fesmj_environment


class EnvSlice:
    """The environments of one Ray actor: a :class:`FesVectorEnv` of ``participants`` and
    ``seeds`` (Ray's actor class is ``ray.remote(EnvSlice)``)."""

    def __init__(self, task_id: str, participants: list, seeds: list[int], options: dict):
        self.envs = FesVectorEnv(task_id, participants, seeds, **options)

    def spaces(self) -> tuple[Any, Any]:
        return self.envs.single_observation_space, self.envs.single_action_space

    def reset(self, seeds: list[int | None]) -> tuple[np.ndarray, list[dict[str, Any]]]:
        return self.envs.reset_each(seeds)

    def step(self, actions: np.ndarray) -> tuple[Any, ...]:
        return self.envs.step_each(actions)

    def close(self) -> None:
        self.envs.close()


def slices(n: int, parts: int) -> list[range]:
    """``n`` environment indices in ``parts`` contiguous slices whose sizes differ by at most
    one."""
    size, extra = divmod(n, parts)
    bounds = np.cumsum([0] + [size + (i < extra) for i in range(parts)])
    return [range(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


class RayVectorEnv(VectorEnv):
    """``task_id`` on each of ``participants`` (None entries: the scenario's first) with ``seeds``
    (default 0, 1, ...), on ``actors`` Ray actors (None: one per CPU, at most N) of the local
    instance or of the cluster at ``address`` (module docstring); ``options``: :class:`FesEnv`'s."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task_id: str,
        participants: Sequence[str | None],
        seeds: Sequence[int] | None = None,
        actors: int | None = None,
        address: str | None = None,
        **options: Any,
    ):
        n = len(participants)
        seeds = [int(s) for s in environment_seeds(participants, seeds)]
        if actors is not None and (isinstance(actors, bool) or not 1 <= actors <= n):
            raise ParameterError("actors", actors, f"a whole number in [1, {n}] (the environments)")
        self.executor = RayExecutor(workers=actors, address=address)
        ray, cpus = self.executor.ray, self.executor.cpus()
        count = actors or min(n, cpus)
        self.slices = slices(n, count)
        remote = ray.remote(EnvSlice).options(  # a share of a CPU each when there are fewer CPUs
            num_cpus=min(1.0, cpus / count), runtime_env={"env_vars": fesmj_environment()}
        )
        self.actors = [
            remote.remote(task_id, [participants[i] for i in s], [seeds[i] for i in s], options)
            for s in self.slices
        ]
        self.num_envs = n
        spaces = ray.get([a.spaces.remote() for a in self.actors])
        self.single_observation_space, self.single_action_space = spaces[0]
        if any(space != spaces[0] for space in spaces):
            raise ParameterError("participants", list(participants), "one action space for all")
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        seeds = reset_seeds(seed, self.num_envs)
        parts = self.executor.ray.get(
            [
                a.reset.remote([seeds[i] for i in s])
                for a, s in zip(self.actors, self.slices, strict=True)
            ]
        )
        observations = np.concatenate([obs for obs, _ in parts])
        return observations, self._merge([info for _, infos in parts for info in infos])

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64)
        parts = self.executor.ray.get(
            [
                a.step.remote(actions[s.start : s.stop])
                for a, s in zip(self.actors, self.slices, strict=True)
            ]
        )
        batch = [np.concatenate([p[j] for p in parts]) for j in range(4)]
        return (*batch, self._merge([info for p in parts for info in p[4]]))

    def _merge(self, each: list[dict[str, Any]]) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for i, info in enumerate(each):
            infos = self._add_info(infos, info, i)
        return infos

    def close_extras(self, **kwargs: Any) -> None:
        ray = self.executor.ray
        try:
            ray.get([a.close.remote() for a in self.actors])
        finally:
            for a in self.actors:
                ray.kill(a)
            self.actors = []
            if self.executor.started:
                ray.shutdown()
