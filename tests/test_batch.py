"""The vector environments' batch (fesmj/engine/batch.py): one compiled call steps every
simulation, and what it gives must be what each environment's own step gives, bit for bit.

Every test runs one vector environment with the batch and one with ``batched=False`` (each
environment through its own ``FesEnv.step``) on the same actions and compares observations,
rewards, flags, infos and the records exactly (``np.array_equal``). Episodes are short (0.3-0.5 s)
so each test crosses an autoreset; agent periods of 3 ms and 7 ms put chunk ends (every 250 steps)
inside agent steps, where the batch hands a simulation to its own step.
"""

from __future__ import annotations

import numpy as np
import pytest

from fesmj.engine import batch as batch_module
from fesmj.engine import compiled as compiled_module
from fesmj.envs import FesVectorEnv
from fesmj.errors import SimulationDivergedError

TASKS = [
    "fesmj/LegTracking-v0",
    "fesmj/ArmTracking-v0",
    "fesmj/TricycleCadence-v0",
    "fesmj/AsyncTracking-v0",
]


def pair(task: str, n: int = 3, **options):
    options.setdefault("duration", 0.3)
    a = FesVectorEnv(task, [None] * n, **options)
    b = FesVectorEnv(task, [None] * n, batched=False, **options)
    return a, b


def run_alike(a, b, steps: int, seed: int = 0, edit=None) -> int:
    """Step both with the same random actions; assert every output equal; return how many of
    the steps the batch took for all environments."""
    assert np.array_equal(a.reset(seed=seed)[0], b.reset(seed=seed)[0])
    rng = np.random.default_rng(seed)
    batched = 0
    for t in range(steps):
        if edit is not None and t == steps // 2:
            edit(a)
            edit(b)
        actions = rng.uniform(0, 1, (a.num_envs, *a.single_action_space.shape))
        out_a, out_b = a.step(actions), b.step(actions)
        for x, y in zip(out_a[:4], out_b[:4], strict=True):
            assert np.array_equal(x, y), f"step {t}"
        assert out_a[4].keys() == out_b[4].keys()
        for key in out_a[4]:
            assert np.array_equal(out_a[4][key], out_b[4][key]), f"info {key} at step {t}"
        batched += bool((a.batch.STATUS > 0).all())
    for env_a, env_b in zip(a.envs, b.envs, strict=True):
        ra, rb = env_a.record(), env_b.record()
        assert ra.columns.keys() == rb.columns.keys()
        assert all(np.array_equal(ra[c], rb[c], equal_nan=True) for c in ra.columns)
    return batched


@pytest.mark.parametrize("task", TASKS)
def test_the_batch_gives_each_environments_own_step(task):
    a, b = pair(task, control_period=0.01)
    assert a.batch is not None, a.why_not_batched
    assert b.batch is None and b.why_not_batched == "batched=False"
    steps = 2 * a.envs[0].end // a.envs[0].every + 3  # two autoresets
    assert run_alike(a, b, steps) > steps // 2


def test_participants_of_one_rig_share_a_batch():
    """Four legs, each with its own parameters, in one compiled call."""
    legs = ["subject1-rl", "subject1-ll", "subject2-rl", "subject2-ll"]
    a = FesVectorEnv("fesmj/LegTracking-v0", legs, duration=0.3, control_period=0.01)
    b = FesVectorEnv("fesmj/LegTracking-v0", legs, duration=0.3, control_period=0.01, batched=False)
    assert a.batch is not None
    assert len({s.participant.name for s in a.batch.sims}) == 4
    run_alike(a, b, 40)


@pytest.mark.parametrize("period", [0.001, 0.003, 0.007])
def test_agent_periods_with_chunk_ends_inside_a_step(period):
    a, b = pair("fesmj/LegTracking-v0", n=2, control_period=period, duration=0.5)
    run_alike(a, b, round(0.5 / period) + 2)


def test_an_edit_through_env_sim_takes_effect_alike():
    def weaker(vec):
        vec.envs[1].sim.muscles[0].pools[0].p[0] *= 0.5

    a, b = pair("fesmj/LegTracking-v0", control_period=0.005)
    run_alike(a, b, 50, edit=weaker)
    assert a.envs[1].sim.muscles[0].pools[0].p[0] == b.envs[1].sim.muscles[0].pools[0].p[0]


def test_a_divergence_at_a_chunk_end_is_reported_alike(monkeypatch):
    """A divergence found by the checks at a chunk's end (stood in for by a flush that raises
    from 0.25 s on in one simulation) ends that episode with the same observation, reward, flags
    and message whichever step found it."""
    original = compiled_module.flush

    def diverging(sim):
        if sim.time >= 0.25 and sim.seed == 1:
            raise SimulationDivergedError("non-finite knee velocity", sim.time, {})
        original(sim)

    monkeypatch.setattr(compiled_module, "flush", diverging)
    monkeypatch.setattr(batch_module, "flush", diverging)
    a, b = pair("fesmj/LegTracking-v0", control_period=0.01, duration=0.4)
    a.reset(seed=0)
    b.reset(seed=0)
    actions = np.full((3, 1), 0.3)
    for _ in range(30):
        out_a, out_b = a.step(actions), b.step(actions)
        for x, y in zip(out_a[:4], out_b[:4], strict=True):
            assert np.array_equal(x, y)
        assert out_a[4].keys() == out_b[4].keys()
        if "diverged" in out_a[4]:
            assert list(out_a[4]["diverged"]) == list(out_b[4]["diverged"])
            assert out_a[2].tolist() == [False, True, False]
            return
    raise AssertionError("no divergence reported")


def test_switching_a_held_simulations_loop_keeps_its_state():
    """``set_loop`` on a simulation the batch holds hands it back first: the Python loop carries
    on from the batch's last step, as the environment's own steps would."""
    from fesmj.engine.compiled import set_loop

    a, b = pair("fesmj/LegTracking-v0", n=2, control_period=0.01)

    def python_loop(vec):
        set_loop(vec.envs[0]._sim, "python")  # not through env.sim: the loop switch itself

    run_alike(a, b, 20, edit=python_loop)


def test_batched_is_an_option_of_the_in_process_and_ray_vectors_only():
    from fesmj.envs import make_vector
    from fesmj.errors import ParameterError

    with pytest.raises(ParameterError, match="batched"):
        make_vector("fesmj/LegTracking-v0", [None, None], backend="process", batched=False)
    vec = make_vector("fesmj/LegTracking-v0", [None, None], batched=False, duration=0.05)
    assert vec.batch is None and vec.why_not_batched == "batched=False"
