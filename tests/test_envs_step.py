"""fesmj.envs' per-step Python in float math: the action's commands, the reward and the observation
are what the numpy formulas of the module docstring give, the observation is a new array each step,
and the vector environment's batched info is Gymnasium's ``_add_info`` result. Episodes of 0.1 s."""

from __future__ import annotations

import math

import numpy as np

import fesmj.envs as fe


def _env(**kw) -> fe.FesEnv:
    return fe.FesEnv("fesmj/ArmTracking-v0", duration=0.1, control_period=0.01, **kw)


def test_commands_and_reward_are_the_numpy_formulas_bit_for_bit():
    env = _env()
    env.reset(seed=0)
    actions = np.random.default_rng(3).uniform(0.0, 1.0, (5, len(env.outputs)))
    for action in actions:
        commands = env.commands(action)
        assert np.array_equal(commands, np.asarray(action) * env.scale)
        obs, reward, *_ = env.step(action)
        fraction = commands / env.limits
        q_d = obs[1 + len(env.sim.rig.sensor_names)]
        error = q_d - obs[1 + env.angle]
        cost = math.fsum((fraction**2).tolist()) / len(fraction)
        expected = -((error / math.radians(10.0)) ** 2) - env.stimulation_cost * cost
        assert reward == expected
        # the mean is np.mean's up to the rounding of the sum
        assert math.isclose(cost, float(np.mean(fraction**2)), rel_tol=1e-15, abs_tol=1e-300)


def test_the_observation_is_a_new_array_of_time_readings_and_references():
    env = _env(observe_fatigue=True)
    first, _ = env.reset(seed=0)
    kept = first.copy()
    obs, *_ = env.step(env.action_space.sample())
    assert obs is not first and np.array_equal(first, kept)  # an agent may keep old ones
    assert obs.dtype == np.float64 and obs.shape == env.observation_space.shape
    k = env.sim.state.k
    row = np.array(env._rows[k])
    expected = np.concatenate([[k * env.sim.timestep], env._readings, row, env.hidden.values()])
    assert np.array_equal(obs, expected)
    first[:] = 0.0  # changing a returned observation changes nothing the env keeps
    assert np.array_equal(env._observation(), obs)


def test_the_vector_info_is_gymnasiums_add_info():
    vec = fe.FesVectorEnv("fesmj/LegTracking-v0", ["subject1-rl", "subject1-ll"], duration=0.1)
    vec.reset(seed=0)
    cases = [
        [{"time_s": 0.01}, {"time_s": 0.02}],  # the usual infos: built at once
        [{"time_s": 0.01, "diverged": "x"}, {"time_s": 0.02}],  # the general path
        [{"other": 1.0}, {"time_s": 0.02}],
        [{"time_s": 1}, {"time_s": 0.02}],
    ]
    for each in cases:
        slow: dict = {}
        for i, info in enumerate(each):
            slow = vec._add_info(slow, info, i)
        fast = vec.merge_infos(each)
        assert list(fast) == list(slow)
        for key in slow:
            assert fast[key].dtype == slow[key].dtype
            assert fast[key].tolist() == slow[key].tolist()
    vec.close()
