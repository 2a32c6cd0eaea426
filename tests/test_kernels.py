"""The kernel contract (fesmj.kernel): every built-in part exposes its parameters and state as flat
float64 arrays and is advanced by a pure function of (parameters, state, inputs); the state
round-trips through snapshots bit for bit; the model is constant during a trial except for
explicit edits, which restore undoes."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from fesmj import Event, Simulation
from fesmj.controllers import PD, RISE
from fesmj.parts.events import Settled, settled
from fesmj.parts.muscle import (
    ElectromechanicalDelay,
    FirstOrderActivation,
    HappeeForceVelocity,
    HatzeForceLength,
    LinearRecruitment,
    NoFatigue,
    RienerFatigue,
)
from fesmj.parts.schedules import Constant, Trains
from fesmj.parts.sensors import Encoder, EncoderVelocity
from fesmj.parts.trajectories import Sinusoid, Steps, SumOfSinusoids
from fesmj.rig.passive import PassiveJointMoment

from .conftest import LEG, FakeRig, assert_kernel_is_pure, leg_stimulator

RNG = np.random.default_rng(3)
INPUTS = RNG.uniform(0.0, 1.0, 200).tolist()


def bound(part, *args):
    part.bind(*args)
    return part


# (part, one step: part -> output for input x)
STEPPED = {
    "delay": (
        lambda: bound(ElectromechanicalDelay(0.013), 0.001),
        lambda d, x: d.kernel(d.p, d.s, x),
    ),
    "activation": (
        lambda: bound(FirstOrderActivation(9.0), 0.001),
        lambda a, x: a.kernel(a.p, a.s, x),
    ),
    "riener": (
        lambda: bound(RienerFatigue(20.0, 90.0, 0.2), 0.001),
        lambda f, x: f.kernel(f.p, f.s, x),
    ),
    "encoder velocity": (
        lambda: bound(EncoderVelocity("q", 0.01), 0.001),
        lambda v, x: v.kernel(v.p, v.s, x),
    ),
    "settled": (
        lambda: Settled("sensor/q", 0.1, 0.02, reference=None),
        lambda c, x: float(settled(c.p, c.s, x, x)),
    ),
}
STATELESS = {
    "recruitment": (LinearRecruitment(20.0, 70.0), lambda r, x: r.kernel(r.p, 100.0 * x)),
    "no fatigue": (NoFatigue(), lambda f, x: f.kernel(f.p, f.s, x)),
    "force-length": (
        bound(HatzeForceLength(0.09, 0.6), 0.4),
        lambda f, x: f.kernel(f.p, 0.35 + 0.1 * x),
    ),
    "force-velocity": (HappeeForceVelocity(0.5), lambda f, x: f.kernel(f.p, x - 0.5)),
    "passive": (
        PassiveJointMoment(13.6, 0.6, 0.175, 0.2, 10.0, 1.5),
        lambda p, x: p.kernel(p.p, x, x - 0.5),
    ),
    "encoder": (Encoder(1024), lambda e, x: e.kernel(e.p, x)),
    "trains": (Trains([[0.1, 0.3, 5.0], [0.5, 0.9, 7.0]]), lambda s, x: s.kernel(s.p, x)),
    "constant": (Constant(3.0), lambda s, x: s.kernel(s.p, x)),
}


@pytest.mark.parametrize("name", STEPPED)
def test_stateful_kernels_round_trip_and_are_pure(name):
    make, step = STEPPED[name]
    part = make()
    for x in INPUTS[:50]:
        step(part, x)
    saved = part.get_state()
    assert saved.dtype == np.float64 and saved.ndim == 1
    params = part.params.copy()
    first = [step(part, x) for x in INPUTS[50:]]
    part.set_state(saved)
    assert np.array_equal(part.state, saved, equal_nan=True)
    assert [step(part, x) for x in INPUTS[50:]] == first  # bit for bit
    assert np.array_equal(part.params, params, equal_nan=True)  # a kernel writes only its state
    # pure: the same (p, s, input) twice gives the same output and the same new state
    a, b = copy.deepcopy(part), copy.deepcopy(part)
    assert step(a, 0.37) == step(b, 0.37) and np.array_equal(a.s, b.s, equal_nan=True)


@pytest.mark.parametrize("name", STATELESS)
def test_stateless_kernels_have_no_state(name):
    part, step = STATELESS[name]
    assert part.state.size == 0 and part.params.dtype == np.float64
    assert [step(part, x) for x in INPUTS] == [step(part, x) for x in INPUTS]


@pytest.mark.parametrize(
    "traj",
    [
        Sinusoid(0.1, 0.8, 6.0),
        SumOfSinusoids(0.1, 0.8, (4.0, 6.0)),
        Steps([0.0, 2.0, 5.0], [0.1, 0.3, 0.2]),
    ],
    ids=["sin", "two", "steps"],
)
def test_trajectory_kernels_equal_the_vectorised_formula(traj):
    t = np.concatenate([np.arange(0.0, 12.0, 0.0137), [2.0, 5.0]])
    q, qd, qdd = traj.evaluate(t)
    scalar = np.array([traj.kernel(traj.p, float(x)) for x in t])
    np.testing.assert_allclose(scalar, np.column_stack([q, qd, qdd]), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "make",
    [
        lambda: RISE(Sinusoid(0.1, 0.9, 4.0), ks=20.0, alpha1=2.0, alpha2=3.0, beta=5.0),
        lambda: PD(Sinusoid(0.1, 0.9, 4.0), kp=80.0, kd=5.0, offset=20.0, limits=(0.0, 90.0)),
    ],
    ids=["rise", "pd"],
)
def test_controller_kernels_round_trip_and_are_pure(make):
    ctl = make()
    ctl.bind(FakeRig(), 0.001)
    readings = RNG.uniform(-1.0, 1.0, (300, 2)).tolist()
    for k in range(100):
        ctl.compute(k * 0.001, readings[k])
    saved = ctl.get_state()
    a = [list(ctl.compute(k * 0.001, readings[k])) + list(ctl.signals) for k in range(100, 300)]
    ctl.set_state(saved)
    assert [
        list(ctl.compute(k * 0.001, readings[k])) + list(ctl.signals) for k in range(100, 300)
    ] == a
    ctl.set_state(saved)
    assert_kernel_is_pure(ctl, readings[:200], 100)


def test_stimulator_kernels_round_trip():
    stim = leg_stimulator(25.0, comfort_limit=70.0, resolution=2.0)
    stim.bind(0.001)

    def run(k0, k1):
        out = []
        for k in range(k0, k1):
            if k >= stim.next_pulse_step:
                out += [(k, c, stim.deliver(c, 5.0 + 0.37 * k)) for c in stim.due(k)]
        return out

    run(0, 300)
    saved = stim.get_state()
    a = run(300, 700)
    stim.set_state(saved)
    assert run(300, 700) == a and stim.counts[0]["pulses"] == 18


def model_arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {
        k: getattr(m, k).copy()
        for k in dir(m)
        if not k.startswith("_") and isinstance(getattr(m, k, None), np.ndarray)
    }


def test_the_model_is_constant_during_a_trial_except_for_edits_that_restore_undoes(leg_participant):
    """Force goes through d.ctrl, so nothing in MjModel changes while stepping; the load event's
    edit of the weight plates is captured by snapshots and undone by restore and reset."""
    events = (Event("load", lambda s: s.set_body_mass("weight_plates", 9.0), at=1.0),)
    sim = Simulation(
        LEG,
        leg_participant,
        leg_stimulator(),
        RISE(Sinusoid(0.2, 0.8, 4.0), ks=16.0, alpha1=2.0, alpha2=2.0, beta=10.0),
        events=events,
    )
    before = model_arrays(sim.model)
    sim.run(0.9)
    assert all(np.array_equal(v, getattr(sim.model, k)) for k, v in before.items())
    snap = sim.snapshot()
    sim.run(0.5)
    changed = sorted(k for k, v in before.items() if not np.array_equal(v, getattr(sim.model, k)))
    assert changed == ["body_inertia", "body_mass"]
    sim.restore(snap)
    assert all(np.array_equal(v, getattr(sim.model, k)) for k, v in before.items())
    sim.run(0.5)
    sim.reset()
    assert all(np.array_equal(v, getattr(sim.model, k)) for k, v in before.items())


def test_snapshot_parts_are_kernel_arrays(leg_participant):
    sim = Simulation(
        LEG,
        leg_participant,
        leg_stimulator(),
        RISE(Sinusoid(0.2, 0.8, 4.0), ks=16.0, alpha1=2.0, alpha2=2.0, beta=10.0),
    )
    sim.run(0.3)
    snap = sim.snapshot()
    arrays = {k: v for k, v in snap.parts.items() if v is not None}
    assert {
        "stimulator",
        "controller/rise",
        "muscle/quadriceps/pool0.delay",
        "muscle/quadriceps/pool0.activation",
        "muscle/quadriceps/pool0.fatigue",
        "muscle/quadriceps/pool0",
    } <= set(arrays)
    assert all(isinstance(v, np.ndarray) and v.dtype == np.float64 for v in arrays.values())
    assert math.isclose(
        snap.parts["muscle/quadriceps/pool0.fatigue"][0], sim.muscles[0].fatigue.phi
    )
