"""The mutation battery: each mutation removes one piece of physics from the virtual participants or
the rigs, and at least one physics check (``tests/physics_checks.py``) must fail because of it,
while the unmutated code passes them all (``tests/test_physics.py``). A test suite that still passes
with the electromechanical delay, gravity, fatigue, the passive joint moments or the limb's inertia
gone does not test the physics; this one shows, per mutation, which checks catch it:

    python -m pytest tests/test_mutations.py -s

A mutation is a function ``TrialSpec -> TrialSpec`` applied to every trial a check runs, through the
same public paths a user has:

* EMD = 0, passive moments off: participant overrides (``TrialSpec.overrides``, what
  ``fesmj sweep --set participant.muscles.quadriceps.emd=0`` sets);
* fatigue off: ``TrialSpec(fatigue=False)`` (``Simulation(..., fatigue=False)``);
* gravity off, doubled mass and inertia, doubled joint inertia: spec edits
  (``TrialSpec.spec_edits``, applied by :class:`fesmj.rig.rig.Rig` to the ``MjSpec`` before
  compiling): the named edits ``set_gravity``, ``scale_mass`` and ``scale_joint_inertia`` of
  :data:`fesmj.rig.rig.SPEC_EDITS`.
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from fesmj.experiment.trial import TrialSpec, build_simulation
from fesmj.participant import load_participant

from . import physics_checks as checks


def _participant(spec: TrialSpec):
    p = load_participant(spec.rig, spec.participant)
    return p.with_overrides(spec.overrides) if spec.overrides else p


def emd_zero(spec: TrialSpec) -> TrialSpec:
    """Every muscle's (and every pool's) electromechanical delay 0."""
    values = {}
    for name, table in _participant(spec).muscles.items():
        if "emd" in table:
            values[f"participant.muscles.{name}.emd"] = 0.0
        if any("emd" in pool for pool in table.get("pools", ())):
            pools = copy.deepcopy(table["pools"])
            for pool in pools:
                if "emd" in pool:
                    pool["emd"] = 0.0
            values[f"participant.muscles.{name}.pools"] = pools
    return spec.with_values(values)


def gravity_off(spec: TrialSpec) -> TrialSpec:
    """No gravity (MuJoCo's ``opt.gravity`` = 0)."""
    return replace(
        spec, spec_edits=[*spec.spec_edits, ["set_gravity", {"gravity": [0.0, 0.0, 0.0]}]]
    )


def fatigue_off(spec: TrialSpec) -> TrialSpec:
    """The muscles built without fatigue."""
    return replace(spec, fatigue=False)


def passive_off(spec: TrialSpec) -> TrialSpec:
    """Every joint's passive moment 0 (paper 002 eqs 2-3 with k1 = B1 = B3 = 0)."""
    values = {}
    for joint, table in _participant(spec).joints.items():
        if "passive" in table:
            values.update(
                {f"participant.joints.{joint}.passive.{k}": 0.0 for k in ("k1", "B1", "B3")}
            )
    return spec.with_values(values)


def doubled_mass(spec: TrialSpec) -> TrialSpec:
    """Every body's mass and inertia x 2 (gravity moments double with them)."""
    return replace(spec, spec_edits=[*spec.spec_edits, ["scale_mass", {"factor": 2.0}]])


def doubled_inertia(spec: TrialSpec) -> TrialSpec:
    """Every joint's inertia x 2 at the home pose, masses (and so gravity) unchanged."""
    return replace(spec, spec_edits=[*spec.spec_edits, ["scale_joint_inertia", {"factor": 2.0}]])


for _f, _n in (
    (emd_zero, "EMD = 0"),
    (gravity_off, "gravity off"),
    (fatigue_off, "fatigue off"),
    (passive_off, "passive moments off"),
    (doubled_mass, "doubled mass and inertia"),
    (doubled_inertia, "doubled joint inertia"),
):
    _f.__name__ = _n

MUTATIONS = (emd_zero, gravity_off, fatigue_off, passive_off, doubled_mass, doubled_inertia)

#: The checks each mutation is meant to trip (at least one of them must; others may too).
EXPECTED = {
    "EMD = 0": {"leg_torque_onset_delay", "arm_emd_biceps", "arm_emd_triceps"},
    "gravity off": {"leg_gravity_moment"},
    "fatigue off": {
        "leg_fatigue_rate",
        "leg_recovery_time",
        "leg_fatigue_rate_of_table_1",
        "leg_recovery_time_of_table_1",
    },
    "passive moments off": {"leg_passive_hanging", "leg_passive_extended", "leg_pendulum_damping"},
    "doubled mass and inertia": {"leg_gravity_moment", "leg_inertia"},
    "doubled joint inertia": {"leg_inertia"},
}


@pytest.fixture(scope="module")
def results():
    """Every check under every mutation (and unmutated), computed once."""
    out = {"none": checks.run_all()}
    out.update({m.__name__: checks.run_all(m) for m in MUTATIONS})
    return out


def test_the_unmutated_code_passes_every_check(results):
    failed = [str(c) for c in results["none"].values() if not c.ok]
    assert not failed, failed


def test_each_mutation_reaches_the_model():
    """The mutations change what they say (so a mutation no check catches is a gap in the
    checks)."""
    base = TrialSpec(
        name="m",
        rig=checks.LEG,
        participant=checks.LEG_PARTICIPANT,
        duration=0.01,
        stimulator=checks.RELAXED,
    )
    ref = build_simulation(base)
    assert all(
        p.delay.tau == 0.0 for mu in build_simulation(emd_zero(base)).muscles for p in mu.pools
    )
    assert all(p.delay.tau > 0.0 for mu in ref.muscles for p in mu.pools)
    assert (
        np.all(build_simulation(gravity_off(base)).model.opt.gravity == 0.0)
        and ref.model.opt.gravity[2] < -9.0
    )
    assert {
        type(p.fatigue).__name__
        for mu in build_simulation(fatigue_off(base)).muscles
        for p in mu.pools
    } == {"NoFatigue"}
    off = build_simulation(passive_off(base))
    assert all(fm.k1 == fm.B1 == fm.B3 == 0.0 for fm in off.participant.passive_moments().values())
    shank = ref.model.body("shank").id
    heavy = build_simulation(doubled_mass(base)).model
    assert heavy.body_mass[shank] == pytest.approx(2 * ref.model.body_mass[shank])
    np.testing.assert_allclose(heavy.body_inertia[shank], 2 * ref.model.body_inertia[shank])
    slow = build_simulation(doubled_inertia(base)).model
    assert slow.body_mass[shank] == ref.model.body_mass[shank]
    assert slow.dof_armature[0] > 1.0 > ref.model.dof_armature[0]


@pytest.mark.parametrize("mutation", MUTATIONS, ids=[m.__name__ for m in MUTATIONS])
def test_the_mutation_is_caught(results, mutation):
    name = mutation.__name__
    caught = [k for k, c in results[name].items() if not c.ok]
    print(f"\n{name}: caught by {', '.join(caught) or 'nothing'}")
    for k in caught:
        print(f"    {results[name][k]}")
    assert caught, f"no physics check fails with {name}"
    assert EXPECTED[name] & set(caught), (
        f"{name} is caught only by {caught}, not by any of {sorted(EXPECTED[name])}"
    )


def test_print_the_matrix(results):
    """The matrix a user sees with ``-s``: each check's measured value, unmutated and under each
    mutation ('x' where it fails)."""
    names = list(checks.CHECKS)
    columns = ["none"] + [m.__name__ for m in MUTATIONS]
    width = max(len(n) for n in names)
    lines = ["", f"{'check':<{width}}  " + "  ".join(f"{c[:14]:>15}" for c in columns)]
    for n in names:
        cells = []
        for c in columns:
            r = results[c][n]
            cells.append(f"{r.measured:>13.4g} {'x' if not r.ok else ' '}")
        lines.append(f"{n:<{width}}  " + "  ".join(cells))
    lines.append(
        "('x': outside the check's allowed interval; units and intervals in "
        "tests/physics_checks.py)"
    )
    print("\n".join(lines))
    assert all(any(not results[c][n].ok for n in names) for c in columns[1:])
