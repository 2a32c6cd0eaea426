"""A diverging simulation stops with the time and the state; a failing part is named with the
simulated time (the error's attributes, beyond the messages the bad-input table of
``tests/test_bad_inputs.py`` checks)."""

from __future__ import annotations

import math

import mujoco
import pytest

from fesmj import (
    ComponentError,
    ControllerOutputError,
    OpenLoop,
    Participant,
    Simulation,
    SimulationDivergedError,
)
from fesmj.rig.rig import load_spec

from .conftest import LEG, leg_stimulator


def test_a_diverging_simulation_stops_with_time_and_state(leg_participant, tmp_path, monkeypatch):
    """A muscle a billion times too strong on a knee without its stop spins the shank up until
    MuJoCo flags the state: the trial stops with the time and the state, it does not go on."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT next to the process
    muscles = {"quadriceps": dict(leg_participant.muscles["quadriceps"], max_force=1e12)}
    strong = Participant("hulk", muscles, leg_participant.joints)
    spec = load_spec(LEG)
    spec.joint("knee_joint").limited = mujoco.mjtLimited.mjLIMITED_FALSE
    sim = Simulation(
        spec, strong, leg_stimulator(), OpenLoop({"quadriceps": lambda t: 80.0 if t > 0.1 else 0.0})
    )
    with pytest.raises(SimulationDivergedError) as info:
        sim.run(5.0)
    err = info.value
    assert 0.1 < err.time < 5.0 and "t = " in str(err)
    assert "joint/knee_joint/angle" in err.state


def test_a_controller_returning_nan_is_named(leg_participant):
    sim = Simulation(
        LEG,
        leg_participant,
        leg_stimulator(),
        OpenLoop({"quadriceps": lambda t: math.nan if t > 0.05 else 1}),
    )
    with pytest.raises(
        ControllerOutputError,
        match="controller 'open-loop' .* at t = 0.0510 s: output 'quadriceps' is nan",
    ) as info:
        sim.run(0.1)
    assert (
        info.value.controller == "open-loop"
        and info.value.output == "quadriceps"
        and info.value.time == pytest.approx(0.051)
    )


def test_a_part_that_raises_is_named_with_the_time(leg_participant):
    def command(t):
        if t >= 0.02:
            raise KeyError("lookup table")
        return 10.0

    sim = Simulation(
        LEG, leg_participant, leg_stimulator(), OpenLoop({"quadriceps": command}, units="mA")
    )
    with pytest.raises(ComponentError) as info:
        sim.run(0.1)
    err = info.value
    assert err.part == "controller/open-loop (OpenLoop)"  # the part whose command function raised
    assert err.time == pytest.approx(0.02) and isinstance(err.__cause__, KeyError)
    assert sim.time == pytest.approx(0.02)  # the simulation stopped at the step that raised


def test_errors_cross_process_boundaries_whole():
    """An error raised in a worker reaches the main process with its type, message and fields (the
    default Exception pickling calls __init__ with the message alone and breaks the process
    pool)."""
    import pickle

    from fesmj.errors import ParameterError, UnknownNameError

    for error in (
        ParameterError("duration", 1e-9, ">= one physics step"),
        UnknownNameError("scenario", "x", ["a"]),
        ControllerOutputError("bad", "pd", "quadriceps", 1.5),
        ComponentError("controller/pd", 2.0, ValueError("v")),
    ):
        copy = pickle.loads(pickle.dumps(error))
        assert type(copy) is type(error) and str(copy) == str(error)
        assert {k: str(v) for k, v in vars(copy).items()} == {
            k: str(v) for k, v in vars(error).items()
        }
