"""fesmj.envs on Ray: a vector environment whose slices live on Ray actors steps as Gymnasium's
SyncVectorEnv of the same environments, step for step, through the episodes' ends; a local instance
of 2 CPUs (loopback only) that the environment starts and shuts down. 30-ms episodes."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import fesmj.envs as fe
from fesmj.envs.ray_vector import slices
from fesmj.errors import ParameterError

LEGS = ["subject1-rl", "subject2-ll", "subject3-rl"]
OPTIONS = dict(duration=0.03, control_period=0.01)


def test_slices_are_contiguous_and_balanced():
    assert slices(3, 2) == [range(0, 2), range(2, 3)]
    assert slices(64, 3) == [range(0, 22), range(22, 43), range(43, 64)]
    assert slices(2, 2) == [range(0, 1), range(1, 2)]


def test_a_backend_is_one_of_three():
    with pytest.raises(ParameterError, match="backend"):
        fe.make_vector("fesmj/LegTracking-v0", LEGS, backend="mpi")
    with pytest.raises(ParameterError, match="'ray' for actors"):
        fe.make_vector("fesmj/LegTracking-v0", LEGS, actors=2)


def test_the_ray_vector_environment_steps_as_the_sync_one():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    vec = fe.make_vector("fesmj/LegTracking-v0", LEGS, backend="ray", actors=2, **OPTIONS)
    ref = gymnasium.vector.SyncVectorEnv(
        [
            (lambda p=p, s=s: fe.FesEnv("fesmj/LegTracking-v0", participant=p, seed=s, **OPTIONS))
            for s, p in enumerate(LEGS)
        ],
        autoreset_mode=gymnasium.vector.AutoresetMode.NEXT_STEP,
    )
    try:
        assert isinstance(vec, fe.RayVectorEnv) and vec.slices == [range(0, 2), range(2, 3)]
        assert [n["NodeManagerAddress"] for n in ray.nodes()] == ["127.0.0.1"]  # loopback only
        assert vec.observation_space == ref.observation_space
        obs, info = vec.reset(seed=5)
        expected, expected_info = ref.reset(seed=5)
        assert np.array_equal(obs, expected) and np.array_equal(
            info["time_s"], expected_info["time_s"]
        )
        actions = np.array([[0.3], [0.6], [0.9]])
        for k in range(5):  # three steps end the 30 ms episodes; the fourth resets them
            got, want = vec.step(actions), ref.step(actions)
            for a, b in zip(got[:4], want[:4], strict=True):
                assert np.array_equal(a, b)
            assert np.array_equal(got[4]["time_s"], want[4]["time_s"])
            assert list(got[3]) == [k == 2] * 3
    finally:
        vec.close()
        ref.close()
    assert not ray.is_initialized()  # the local instance it started is shut down
