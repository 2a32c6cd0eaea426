"""fesmj.envs options: the hidden fatigue state in the observation (``observe_fatigue``), a
controller as a policy bound without the environment object, and an episode streamed to Rerun with
``fesmj run``'s view. Episodes are a fraction of a second."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings
from dataclasses import replace

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from rerun.chunk import RrdReader

import fesmj.envs as fe
from fesmj.envs.dm_env import load as load_dm
from fesmj.envs.hidden import _variables
from fesmj.errors import ParameterError
from fesmj.experiment.trial import run_trial
from fesmj.parts.muscle import NoFatigue, PulseFatigue, RienerFatigue
from tests.test_envs import differing


def fatigue_seen(env, action: float) -> dict[int, np.ndarray]:
    """The fatigue part of the observation after every agent step (by step index), at ``action``
    on every output."""
    u = env.unwrapped
    n = len(u.hidden.names)
    obs, _ = env.reset()
    seen = {0: obs[-n:]}
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(np.full(env.action_space.shape, action))
        seen[u.sim.state.k] = obs[-n:]
        done = terminated or truncated
    return seen


def test_the_observation_has_no_hidden_state_by_default():
    env = fe.FesEnv("fesmj/LegFatigueTracking-v0", participant="subject2-ll", duration=0.02)
    assert env.hidden is None and env.observation_space.shape == (9,)
    assert not [n for n in env.observation_names if n.startswith("muscle/")]
    assert (
        env.observation_names[:3]
        == ["time_s", *(f"sensor/{n}" for n in env.sim.rig.sensor_names)][:3]
    )


def test_each_fatigue_stage_gives_its_fitness_variables():
    riener, none, pulse = (
        RienerFatigue(43.3, 183.0, 0.125, initial=0.8),
        NoFatigue(),
        PulseFatigue(700.0, 183.0, 0.125, units=3),
    )
    assert [n for n, _ in _variables(riener)] == ["phi"] == [n for n, _ in _variables(none)]
    assert [n for n, _ in _variables(pulse)] == ["phi", "phi_0", "phi_1", "phi_2"]
    assert [riener.s[r] if isinstance(r, int) else r(riener) for _, r in _variables(riener)] == [
        0.8
    ]
    assert _variables(none)[0][1](none) == 1.0


def test_leg_fatigue_observes_the_quadriceps_fitness_as_the_record_has_it():
    env = gymnasium.make(
        "fesmj/LegFatigueTracking-v0",
        participant="subject2-ll",
        duration=0.3,
        control_period=0.01,
        observe_fatigue=True,
    )
    u = env.unwrapped
    names = u.hidden.names
    assert (
        names[0] == "muscle/quadriceps/fatigue/phi" and u.observation_names[-len(names) :] == names
    )
    assert env.observation_space.shape == (len(u.observation_names),)
    seen = fatigue_seen(env, 0.9)
    phi = u.record()["muscle/quadriceps/fatigue"]  # row k: after step k's pulses (hidden.py)
    assert all(seen[k][0] == phi[k - 1] for k in seen if 0 < k <= len(phi))
    assert seen[0][0] == 1.0 and seen[max(seen)][0] < 0.999  # the muscle tires at 0.9 of the limit
    check_env(fe.FesEnv("fesmj/LegFatigueTracking-v0", duration=0.05, observe_fatigue=True))


def test_a_rig_of_six_muscles_observes_each_muscles_fatigue():
    env = gymnasium.make(
        "fesmj/TricycleCadence-v0",
        participant="P1",
        duration=0.2,
        control_period=0.01,
        observe_fatigue=True,
    )
    u = env.unwrapped
    phis = [i for i, n in enumerate(u.hidden.names) if n.endswith("/fatigue/phi")]
    muscles = [u.hidden.names[i].split("/")[1] for i in phis]
    assert muscles == [m.name for m in u.sim.muscles] and len(muscles) == 6
    seen = fatigue_seen(env, 1.0)
    record = u.record()
    for i, m in zip(phis, muscles, strict=True):
        column = record[f"muscle/{m}/fatigue"]
        assert all(seen[k][i] == column[k - 1] for k in seen if 0 < k <= len(column)), m
    assert min(seen[max(seen)][phis]) < 1.0
    check_env(fe.FesEnv("fesmj/TricycleCadence-v0", duration=0.05, observe_fatigue=True))


def test_the_dm_control_environment_observes_the_same_fatigue():
    options = dict(participant="S1", duration=0.05, control_period=0.01, observe_fatigue=True)
    dm = load_dm("ArmTracking-v0", **options)
    gym_env = fe.FesEnv("fesmj/ArmTracking-v0", **options)
    dm.reset(), gym_env.reset()
    assert list(dm.observation_spec()) == ["time", "readings", "reference", "fatigue"]
    for _ in range(3):
        step = dm.step(np.array([0.7, 0.2]))
        obs = gym_env.step(np.array([0.7, 0.2]))[0]
        assert np.array_equal(np.concatenate(list(step.observation.values())), obs)
    assert step.observation["fatigue"].shape == (len(gym_env.hidden.names),)


# ---------------------------------------------------------------- a policy bound without the env
def run_with(env, policy) -> None:
    obs, _ = env.reset()
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        done = terminated or truncated


def test_a_policy_bound_from_the_environments_spec_gives_run_trials_record():
    env = gymnasium.make(
        "fesmj/LegTracking-v0", participant="subject2-ll", duration=0.2, units=True
    )
    policy = pickle.loads(pickle.dumps(fe.as_policy(None, env.spec)))  # unbound: it pickles
    assert policy.env is None
    run_with(env, policy)
    assert policy.env is not env.unwrapped  # bound at the first call to its own copy of the env
    baseline = run_trial(replace(env.unwrapped.baseline_spec, metrics=())).record
    assert env.unwrapped.record().n_rows() == baseline.n_rows() == 200
    assert differing(env, baseline) == []


def test_a_policy_without_an_environment_binds_when_told_and_not_before():
    env = gymnasium.make("fesmj/ArmTracking-v0", participant="S1", duration=0.1, units=True)
    obs, _ = env.reset()
    unbound = fe.as_policy(None)
    with pytest.raises(ParameterError, match="env"):
        unbound(obs)
    assert unbound.bind(env) is unbound
    bound = fe.as_policy(None, env)
    for _ in range(20):
        action = unbound(obs)
        assert np.array_equal(action, bound(obs))
        obs = env.step(action)[0]


# ---------------------------------------------------------------- the Rerun view of an episode
def view_of(path) -> tuple[list[str], list[tuple[str, ...]]]:
    """The entity paths of an ``.rrd``'s recording and its blueprint's views (kind, title, origin;
    the views' ids are random)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(str(path))
        entities = sorted({c.entity_path for c in reader.stream()})
        views = []
        for chunk in reader.stream(store=reader.blueprints()[0]):
            batch = chunk.to_record_batch().to_pydict()
            fields = {k.split(":")[-1]: v for k, v in batch.items()}
            if "class_identifier" in fields:
                views += [
                    (kind[0], name[0], origin[0])
                    for kind, name, origin in zip(
                        fields["class_identifier"],
                        fields["display_name"],
                        fields["space_origin"],
                        strict=True,
                    )
                ]
    return entities, sorted(views)


def test_an_episode_streams_with_the_view_of_fesmj_run(tmp_path):
    cli = [sys.executable, "-m", "fesmj", "run", "leg-tracking", "--participant", "subject1-rl"]
    options = ["--duration", "0.3", "--executor", "serial", "--rerun", "save", "--no-figures"]
    subprocess.run([*cli, *options, "--out", str(tmp_path)], check=True, capture_output=True)
    ran = view_of(next((tmp_path / "leg-tracking" / "latest").glob("*.rrd")))
    env = gymnasium.make(
        "fesmj/LegTracking-v0", participant="subject1-rl", duration=0.3, units=True
    )
    policy = fe.as_policy(None, env)
    obs, _ = env.reset()
    assert not [c for c in env.unwrapped.sim.recorder.names if c.startswith("controller/agent/")]
    env.unwrapped.stream("save", str(tmp_path / "episode.rrd"))  # until the next reset
    assert env.unwrapped.view_signals  # turned on: the trial rebuilt before its first step
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        done = terminated or truncated
    env.close()
    record = env.unwrapped.record()
    streamed = view_of(tmp_path / "episode.rrd")
    assert "/signals/tracking" in ran[0] and "/signals/error" in ran[0]
    assert streamed[0] == ran[0]  # the same entities

    def titled(views, plot):  # the control plot's title may name its one series (the agent's)
        return [v if v[2] != plot else (v[0], v[2]) for v in views]

    assert titled(streamed[1], "signals/control") == titled(ran[1], "signals/control")
    baseline = run_trial(replace(env.unwrapped.baseline_spec, metrics=())).record
    for signal in ("q_d", "error"):  # the agent plots what RISE plotted
        assert np.array_equal(
            record[f"controller/agent/{signal}"], baseline[f"controller/rise/{signal}"]
        )


def test_the_agents_view_signals_are_the_same_in_both_loops(monkeypatch):
    records = []
    for loop in ("compiled", "python"):
        monkeypatch.setenv("FESMJ_LOOP", loop)
        env = gymnasium.make(
            "fesmj/ArmTracking-v0", participant="S1", duration=0.05, units=True, view_signals=True
        )
        run_with(env, fe.as_policy(None, env))
        records.append(env.unwrapped.record())
    compiled, python = records
    assert [c for c in compiled.columns if c.startswith("controller/agent/")] == [
        "controller/agent/q_d",
        "controller/agent/error",
        "controller/agent/command_biceps",
        "controller/agent/command_triceps",
    ]
    assert list(compiled.columns) == list(python.columns)
    assert all(np.array_equal(compiled[c], python[c]) for c in compiled.columns)
