"""``Simulation.step(n, sense=True)``: a call that ends by taking the next step's sensor sample, and
the compiled loop's arrays kept between calls (``CompiledLoop.keep``), as the environments step.

A sensing call stops where the loops stop for an event (after ``mj_step1``, the readings through
the measurement models and the events due) and the next call resumes that step, so a trial run in
sensing calls of any lengths must give the record of one call bit for bit, in either loop and when
the loops alternate; ``state.readings`` after a sensing call must be the readings of that step's
row. Exact equality throughout (``np.array_equal``), trials of 1 s or less.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fesmj.engine import compiled
from fesmj.experiment.trial import build_simulation
from fesmj.parts.events import Event
from tests.test_compiled import assert_same, spec_of


def lengths(n: int, seed: int = 1, most: int = 40) -> list[int]:
    """Call lengths summing to ``n``, zeros included (a sensing call of no steps)."""
    rng, out = np.random.default_rng(seed), []
    while sum(out) < n:
        out.append(min(int(rng.integers(0, most)), n - sum(out)))
    return out


def sensed_run(spec, loop: str | tuple[str, str], keep: bool = False):
    sim = build_simulation(spec)
    loops = (loop, loop) if isinstance(loop, str) else loop
    compiled.set_loop(sim, loops[0])
    if keep and sim._compiled is not None:
        sim._compiled.keep()
    n = round(spec.duration / sim.timestep)
    for j, m in enumerate(lengths(n)):
        if loops[0] != loops[1]:
            compiled.set_loop(sim, loops[j % 2])
        sim.step(min(m, n - sim.state.k), sense=True)
        if sim.state.sensed and sim.state.k < n:  # what the next row will record as its readings
            sensed = list(sim.state.readings)
            sim.step(1, sense=True)
            row = sim.recorder.array()[-1]
            assert list(row[1 : 1 + len(sensed)]) == sensed
    sim.step(n - sim.state.k)
    return sim.record()


@pytest.mark.parametrize("case", ["leg-rise", "arm-pd-dc", "tricycle-adaptive", "async-rise"])
def test_sensing_calls_give_the_record_of_one_call(case):
    spec = dataclasses.replace(spec_of(case), duration=0.6)
    plain = build_simulation(spec)
    compiled.set_loop(plain, "python")
    expected = plain.run(spec.duration)
    for loop in ("python", "compiled", ("python", "compiled")):
        assert_same(expected, sensed_run(spec, loop))
    assert_same(expected, sensed_run(spec, "compiled", keep=True))


def test_sensing_with_events_and_noise():
    """An event's action that changes a part's state at a step a call senses (its change must
    survive the call's write-back), a ``Settled`` condition and Gaussian measurement noise."""

    def nudge(sim):  # a controller's state changed by the protocol
        c = sim.stack.controllers[0]
        c.s[0] = c.s[0] + 0.01

    spec = dataclasses.replace(
        spec_of("leg-rise"),
        measurements={"knee_angle": {"type": "gaussian_noise", "std": 0.001}},
        seed=3,
        duration=0.8,
        events=[
            {
                "name": "+4.5 kg",
                "at": 0.2,
                "when": {
                    "type": "settled",
                    "signal": "sensor/knee_angle",
                    "tolerance": 0.05,
                    "duration": 0.05,
                    "reference": None,
                },
                "actions": [{"type": "set_body_mass", "body": "weight_plates", "mass": 9.0}],
            }
        ],
    )
    runs = []
    for loop in ("python", "compiled", "compiled"):
        sim = build_simulation(spec)
        sim.events.append(Event("nudge", nudge, at=0.5))
        sim.reset()  # the added event pending too
        compiled.set_loop(sim, loop)
        if len(runs) == 2:
            sim._compiled.keep()
        steps = [500, 0, 100, 200] if runs else [800]  # the second call senses the event's step
        for m in steps:
            sim.step(m, sense=bool(runs))
        runs.append(sim.record())
    assert [e[0] for e in runs[0].events] == ["+4.5 kg", "nudge"]
    assert_same(runs[0], runs[1])
    assert_same(runs[0], runs[2])


def test_a_snapshot_of_a_sensed_step_resumes_alike():
    spec = dataclasses.replace(spec_of("leg-fc"), duration=0.6)
    sim = build_simulation(spec)
    compiled.set_loop(sim, "compiled")
    sim.step(300, sense=True)
    snap = sim.snapshot()
    sim.step(200)
    first = sim.record()
    sim.restore(snap)
    assert sim.state.sensed
    sim.step(200)
    assert_same(first, sim.record())
    python = build_simulation(spec)  # another simulation: its record holds the steps it ran
    compiled.set_loop(python, "python")
    python.restore(snap)
    python.step(200)
    assert np.array_equal(sim.recorder.array()[300:], python.recorder.array(), equal_nan=True)


def test_kept_arrays_see_an_edit_after_forget():
    """With kept arrays an owner edits a part between calls only after ``forget`` (the
    environments' ``sim`` attribute does it); the edit then takes effect as in a plain call."""
    spec = dataclasses.replace(spec_of("leg-rise"), duration=0.4)
    records = []
    for keep in (False, True):
        sim = build_simulation(spec)
        compiled.set_loop(sim, "compiled")
        if keep:
            sim._compiled.keep()
        sim.step(200, sense=True)
        if keep:
            sim._compiled.forget()
        sim.muscles[0].pools[0].p[0] *= 0.5  # half the strength from 0.2 s on
        sim.step(200, sense=True)
        records.append(sim.record())
    assert_same(*records)
    assert sim._compiled._kept is not None
