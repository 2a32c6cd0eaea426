"""Muscles as sums of motor-unit pools, and stimulator channels routed to pools."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from fesmj import OpenLoop, ParameterError, Participant, Simulation, Stimulator, UnknownNameError

from .conftest import LEG

CHANNELS = ("ch1", "ch2", "ch3", "ch4")


def four_pools(leg_participant, channels=CHANNELS, **pool) -> Participant:
    """``leg_participant`` with a quadriceps of four equal pools, pool i driven by
    ``channels[i]``."""
    muscles = copy.deepcopy(leg_participant.muscles)
    muscles["quadriceps"]["pools"] = [
        {"name": f"p{i + 1}", "share": 0.25, "channels": [c], **pool}
        for i, c in enumerate(channels)
    ]
    return Participant("four-pools", muscles, leg_participant.joints)


def interleaved(frequency=16.0) -> Stimulator:
    return Stimulator(
        "amplitude", frequency, CHANNELS, (0.0, 100.0), 0.1, phases=(0.0, 0.25, 0.5, 0.75)
    )


def test_four_interleaved_channels_drive_four_pools_and_each_is_recorded(leg_participant):
    sim = Simulation(
        LEG,
        four_pools(leg_participant),
        interleaved(),
        OpenLoop({c: (lambda t: 60.0) for c in CHANNELS}),
    )
    rec = sim.run(2.0)
    for i in range(4):
        u = rec[f"muscle/quadriceps/p{i + 1}/recruitment"]
        first = int(np.argmax(u > 0))
        assert first == math.ceil(
            i * 0.25 / (16.0 * 0.001) - 1e-9
        )  # each pool starts at its channel's phase
        assert rec[f"muscle/quadriceps/p{i + 1}/activation"][-1] > 0.5
        assert rec[f"muscle/quadriceps/p{i + 1}/fatigue"][-1] < 1.0
    pools = sum(rec[f"muscle/quadriceps/p{i + 1}/force"] for i in range(4))
    np.testing.assert_allclose(rec["muscle/quadriceps/force"], pools, rtol=1e-12, atol=1e-9)
    assert sim.stimulator.counts[3]["pulses"] == 32


def test_a_pool_that_gets_no_pulses_does_not_fatigue(leg_participant):
    commands = {c: (lambda t: 60.0) for c in CHANNELS[:3]} | {"ch4": lambda t: 0.0}
    rec = Simulation(LEG, four_pools(leg_participant), interleaved(), OpenLoop(commands)).run(2.0)
    assert np.all(rec["muscle/quadriceps/p4/fatigue"] == 1.0) and np.all(
        rec["muscle/quadriceps/p4/force"] == 0.0
    )
    assert rec["muscle/quadriceps/p1/fatigue"][-1] < 1.0


def test_four_identical_pools_on_one_channel_are_the_single_pool_muscle(leg_participant):
    """Conventional stimulation: one channel named like the muscle drives all its pools; four
    identical quarter pools give the single pool's force (to rounding)."""

    def stim():
        return Stimulator("amplitude", 30.0, ["quadriceps"], (0.0, 100.0), 0.1)

    command = {"quadriceps": lambda t: 30.0 + 20.0 * t}
    one = Simulation(LEG, leg_participant, stim(), OpenLoop(command)).run(2.0)
    pooled = four_pools(leg_participant, channels=("quadriceps",) * 4)
    for p in pooled.muscles["quadriceps"]["pools"]:
        del p["channels"]
    four = Simulation(LEG, pooled, stim(), OpenLoop(command)).run(2.0)
    np.testing.assert_allclose(
        four["muscle/quadriceps/force"], one["muscle/quadriceps/force"], rtol=1e-12, atol=1e-9
    )
    np.testing.assert_allclose(
        four["joint/knee_joint/angle"], one["joint/knee_joint/angle"], rtol=0, atol=1e-9
    )


def test_two_channels_on_one_single_pool_muscle_are_refused(leg_participant):
    stim = Stimulator("amplitude", 30.0, ["a", "b"], (0.0, 100.0), 0.1)
    with pytest.raises(ParameterError, match="one channel per pool") as info:
        Simulation(LEG, leg_participant, stim, routing={"a": "quadriceps", "b": "quadriceps"})
    assert info.value.name == "routing"


def test_a_declared_overlap_pool_takes_the_larger_recruitment(leg_participant):
    muscles = copy.deepcopy(leg_participant.muscles)
    muscles["quadriceps"]["pools"] = [{"name": "shared", "share": 1.0, "channels": ["a", "b"]}]
    participant = Participant("overlap", muscles, leg_participant.joints)
    stim = Stimulator("amplitude", 30.0, ["a", "b"], (0.0, 100.0), 0.1, phases=(0.0, 0.5))
    rec = Simulation(
        LEG, participant, stim, OpenLoop({"a": lambda t: 40.0, "b": lambda t: 60.0})
    ).run(0.5)
    u = rec["muscle/quadriceps/shared/recruitment"]
    threshold, saturation = (
        leg_participant.muscles["quadriceps"]["threshold"],
        leg_participant.muscles["quadriceps"]["saturation"],
    )
    assert u[5] == pytest.approx((40.0 - threshold) / (saturation - threshold))  # only a has pulsed
    assert u[-1] == pytest.approx(
        (60.0 - threshold) / (saturation - threshold)
    )  # b's larger fraction


def test_a_channel_that_drives_no_pool_is_named(leg_participant):
    stim = Stimulator("amplitude", 30.0, ["quadriceps", "hamstrings"], (0.0, 100.0), 0.1)
    with pytest.raises(UnknownNameError, match="muscle for stimulator channel 'hamstrings'"):
        Simulation(LEG, leg_participant, stim)


def test_pool_shares_must_sum_to_one(leg_participant):
    muscles = copy.deepcopy(leg_participant.muscles)
    muscles["quadriceps"]["pools"] = [{"name": "a", "share": 0.5}, {"name": "b", "share": 0.4}]
    with pytest.raises(ParameterError, match="shares that sum to 1"):
        Participant("bad", muscles, leg_participant.joints)


def test_pools_override_the_muscles_values(leg_participant):
    p = four_pools(leg_participant, emd=0.02, threshold=10.0)
    pool = p.build_muscles()[0].pools[0]
    assert pool.delay.tau == 0.02 and pool.recruitment.threshold == 10.0
    assert pool.max_force == pytest.approx(
        0.25 * leg_participant.muscles["quadriceps"]["max_force"]
    )
