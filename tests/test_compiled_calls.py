"""The compiled loop's set-up per call and per chunk (fesmj/engine/compiled.py): what it keeps
between calls is exactly what cannot have changed, so records stay the Python loop's bit for bit
whatever the calls' lengths and whatever a user changes between them."""

from __future__ import annotations

import pytest

from fesmj.engine import compiled
from tests.test_compiled import assert_same, pair, spec_of


@pytest.mark.parametrize("case", ["leg-rise", "tricycle-adaptive", "async-rise"])
def test_part_ids_are_the_simulations_parts(case):
    """The per-call check for a swapped part walks the objects ``Simulation.parts`` names (the
    measurements and passive moments are the frozen plan's)."""
    _, sim = pair(spec_of(case, 0.1))
    fixed = {id(fn) for _, fn, _ in sim.plan.measurements}
    assert set(compiled.part_ids(sim)) | fixed == {id(v) for v in sim.parts().values()}
    before = compiled.part_ids(sim)
    sim.muscles[0].pools[0].fatigue = type(sim.muscles[0].pools[0].fatigue)(5.0, 50.0, 0.2)
    assert compiled.part_ids(sim) != before


def test_short_and_long_calls_give_the_python_loops_record():
    """Calls of 7 steps across the first reference stretch (compiled.REF_MIN samples), then one
    call past the cache's end (compiled.REF_CACHE), then short calls again: the same record."""
    spec = spec_of("leg-rise", 6.0)
    python, fast = pair(spec)
    for sim in (python, fast):
        for _ in range(1500 // 7):
            sim.step(7)
        sim.step(4000)
        for _ in range(30):
            sim.step(11)
    assert fast.state.k == python.state.k
    assert_same(python.record(), fast.record())


def test_what_a_user_changes_between_calls_takes_effect():
    """A controller's gain, a pool's state and the readings written between two calls run in the
    next call as in the Python loop."""
    python, fast = pair(spec_of("leg-pd", 0.5))
    for sim in (python, fast):
        sim.step(100)
        controller = sim.stack.controllers[0]
        controller.p[0] *= 1.5
        sim.muscles[0].pools[0].fatigue.s[0] = 0.8
        sim.step(100)
        sim.state.readings = [0.0] * len(sim.state.readings)
        sim.step(100)
    assert_same(python.record(), fast.record())
    assert fast.muscles[0].pools[0].fatigue.s == python.muscles[0].pools[0].fatigue.s
