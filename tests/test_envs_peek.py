"""fesmj.envs.agent.peek_readings: the readings a controller would read at the current step, with
the trial unchanged, whichever measurement models it has (it puts back only what they change)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fesmj.engine import compiled
from fesmj.envs.agent import _peek_plan, peek_readings
from fesmj.experiment.trial import build_simulation
from fesmj.parts.sensors import Encoder, EncoderVelocity, GaussianNoise
from tests.test_compiled import assert_same, spec_of

MODELS = {
    "encoder": {"knee_angle": {"type": "encoder", "counts_per_rev": 10000}},
    "encoder and velocity": {
        "knee_angle": {"type": "encoder", "counts_per_rev": 10000},
        "knee_velocity": {"type": "encoder_velocity", "source": "knee_angle"},
    },
    "noise": {"knee_angle": {"type": "gaussian_noise", "std": 0.001}},
}


@pytest.mark.parametrize("which", list(MODELS))
def test_peeking_changes_nothing_and_reads_what_the_next_step_reads(which):
    spec = dataclasses.replace(spec_of("leg-rise", 0.2), measurements=MODELS[which], seed=3)
    peeked, plain = build_simulation(spec), build_simulation(spec)
    for sim in (peeked, plain):
        compiled.set_loop(sim, "compiled")
    for _ in range(10):
        peeked.step(10)
        readings = peek_readings(peeked)
        plain.step(10)
    assert_same(plain.record(), peeked.record())
    assert plain.rng.bit_generator.state == peeked.rng.bit_generator.state
    peeked.step(1)  # the step peeked at: its sample is what peek_readings returned
    assert np.array_equal(peeked.state.readings, readings)


def test_what_peeking_puts_back():
    """An encoder keeps no state and draws nothing: nothing to put back; a velocity estimate
    keeps state; Gaussian noise draws."""
    spec = dataclasses.replace(
        spec_of("leg-rise", 0.1), measurements=MODELS["encoder and velocity"]
    )
    sim = build_simulation(spec)
    stateful, draws = _peek_plan(sim)
    assert [type(fn) for fn in stateful] == [EncoderVelocity] and not draws
    noisy = build_simulation(dataclasses.replace(spec, measurements=MODELS["noise"]))
    assert _peek_plan(noisy)[1] and isinstance(noisy.plan.measurements[0][1], GaussianNoise)
    assert not isinstance(noisy.plan.measurements[0][1], Encoder)
