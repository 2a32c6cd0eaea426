"""Shared fixtures: the leg participant and small builders used across the tests."""

from __future__ import annotations

import dataclasses
import math
import os

import pytest

os.environ.setdefault("MUJOCO_GL", "disable")  # dm_control: no OpenGL needed to compile models

from fesmj import OpenLoop, Simulation, Stimulator, load_participant
from fesmj.interrupts import Interrupted

LEG = "leg_extension"


def _stop_the_session_on_ctrl_c():
    """Ctrl-C during a test whose run is inside fesmj's signal handling (:func:`fesmj.interrupts.
    handled`, or a worker's interruption seen by the driver) raises
    :class:`~fesmj.interrupts.Interrupted`, a ``SystemExit``; pytest records a ``SystemExit`` in a
    test as that test's failure and goes on with the next one, so Ctrl-C would not stop the suite.
    Re-raised as ``KeyboardInterrupt``, it ends the session at once with pytest's summary."""
    try:
        return (yield)
    except Interrupted as exc:
        raise KeyboardInterrupt(f"{exc.name} during a test") from exc


pytest_runtest_setup = pytest.hookimpl(wrapper=True)(_stop_the_session_on_ctrl_c)
pytest_runtest_call = pytest.hookimpl(wrapper=True)(_stop_the_session_on_ctrl_c)
pytest_runtest_teardown = pytest.hookimpl(wrapper=True)(_stop_the_session_on_ctrl_c)


def paper_001_model(participant):
    """``participant`` with paper 001's muscle model exactly (eqs 5-7): no frequency response and
    no fatigue slowing, so its pools run MuJoCo's native delay and activation and follow the
    closed forms the component tests check."""
    muscles = {
        name: {k: v for k, v in m.items() if k not in ("frequency", "activation_slowing")}
        for name, m in participant.muscles.items()
    }
    return dataclasses.replace(participant, muscles=muscles)


@pytest.fixture(scope="session")
def leg_participant():
    """subject1-rl with paper 001's muscle model (:func:`paper_001_model`)."""
    return paper_001_model(load_participant(LEG, "subject1-rl"))


def leg_stimulator(frequency: float = 30.0, **kw) -> Stimulator:
    kw.setdefault("device_range", (0.0, 100.0))
    kw.setdefault("resolution", 0.1)
    return Stimulator("amplitude", frequency, ["quadriceps"], **kw)


def open_loop_leg(
    participant, command, *, frequency: float = 30.0, duration: float | None = None, **sim_kw
) -> Simulation:
    """A leg simulation driven by ``command(t)`` (mA) on the quadriceps channel."""
    sim = Simulation(
        LEG,
        participant,
        leg_stimulator(frequency),
        OpenLoop({"quadriceps": command}, units="mA"),
        **sim_kw,
    )
    if duration is not None:
        sim.run(duration)
    return sim


class FakeRig:
    """What a controller's ``bind`` reads from a rig: sensor names (and no MuJoCo model)."""

    model = None

    def __init__(self, sensors=("knee_angle", "knee_velocity")):
        self.sensor_names = list(sensors)

    def sensor_index(self, name):
        return self.sensor_names.index(name)


def deg(x: float) -> float:
    return math.radians(x)


def assert_kernel_is_pure(ctl, readings, start: int, dt: float = 0.001) -> None:
    """A bound kernel controller's kernel reads only its arguments and writes only s, out and
    signals: from step ``start`` on, two calls from copies of the same p, s and inputs give the same
    outputs, signals and next state, leave p, the reference and the readings alone, and equal what
    the controller's ``compute`` gives."""
    kernel = type(ctl).kernel
    for k in range(start, len(readings)):
        t = k * dt
        ref = ctl.reference_at(t)
        results = []
        for _ in range(2):
            p, s, y, r = (
                list(ctl.p),
                list(ctl.s),
                list(readings[k]),
                None if ref is None else tuple(ref),
            )
            out, sig = [0.0] * len(ctl.outputs), [0.0] * len(ctl.signal_names)
            kernel(p, s, t, r, y, out, sig)
            assert (
                p == ctl.p and y == list(readings[k]) and r == (None if ref is None else tuple(ref))
            )
            results.append((out, sig, s))
        assert results[0] == results[1]
        out, sig, s = results[0]
        assert out == list(ctl.compute(t, readings[k])) and sig == ctl.signals and s == ctl.s
