"""N simulations of one task stepped together per agent step (``gymnasium.vector.VectorEnv``).

:class:`FesVectorEnv` holds one :class:`~fesmj.envs.gym_env.FesEnv` per participant (or per seed)
in this process and, per agent step, advances every simulation by the agent period in **one
compiled call** (:class:`fesmj.engine.batch.Batch`: each simulation's block in turn, its command
written in and its readings copied out, the parts' state kept in arrays between calls), with the
observations and rewards computed for all of them at once in numpy, the same numbers as
:meth:`FesEnv.step <fesmj.envs.gym_env.FesEnv.step>` gives (tested bit for bit). A simulation the
batch cannot take at a step (a chunk's end inside it, a pending event, a sink) and every
simulation of a vector whose parts cannot share one compiled structure, or that observes fatigue,
steps through its own :class:`FesEnv`. Batched observations, rewards and flags follow Gymnasium's
vector API with its ``NextStep`` autoreset (the step after an episode's end resets that simulation
and returns its first observation, reward 0).

Between steps a simulation's parts are brought up to date when read through ``env.sim`` (or the
simulation's ``record``, ``snapshot``, ``value``, ``parts``): a reference to a part kept from
before may show the state of an earlier step.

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

from fesmj.engine.batch import Batch, batch_blocker
from fesmj.envs.batch_observe import observe
from fesmj.envs.gym_env import ERROR_SCALE, FesEnv
from fesmj.errors import ParameterError


def reset_seeds(seed: int | Sequence[int] | None, n: int) -> list[int | None]:
    """Each of ``n`` environments' reset seed, as Gymnasium's vector environments give them: None
    for all (each its own), ``seed + i`` for an int, or one per environment."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int):
        return [seed + i for i in range(n)]
    return list(seed)


def environment_seeds(participants: Sequence[Any], seeds: Sequence[int] | None) -> list:
    """Each environment's seed (None: 0, 1, ...), or a :class:`~fesmj.errors.ParameterError` for
    no participants or a number of seeds other than theirs."""
    if not participants:
        raise ParameterError("participants", participants, "one or more participants")
    seeds = list(range(len(participants))) if seeds is None else list(seeds)
    if len(seeds) != len(participants):
        raise ParameterError("seeds", seeds, f"one seed per participant ({len(participants)})")
    return seeds


class FesVectorEnv(VectorEnv):
    """``task_id`` on each of ``participants`` (None entries: the scenario's first) with
    ``seeds`` (one per environment; default 0, 1, ...); ``batched=False`` steps every environment
    through its own :class:`FesEnv` (what the batch must equal); ``options``: :class:`FesEnv`'s."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task_id: str,
        participants: Sequence[str | None],
        seeds: Sequence[int] | None = None,
        batched: bool = True,
        **options: Any,
    ):
        self.batched = bool(batched)
        seeds = environment_seeds(participants, seeds)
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
        self.batch: Batch | None = None
        self._batch_for()

    def _batch_for(self) -> None:
        """The batch of the current simulations (a reset with a new seed builds a new one), or
        None where they cannot share one (``why_not_batched`` says why)."""
        sims = [e._sim for e in self.envs]
        if self.batch is not None and all(
            a is b for a, b in zip(self.batch.sims, sims, strict=True)
        ):
            return
        self.batch = None
        self.why_not_batched = (
            "batched=False"
            if not self.batched
            else "the environments observe the muscles' fatigue"
            if any(e.hidden is not None for e in self.envs)
            else "the episodes differ in length"
            if len({(e.end, e.every) for e in self.envs}) > 1
            else batch_blocker(sims)
        )
        if self.why_not_batched is not None:
            return
        self.batch = Batch(sims, [e.agent.s for e in self.envs])
        envs = self.envs
        self._scale = np.array([e.scale for e in envs])
        self._limits = np.array([e.limits for e in envs])
        self._every = np.array([e.every for e in envs], dtype=np.int64)
        self._end = np.array([e.end for e in envs], dtype=np.int64)
        self._weights = np.array([e.stimulation_cost for e in envs])
        self._fresh = np.zeros(self.num_envs, dtype=bool)  # READ holds env i's last readings
        self._table = np.array([[e._rows[k] for k in sorted(e._rows)] for e in envs])
        self._observe_batch = observe()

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
        self._batch_for()
        if self.batch is not None:
            self._fresh[:] = False  # each environment observed its reset itself
        return np.stack(observations), infos

    def step(self, actions):
        *batch, each = self.step_each(actions)
        return (*batch, self.merge_infos(each))

    def step_each(self, actions) -> tuple[Any, ...]:
        """One agent step of every environment (an ended one resets: ``NextStep`` autoreset):
        observations, rewards, terminated, truncated and each environment's info. The batch
        steps what it can in one compiled call (module docstring); the rest, and every step of a
        vector without a batch, go through each environment's own step."""
        actions = np.asarray(actions, dtype=np.float64)
        n = self.num_envs
        obs = np.empty((n, *self.single_observation_space.shape))  # type: ignore[misc]
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [{}] * n
        batched = self._step_batched(actions, obs, rewards, terminated, truncated, infos)
        for i in np.flatnonzero(~batched).tolist():
            env = self.envs[i]
            if self._ended[i]:
                obs[i], infos[i] = env.reset()
            else:
                if self.batch is not None and self._fresh[i]:  # the readings it observed last
                    env._readings = self.batch.READ[i].tolist()
                obs[i], rewards[i], terminated[i], truncated[i], infos[i] = env.step(actions[i])
            if self.batch is not None:
                self._fresh[i] = False
        self._ended = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    def _step_batched(self, actions, obs, rewards, terminated, truncated, infos) -> np.ndarray:
        """The environments the batch can step this time, stepped in one compiled call, their
        observations, rewards, truncations and infos filled in by another
        (:mod:`fesmj.envs.batch_observe`: :meth:`FesEnv.step`'s numbers); a failure gets the
        observation at the failing step with the readings observed last, reward 0, terminated
        and ``info["diverged"]``, as from :meth:`FesEnv.step`. Returns which were stepped."""
        batch, n = self.batch, self.num_envs
        shape = (n, *self.single_action_space.shape)  # type: ignore[misc]
        if batch is None or actions.shape != shape or not np.isfinite(actions).all():
            return np.zeros(n, dtype=bool)  # FesEnv.step names an action at fault
        running = ~self._ended
        for i in np.flatnonzero(running & ~batch.held).tolist():
            batch.claim(i)
        before = batch.READ.copy()
        commands = actions.reshape(n, -1) * self._scale  # FesEnv._commands' products
        failed = batch.step(np.minimum(self._every, self._end - batch.K), commands, running)
        status = batch.STATUS
        self._observe_batch(
            status,
            batch.K,
            batch.READ,
            self._table,
            self._every,
            self._end,
            batch.dt,
            commands,
            self._limits,
            self._weights,
            self.envs[0].angle,
            ERROR_SCALE,
            obs,
            rewards,
            truncated,
        )
        stepped = status > 0
        ok = (status == 1) | (status == 2)
        times = (batch.K * batch.dt).tolist()
        for i in np.flatnonzero(ok).tolist():
            infos[i] = {"time_s": times[i]}
        for i, exc in failed.items():
            env = self.envs[i]
            if self._fresh[i]:
                env._readings = before[i].tolist()
            obs[i], terminated[i] = env._observation(), True
            infos[i] = {"diverged": str(exc), "time_s": env._sim.time}
        self._fresh[ok] = True
        return stepped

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
