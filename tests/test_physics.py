"""The virtual participants against physiology and the papers (``tests/physics_checks.py``): each
check measures one number the way a lab would and asserts it inside the interval its sources give
(fixed numbers, never recomputed from the model). ``tests/test_mutations.py`` shows that these
checks fail when the physics they stand for is removed."""

from __future__ import annotations

import pytest

from . import physics_checks as checks


@pytest.mark.parametrize("name", list(checks.CHECKS))
def test_physics_check(name):
    check = checks.CHECKS[name]()
    print(f"\n{check}")
    assert check.ok, str(check)


@pytest.mark.parametrize("participant", checks.PAPER_001_LEGS)
@pytest.mark.parametrize(
    "name",
    [
        "leg_torque_onset_delay",
        "leg_fatigue_rate",
        "leg_recovery_time",
        "leg_fatigue_rate_of_table_1",
        "leg_recovery_time_of_table_1",
    ],
)
def test_every_paper_001_leg_has_its_delay_fatigue_and_recovery(name, participant):
    check = checks.CHECKS[name](participant=participant)
    print(f"\n{participant}: {check}")
    assert check.ok, f"{participant}: {check}"
