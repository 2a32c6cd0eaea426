"""The vector environment of a task on one of three backends (:func:`make_vector`).

* ``"local"``: :class:`~fesmj.envs.vector.FesVectorEnv`, every simulation in this process.
* ``"process"``: Gymnasium's own ``AsyncVectorEnv`` of the same environments, one process per
  simulation (the compiled block loads from the on-disk cache in each).
* ``"ray"``: :class:`~fesmj.envs.ray_vector.RayVectorEnv`, each Ray actor holding a slice of the
  environments: when N exceeds the cores (a few actors of many environments each), or across the
  machines of a Ray cluster.

All three give the same batches step for step (``tests/test_envs.py``, ``tests/test_envs_ray.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode, VectorEnv

from fesmj.envs.gym_env import FesEnv
from fesmj.envs.ray_vector import RayVectorEnv
from fesmj.envs.vector import FesVectorEnv
from fesmj.errors import ParameterError

BACKENDS = ("local", "process", "ray")


def make_vector(
    task_id: str,
    participants: Sequence[str | None],
    seeds: Sequence[int] | None = None,
    processes: bool = False,
    backend: str | None = None,
    actors: int | None = None,
    address: str | None = None,
    **options: Any,
) -> VectorEnv:
    """The vector environment of ``task_id`` over ``participants`` (and ``seeds``) on ``backend``:
    ``"local"`` (this process, :class:`FesVectorEnv`; the default), ``"process"`` (one process per
    simulation, Gymnasium's ``AsyncVectorEnv``; also ``processes=True``) or ``"ray"`` (``actors``
    Ray actors each holding a slice, on this machine or the cluster at ``address``:
    :class:`~fesmj.envs.ray_vector.RayVectorEnv`)."""
    backend = backend or ("process" if processes else "local")
    if backend not in BACKENDS or (processes and backend != "process"):
        raise ParameterError("backend", backend, f"one of {BACKENDS} ('process' with processes)")
    if backend != "ray" and (actors is not None or address is not None):
        raise ParameterError("backend", backend, "'ray' for actors or address")
    if backend == "process" and "batched" in options:
        raise ParameterError(
            "batched",
            options["batched"],
            "only with backend 'local' or 'ray' (one simulation per process: nothing to batch)",
        )
    if backend == "ray":
        return RayVectorEnv(task_id, participants, seeds, actors, address, **options)
    if backend == "local":
        return FesVectorEnv(task_id, participants, seeds, **options)
    seeds = list(range(len(participants))) if seeds is None else list(seeds)

    def maker(p: str | None, s: int):
        return lambda: FesEnv(task_id, participant=p, seed=s, **options)

    return gym.vector.AsyncVectorEnv(
        [maker(p, s) for p, s in zip(participants, seeds, strict=True)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
