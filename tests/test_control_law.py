"""A user's controller written as a plain control law (``fesmj.control_law``) runs in the compiled
loop with the Python loop's record bit for bit; a plain-Python ``JointTracker`` subclass runs (in
the Python loop) and tracks; a part without a kernel says so once per run, with its cost."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

import fesmj
import fesmj.parts.pattern
from fesmj import JointTracker, LawController, Simulation, Stimulator, control_law
from fesmj.engine import compiled, compiled_parts
from fesmj.errors import ParameterError
from fesmj.parts.trajectories import Sinusoid


@control_law(sensors=("angle", "velocity"), signals=("error", "integral"), state={"integral": 0.0})
def pid(t, dt, q_d, q_d_dot, angle, velocity, integral, kp, ki, kd=0.0, offset=20.0):
    """PID around ``offset`` (mA), clipped to [0, 100] mA; the error integral is its state."""
    error = q_d - angle
    integral = integral + error * dt
    v = offset + kp * error + ki * integral + kd * (q_d_dot - velocity)
    return min(max(v, 0.0), 100.0), error, integral, integral


class PID(LawController):
    name, outputs, units, kernel = "pid", ("quadriceps",), "mA", pid


def reference():
    return Sinusoid(math.radians(10), math.radians(50), 4.0)


def simulation(controller, loop="auto", **options):
    return Simulation(
        "leg_extension",
        fesmj.load_participant("leg_extension", "subject1-rl"),
        Stimulator("amplitude", 30.0, ["quadriceps"], (0.0, 100.0), 0.1),
        controller,
        loop=loop,
        **options,
    )


def pid_controller():
    return PID(
        reference(),
        kp=40.0,
        ki=30.0,
        kd=2.0,
        sensors={"angle": "knee_angle", "velocity": "knee_velocity"},
    )


def assert_same(a, b) -> None:
    differ = [n for n in a.columns if not np.array_equal(a[n], b[n], equal_nan=True)]
    assert not differ, f"columns differ: {differ[:5]}"


def test_a_control_law_runs_compiled_and_alike():
    python, fast = simulation(pid_controller(), "python"), simulation(pid_controller(), "auto")
    assert fast._compiled is not None and not fast.warnings  # no notice: it runs compiled
    a, b = python.run(1.5), fast.run(1.5)
    assert_same(a, b)
    # the state is the error's integral, recorded both as a signal and in s
    integral = a["controller/pid/integral"]
    dt = python.stack.every[0] * python.timestep
    assert integral[-1] != 0.0
    assert fast.stack.controllers[0].s == [float(integral[-1])]
    assert np.isclose(
        integral[-1], np.sum(a["controller/pid/error"][:: python.stack.every[0]]) * dt
    )


def test_a_law_snapshot_resumes_alike_and_reset_restores_the_initial_state():
    sim = simulation(pid_controller(), "compiled")
    sim.run(0.5)
    snap = sim.snapshot()
    first = sim.run(0.5)
    sim.restore(snap)
    assert_same(first, sim.run(0.5))
    sim.reset()
    assert sim.stack.controllers[0].s == [0.0]


def test_a_law_defined_inside_a_function_runs_compiled():
    """The generated kernel is importable from fesmj whatever scope the law lives in."""

    @control_law(sensors=("knee_angle",), signals=("error",))
    def bang_bang(t, q_d, knee_angle, on=70.0):
        error = q_d - knee_angle
        return (on if error > 0.0 else 0.0), error

    class BangBang(LawController):
        name, outputs, units, kernel = "bang-bang", ("quadriceps",), "mA", bang_bang

    python = simulation(BangBang(reference(), on=60.0), "python")
    fast = simulation(BangBang(reference(), on=60.0), "compiled")
    a, b = python.run(1.0), fast.run(1.0)
    assert_same(a, b)
    assert set(np.unique(a["stim/quadriceps/command"])) <= {0.0, 60.0}
    assert bang_bang.law(0.0, 0.5, 0.25) == (70.0, 0.25)  # the plain law is kept


def test_bad_laws_and_controllers_are_parameter_errors():
    with pytest.raises(ParameterError, match="missing"):
        PID(reference(), kp=1.0)  # ki has no default
    with pytest.raises(ParameterError, match="ku"):
        PID(reference(), kp=1.0, ki=1.0, ku=3.0)
    with pytest.raises(ParameterError, match="reference"):
        PID(None, kp=1.0, ki=1.0)
    with pytest.raises(ParameterError, match="sensors"):
        PID(reference(), kp=1.0, ki=1.0, sensors={"knee": "knee_angle"})
    with pytest.raises(ParameterError, match="kp"):
        PID(reference(), kp=math.nan, ki=1.0)
    with pytest.raises(ParameterError, match="outputs"):
        simulation(PID(reference(), kp=1.0, ki=1.0, outputs=("quadriceps", "x")))
    with pytest.raises(ParameterError, match="arguments"):

        @control_law()
        def starred(t, *gains):
            return 0.0

    with pytest.raises(ParameterError, match="distinct"):
        control_law(sensors=("x",), state=("x",))
    with pytest.raises(ParameterError, match="outputs"):
        control_law(outputs=0)
    with pytest.raises(ParameterError, match="control_law"):

        class NoLaw(LawController):
            kernel = staticmethod(lambda p, s, t, ref, y, out, sig: None)

        NoLaw()


class MyPD2(JointTracker):
    """A plain-Python joint tracker (no kernel), the README's route: v = 40 mA + 80 e + 8 e'
    (mA per rad, per rad/s) within [0, 100] mA; its state (the last command) a plain attribute."""

    name, outputs, units, signal_names = "my-pd", ("quadriceps",), "mA", ("error",)

    def __init__(self, reference):
        self.reference = reference
        self.angle_sensor, self.velocity_sensor = "knee_angle", "knee_velocity"

    def reset(self):
        super().reset()
        self.last = 0.0

    def law(self, t, readings):
        q_d, q_d_dot, _ = self.reference_at(t)
        error = q_d - readings[self.iq]
        self.signals = [error]
        v = 40.0 + 80.0 * error + 8.0 * (q_d_dot - readings[self.iv])
        self.last = 0.0 if v < 0.0 else (100.0 if v > 100.0 else v)
        return [self.last]


def test_a_plain_python_joint_tracker_runs_in_the_python_loop_and_tracks():
    """It runs (no AttributeError in reset), in the Python loop with the notice, and drives the
    leg exactly as fesmj's PD with the same gains does (compiled)."""
    from fesmj.controllers import PD

    sim = simulation(MyPD2(reference()))
    assert sim._compiled is None
    assert any("MyPD2" in w and "no kernel" in w for w in sim.warnings)
    record = sim.run(4.0)
    pd = simulation(PD(reference(), 80.0, 8.0, 40.0, limits=(0.0, 100.0)), "compiled")
    built_in = pd.run(4.0)
    for column in ("stim/quadriceps/command", "joint/knee_joint/angle"):
        assert np.array_equal(record[column], built_in[column]), column
    assert np.array_equal(record["controller/my-pd/error"], built_in["controller/pd/error"])
    error = record["controller/my-pd/error"][record.time >= 2.0]
    assert math.degrees(float(np.sqrt(np.mean(error**2)))) < 12.0  # it follows the 40-deg swing
    snap = sim.snapshot()
    after = sim.run(0.5)
    sim.restore(snap)
    assert_same(after, sim.run(0.5))
    assert sim.stack.controllers[0].last == float(after["stim/quadriceps/command"][-1])


def test_the_python_loop_notice_is_said_once_per_run_with_its_cost(caplog, monkeypatch):
    monkeypatch.setattr(compiled_parts, "_NOTICED", set())
    with caplog.at_level(logging.WARNING, logger="fesmj"):
        sims = [simulation(MyPD2(reference())) for _ in range(3)]
        for sim in sims:
            compiled.set_loop(sim, "auto")
    said = [r.getMessage() for r in caplog.records if "Python step loop" in r.getMessage()]
    assert len(said) == 1, said
    assert "MyPD2" in said[0] and "fesmj.control_law" in said[0] and "3-4x" in said[0]
    assert all(any("MyPD2" in w for w in sim.warnings) for sim in sims)  # each record keeps it


RUN_WITH_WORKERS = """
import fesmj, sys
sys.path.insert(0, {tests!r})
from test_control_law import MyPD2
fesmj.register("my-pd", MyPD2, kind="controller")
legs = ("subject1-rl", "subject1-ll", "subject2-rl", "subject2-ll")
result = fesmj.scenario("leg-tracking").run(fesmj.RunOptions(
    controller="my-pd", duration=1.0, participants=legs, out="out", executor="process", workers=2
))
print(sorted(result.summary))
"""


def test_a_run_on_process_workers_says_the_notice_once(tmp_path):
    """Four trials on two forked workers: one notice (the driver's probe says it before forking),
    not one per trial or per worker."""
    import subprocess
    import sys
    from pathlib import Path

    code = RUN_WITH_WORKERS.format(tests=str(Path(__file__).parent))
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert "subject2-ll/my-pd" in proc.stdout
    assert proc.stderr.count("running the Python step loop") == 1, proc.stderr


def half_wave(p, t, readings, values, commands, signals) -> None:
    """Kernel of :class:`HalfWave`: every channel gets ``p[0]`` x the positive part of the input
    ``drive``; the signal is that positive part."""
    v = values[0] if values[0] > 0.0 else 0.0
    signals[0] = v
    for c in range(len(commands)):
        commands[c] = p[0] * v


class HalfWave(fesmj.parts.pattern.Pattern):
    """A user's stimulation pattern with a kernel of its own (defined here, outside fesmj)."""

    inputs, signal_names = ("drive",), ("rectified",)
    kernel = staticmethod(half_wave)

    def __init__(self, gain: float):
        self.gain = gain

    def kernel_params(self) -> list[float]:
        return [self.gain]

    def apply(self, t, readings, values, commands) -> None:
        half_wave(self.kernel_params(), t, readings, values, commands, self.signals)


@control_law(sensors=("knee_angle",))
def drive(t, q_d, knee_angle, kp=150.0):
    return kp * (q_d - knee_angle)


class Drive(LawController):
    name, outputs, units, kernel = "drive", ("drive",), "mA", drive


def test_a_users_pattern_with_a_kernel_runs_compiled_and_alike():
    """No list of fesmj's pattern types: a pattern that provides a kernel runs compiled, driven by
    a control law through its input."""
    python = simulation(Drive(reference()), "python", pattern=HalfWave(0.5))
    fast = simulation(Drive(reference()), "auto", pattern=HalfWave(0.5))
    assert fast._compiled is not None and not fast.warnings
    a, b = python.run(1.0), fast.run(1.0)
    assert_same(a, b)
    assert np.array_equal(a["stim/quadriceps/command"], 0.5 * a["pattern/rectified"])
