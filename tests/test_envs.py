"""fesmj.envs: each environment is the simulation. A task's own controller run through the
environment as a policy (``as_policy``) gives the record of ``run_trial`` of the scenario's spec bit
for bit on every rig; Gymnasium's ``check_env`` passes for every environment; a seed reproduces an
episode; bad actions, divergence and rendering give clear answers. Episodes are truncated to a
fraction of a second."""

from __future__ import annotations

import subprocess
import sys
import unittest
from dataclasses import replace

import gymnasium
import numpy as np
import pytest
from dm_env import test_utils as dm_env_test_utils
from gymnasium.utils.env_checker import check_env

import fesmj.envs as fe
from fesmj.envs.dm_env import load as load_dm
from fesmj.errors import ParameterError, SimulationDivergedError, UnknownNameError
from fesmj.experiment.trial import run_trial

PARTICIPANTS = {
    "LegTracking-v0": "subject1-rl",
    "LegFatigueTracking-v0": "subject2-ll",
    "ArmTracking-v0": "S2",
    "TricycleCadence-v0": "P1",
    "AsyncTracking-v0": "downey-tracking-a-l",
}


def run_episode(env, policy) -> list[np.ndarray]:
    obs, _ = env.reset()
    seen = [obs]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        seen.append(obs)
        done = terminated or truncated
    return seen


def differing(env, baseline) -> list[str]:
    """The columns of the baseline record (except the replaced controllers' own signals) that the
    environment's record does not reproduce bit for bit, and any column only the environment has."""
    u = env.unwrapped
    own = tuple(f"controller/{c['name']}/" for c in u.replaced)
    record = u.record()
    extra = [c for c in record.columns if c not in baseline.columns]
    return extra + [
        c
        for c in baseline.columns
        if not c.startswith(own) and not np.array_equal(baseline[c], record[c])
    ]


@pytest.mark.parametrize("env_id", sorted(PARTICIPANTS))
def test_the_task_controller_as_a_policy_gives_run_trials_record(env_id):
    env = gymnasium.make(
        f"fesmj/{env_id}", participant=PARTICIPANTS[env_id], duration=0.4, units=True
    )
    run_episode(env, fe.as_policy(None, env))
    baseline = run_trial(replace(env.unwrapped.baseline_spec, metrics=())).record
    assert env.unwrapped.record().n_rows() == baseline.n_rows() == 400
    assert differing(env, baseline) == []


def test_normalised_actions_reproduce_the_physics_and_the_commands_within_an_ulp():
    env = gymnasium.make("fesmj/LegTracking-v0", participant="subject1-rl", duration=0.3)
    run_episode(env, fe.as_policy(None, env))
    baseline = run_trial(replace(env.unwrapped.baseline_spec, metrics=())).record
    command = "stim/quadriceps/command"
    assert [c for c in differing(env, baseline) if c != command] == []
    a, b = baseline[command], env.unwrapped.record()[command]
    assert np.all(np.abs(a - b) <= np.spacing(np.abs(a)))


@pytest.mark.parametrize("env_id", sorted(PARTICIPANTS))
def test_gymnasium_check_env_passes(env_id):
    env = fe.FesEnv(f"fesmj/{env_id}", participant=PARTICIPANTS[env_id], duration=0.05)
    check_env(env, skip_render_check=True)


def test_a_seed_reproduces_an_episode():
    env = gymnasium.make("fesmj/ArmTracking-v0", participant="S1", duration=0.2)
    episodes = []
    for _ in range(2):
        env.action_space.seed(7)
        obs, _ = env.reset(seed=3)
        seen = [obs]
        for _ in range(50):
            obs, reward, *_ = env.step(env.action_space.sample())
            seen += [obs, np.array([reward])]
        episodes.append(np.concatenate(seen))
    assert env.unwrapped.spec_of_trial.seed == 3
    assert np.array_equal(episodes[0], episodes[1])
    env.reset(seed=4)
    assert env.unwrapped.spec_of_trial.seed == 4


def test_the_agent_acts_at_the_stated_period_and_the_episode_is_the_protocols_duration():
    env = gymnasium.make("fesmj/LegTracking-v0", duration=0.05, control_period=0.01)
    obs, info = env.reset()
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(np.array([0.5]))
        steps += 1
        if terminated or truncated:
            break
    assert (steps, truncated, info["time_s"]) == (5, True, pytest.approx(0.05))
    delivered = env.unwrapped.record()["stim/quadriceps/delivered"]
    assert delivered.max() == pytest.approx(45.0)  # 0.5 of the 90 mA comfort limit
    full = gymnasium.make("fesmj/LegTracking-v0")
    assert full.unwrapped.spec_of_trial.duration == 30.0  # paper 002's protocol


def test_bad_actions_are_typed_errors():
    env = gymnasium.make("fesmj/ArmTracking-v0", duration=0.05)
    env.reset()
    for bad in (np.array([np.nan, 0.0]), np.zeros(3)):
        with pytest.raises(ParameterError, match="action"):
            env.step(bad)
    with pytest.raises(UnknownNameError, match="fesmj environment"):
        fe.FesEnv("fesmj/Nothing-v0")


def test_divergence_ends_the_episode_with_the_reason(monkeypatch):
    env = gymnasium.make("fesmj/LegTracking-v0", duration=0.05)
    env.reset()

    def diverge(n, progress=None, sense=False):
        raise SimulationDivergedError("non-finite knee velocity", 0.01, {})

    monkeypatch.setattr(env.unwrapped.sim, "step", diverge)
    _, reward, terminated, truncated, info = env.step(np.array([0.2]))
    assert (reward, terminated, truncated) == (0.0, True, False)
    assert "non-finite knee velocity" in info["diverged"]


def test_rgb_frames_or_a_typed_error_naming_the_gl_backend():
    env = gymnasium.make("fesmj/LegTracking-v0", duration=0.05, render_mode="rgb_array")
    env.reset()
    try:
        frame = env.render()
    except ParameterError as exc:
        assert "MUJOCO_GL" in str(exc)
    else:
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.any()
    env.close()


def test_gymnasium_make_finds_the_environments_from_gymnasium_alone():
    code = (
        "import gymnasium; env = gymnasium.make('fesmj.envs:fesmj/ArmTracking-v0', duration=0.01);"
        "print(env.reset()[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(9,)"


# ---------------------------------------------------------------- dm_control
class TestDmControlEnvironment(dm_env_test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own checks (reset, steps, a longer random action sequence against the specs)."""

    def make_object_under_test(self):
        return load_dm("ArmTracking-v0", participant="S1", duration=0.1, control_period=0.005)


def test_dm_control_environment_is_the_gymnasium_one_on_the_same_actions():
    dm = load_dm("LegTracking-v0", participant="subject1-rl", duration=0.05, control_period=0.01)
    gym_env = gymnasium.make(
        "fesmj/LegTracking-v0", participant="subject1-rl", duration=0.05, control_period=0.01
    )
    first, (obs, _) = dm.reset(), gym_env.reset()
    assert np.array_equal(np.concatenate(list(first.observation.values())), obs)
    for a in (0.2, 0.5, 0.4, 0.9, 0.0):
        step = dm.step(np.array([a]))
        obs, reward, _, truncated, _ = gym_env.step(np.array([a]))
        assert np.array_equal(np.concatenate(list(step.observation.values())), obs)
        assert step.reward == reward
    assert step.last() and truncated
    assert dm.physics.sim.record()["stim/quadriceps/delivered"].max() == 81.0


# ---------------------------------------------------------------- vector environment
def test_the_vector_environment_steps_each_simulation_as_its_own_environment():
    legs = ["subject1-rl", "subject2-ll", "subject3-rl"]
    options = dict(duration=0.03, control_period=0.01)
    vec = fe.FesVectorEnv("fesmj/LegTracking-v0", legs, seeds=[0, 0, 0], **options)
    ref = gymnasium.vector.SyncVectorEnv(
        [(lambda p=p: fe.FesEnv("fesmj/LegTracking-v0", participant=p, **options)) for p in legs],
        autoreset_mode=gymnasium.vector.AutoresetMode.NEXT_STEP,
    )
    obs, _ = vec.reset()
    expected, _ = ref.reset()
    assert obs.shape == (3, 9) and np.array_equal(obs, expected)
    actions = np.array([[0.3], [0.6], [0.9]])
    for k in range(4):  # three steps end the 30 ms episodes; the fourth resets them
        got = vec.step(actions)
        want = ref.step(actions)
        for a, b in zip(got[:4], want[:4], strict=True):
            assert np.array_equal(a, b)
        assert list(got[3]) == [k == 2] * 3
    assert np.all(got[0][:, 0] == 0.0)  # the fourth step is each episode's reset
    vec.close()
    ref.close()


def test_an_episode_streams_to_rerun_with_fesmj_runs_view(tmp_path):
    from fesmj.view.rerun_sink import RerunSink

    env = gymnasium.make("fesmj/LegTracking-v0", duration=0.3, control_period=0.01)
    env.reset()
    env.unwrapped.stream(RerunSink("save", tmp_path / "episode.rrd"))
    for _ in range(30):
        env.step(np.array([0.5]))
    env.reset()  # closes the episode's sink
    assert (tmp_path / "episode.rrd").stat().st_size > 10_000
    env.close()


def test_the_agent_can_take_the_tricycles_motors_with_their_controller_as_the_baseline():
    env = gymnasium.make(
        "fesmj/TricycleCadence-v0", participant="P2", duration=0.2, units=True, motors=True
    )
    u = env.unwrapped
    assert u.outputs == ("u_h_left", "u_h_right", "motor_left", "motor_right")
    assert list(u.action_space.low[2:]) == list(-u.action_space.high[2:])
    run_episode(env, fe.as_policy(None, env))
    baseline = run_trial(replace(u.baseline_spec, metrics=())).record
    assert differing(env, baseline) == []
    assert np.abs(u.record()["motor/motor_left/command"]).max() > 0.0


def test_the_vector_environment_across_processes_gives_the_same_steps():
    legs = ["subject1-rl", "subject2-ll"]
    options = dict(duration=0.02, control_period=0.01)
    local = fe.make_vector("fesmj/LegTracking-v0", legs, **options)
    apart = fe.make_vector("fesmj/LegTracking-v0", legs, processes=True, **options)
    try:
        assert np.array_equal(local.reset()[0], apart.reset()[0])
        for a in (0.3, 0.8):
            got, want = apart.step(np.full((2, 1), a)), local.step(np.full((2, 1), a))
            for x, y in zip(got[:4], want[:4], strict=True):
                assert np.array_equal(x, y)
    finally:
        apart.close()
        local.close()
