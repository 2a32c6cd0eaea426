"""Pulse-level pools (paper 004): interleaved channels, pulse-driven stages, per-pool fatigue, the
participant schema, electrodes, trapezoid trains and sequential patterns."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from fesmj import OpenLoop, ParameterError, Participant, Simulation, Stimulator, load_participant
from fesmj.parts.muscle import (
    DingTwitch,
    ElectromechanicalDelay,
    LinearRecruitment,
    NoFatigue,
    Pool,
    PulseFatigue,
)
from fesmj.parts.schedules import Trapezoids
from fesmj.scenarios.asynchronous import multichannel as asy

from .conftest import LEG

LEG_A = "downey-ab-c-r"
LOCKED = [
    ("lock_joint", {"joint": "knee_joint", "name": "lock"}),
    ("add_joint_torque_sensor", {"joint": "knee_joint", "name": "load_cell"}),
]


def async_sim(participant, protocol: str, commands: dict, modulation="amplitude", fixed=350.0):
    p = asy.protocol(protocol)
    kw = asy.stimulator(p, modulation, fixed)
    tables = asy.pool_tables(participant, p, modulation, fixed)
    leg = participant.with_overrides({"muscles.quadriceps.pools": tables})
    ctl = OpenLoop(
        {c: commands.get(c, lambda t: 0.0) for c in p.channels},
        units="mA" if modulation == "amplitude" else "us",
    )
    return Simulation(LEG, leg, Stimulator(**kw), ctl, routing=asy.routing(p), spec_edits=LOCKED)


def test_asynchronous_channels_interleave_at_even_phases_and_a_quarter_composite_period():
    sim = async_sim(
        load_participant(LEG, LEG_A), "A16", {c: (lambda t: 40.0) for c in asy.CHANNELS}
    )
    rec = sim.run(0.5)
    firsts = [int(np.argmax(rec[f"stim/{c}/delivered"] > 0)) for c in asy.CHANNELS]
    assert firsts == [math.ceil(i * 1000.0 / 64.0 - 1e-9) for i in range(4)]  # 0, 16, 32, 47 ms
    assert [c["pulses"] for c in sim.stimulator.counts] == [
        8,
        8,
        8,
        8,
    ]  # 16 Hz each, 64 Hz composite
    u = rec["muscle/quadriceps/o13/recruitment"]
    assert u[firsts[0]] > 0 and np.all(u[: firsts[0]] == 0)  # the overlap pool: ch1 and ch3


def test_a_pool_that_gets_no_pulses_does_not_fatigue_and_fatigue_grows_with_the_pools_rate():
    leg = load_participant(LEG, LEG_A)
    rec = async_sim(leg, "A16", {"ch1": lambda t: 60.0}).run(3.0)
    assert np.all(rec["muscle/quadriceps/d2/fatigue"] == 1.0) and np.all(
        rec["muscle/quadriceps/d2/force"] == 0.0
    )
    assert rec["muscle/quadriceps/d1/fatigue"][-1] < 1.0
    phi = {
        f: async_sim(leg, f"A{f}", {"ch1": lambda t: 60.0}).run(3.0)[
            "muscle/quadriceps/d1/fatigue"
        ][-1]
        for f in (8, 32)
    }
    assert 1.0 - phi[32] > 3.0 * (1.0 - phi[8])


def test_pulse_fatigue_closed_forms():
    fat = PulseFatigue(pulses=100.0, recovery_time=50.0, min_fitness=0.2, units=4)
    fat.bind(0.001)
    fat.pulse(1.0, 1.0)
    assert fat.groups == pytest.approx([0.2 + 0.8 * math.exp(-0.01)] * 4)
    fat.pulse(0.375, 1.0)  # 1.5 of 4 groups: group 0 fully, group 1 half
    g = fat.groups
    assert g[0] == pytest.approx(0.2 + (g[2] - 0.2) * math.exp(-0.01)) and g[2] == g[3]
    for _ in range(1000):  # 1 s without activation: exact recovery
        fat.advance(0.0)
    before = list(fat.groups)
    fat.pulse(0.0, 0.0)
    assert fat.groups == pytest.approx([1.0 - (1.0 - v) * math.exp(-1.0 / 50.0) for v in before])
    assert fat.steady_fitness(20.0, 0.5) == pytest.approx((0.5 + 0.2 * 10.0) / (0.5 + 10.0))


def test_a_pulse_driven_activation_takes_no_delay_and_the_schema_is_checked():
    pool = Pool(
        LinearRecruitment(10, 40),
        ElectromechanicalDelay(0.02),
        DingTwitch(),
        NoFatigue(),
        100.0,
        name="p",
    )
    with pytest.raises(ParameterError, match="emd"):
        pool.bind(0.001)
    leg = load_participant(LEG, LEG_A)
    muscles = copy.deepcopy(leg.muscles)
    muscles["quadriceps"]["fatigue"]["model"] = "exponential"
    with pytest.raises(ParameterError, match="fatigue.model"):
        Participant("bad", muscles, leg.joints)
    muscles["quadriceps"]["fatigue"] = {"model": "pulse", "pulses": 10.0}
    with pytest.raises(ParameterError, match="fatigue.min_fitness.*missing"):
        Participant("bad", muscles, leg.joints)
    built = leg.build_muscles()[0]
    assert all(
        isinstance(p.activation, DingTwitch) and isinstance(p.fatigue, PulseFatigue)
        for p in built.pools
    )
    assert [p.name for p in built.pools] == ["d1", "d2", "d3", "d4", "o13", "o24"]


def test_electrode_recruitment_follows_weiss_law_in_either_unit():
    lo, hi = asy.recruitment_range((30.0, 80.0), "amplitude", 350.0)
    assert (lo, hi) == pytest.approx((30.0, 80.0))
    lo, hi = asy.recruitment_range((30.0, 80.0), "amplitude", 175.0)
    assert lo == pytest.approx(30.0 * (575.0 / 175.0) * (350.0 / 750.0))
    s = asy.rheobase(30.0)
    lo, hi = asy.recruitment_range((30.0, 80.0), "pulse_width", 70.0)
    assert asy.rheobase(70.0, lo) == pytest.approx(s) and asy.rheobase(70.0, hi) == pytest.approx(
        asy.rheobase(80.0)
    )
    lo, hi = asy.recruitment_range(
        (30.0, 200.0), "pulse_width", 70.0
    )  # saturation out of reach at 70 mA
    u500 = (asy.rheobase(70.0, 500.0) - s) / (asy.rheobase(200.0) - s)
    assert (500.0 - lo) / (hi - lo) == pytest.approx(u500)
    leg = load_participant(LEG, LEG_A)
    conv = asy.pool_tables(leg, asy.protocol("C64"), "amplitude", 350.0)
    assert {(t["threshold"], t["saturation"]) for t in conv} == {
        (leg.muscles["quadriceps"]["threshold"], leg.muscles["quadriceps"]["saturation"])
    }


def test_protocols_trains_and_sequential_patterns():
    assert asy.protocol("A16").composite_frequency == 64.0 and asy.protocol("C40").channels == (
        "quadriceps",
    )
    with pytest.raises(ParameterError, match="protocol"):
        asy.protocol("B16")
    tr = Trapezoids([[1.0, 1.0, 3.0, 1.0, 40.0]])
    assert [tr(t) for t in (0.5, 1.5, 2.0, 4.9, 5.5, 6.5)] == pytest.approx(
        [0.0, 20.0, 40.0, 40.0, 20.0, 0.0]
    )
    with pytest.raises(ParameterError, match="overlap"):
        Trapezoids([[0.0, 1.0, 3.0, 1.0, 1.0], [4.0, 1.0, 1.0, 1.0, 1.0]])
    seq = asy.Sequential(on_time=0.5)
    seq.bind(None, asy.CHANNELS)
    commands = [0.0] * 4
    active = []
    for t in (0.0, 0.49, 0.5, 1.2, 1.7, 2.1):
        seq.apply(t, [], [30.0], commands)
        active.append([i for i, c in enumerate(commands) if c])
    assert active == [[0], [0], [1], [2], [3], [0]]


def test_the_cohort_files_are_what_the_generator_writes():
    """Every ``downey-*`` participant file is fesmj.scenarios.asynchronous.virtual_legs' output (its
    paper rows and tuned gains kept)."""
    from fesmj.scenarios.asynchronous import virtual_legs

    assert virtual_legs.main(["--check"]) == 0
    legs = [stem for c in virtual_legs.COHORTS.values() for stem, _ in c.legs()]
    assert len(legs) == 36 and all(load_participant(LEG, leg).paper for leg in legs)
