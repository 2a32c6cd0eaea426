"""Learning controllers: every rig and the papers' tasks as Gymnasium and dm_control environments
(README "Learning controllers"; the tasks: :mod:`fesmj.envs.tasks`; the interface:
:mod:`fesmj.envs.gym_env`).

Importing this package registers ``fesmj/<Task>-v0`` with Gymnasium (Gymnasium 1.x has no plugin
discovery: ``gymnasium.make("fesmj.envs:fesmj/LegTracking-v0")`` imports it from ``gymnasium``
alone).
"""

from __future__ import annotations

import gymnasium

from fesmj.envs.backends import make_vector
from fesmj.envs.gym_env import FesEnv
from fesmj.envs.policy import as_policy
from fesmj.envs.ray_vector import RayVectorEnv
from fesmj.envs.tasks import TASKS, Task
from fesmj.envs.vector import FesVectorEnv

__all__ = [
    "TASKS",
    "FesEnv",
    "FesVectorEnv",
    "RayVectorEnv",
    "Task",
    "as_policy",
    "make_vector",
    "register",
]


def register() -> None:
    """Register every task with Gymnasium as ``fesmj/<Task>-v0`` (idempotent)."""
    for env_id in TASKS:
        name = f"fesmj/{env_id}"
        if name not in gymnasium.registry:
            gymnasium.register(
                name,
                entry_point="fesmj.envs.gym_env:FesEnv",
                kwargs={"task_id": name},
                disable_env_checker=True,
            )


register()
