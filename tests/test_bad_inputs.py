"""The table of bad inputs: every one, from the command line or the Python API, gives a typed fesmj
error whose message names the parameter, the value and what is allowed, and never a traceback of
a bare Python exception; values that are legal but suspicious give a clear warning, in the output
and in the record's metadata. Add a row for every bad input found."""

from __future__ import annotations

import contextlib
import io
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from fesmj import (
    ComponentError,
    Controller,
    ControllerOutputError,
    Event,
    ModelFileError,
    OpenLoop,
    ParameterError,
    Participant,
    Simulation,
    SimulationDivergedError,
    Stimulator,
    UnknownNameError,
    load_participant,
)
from fesmj.cli import main
from fesmj.controllers import PD, RISE
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import TrialSpec, build_simulation
from fesmj.fit.tuning import parse_constraint
from fesmj.participant import participants_dir
from fesmj.parts.muscle import (
    ElectromechanicalDelay,
    FirstOrderActivation,
    LinearRecruitment,
    RienerFatigue,
)
from fesmj.parts.sensors import Encoder, EncoderVelocity, GaussianNoise
from fesmj.parts.trajectories import Sinusoid, Steps
from fesmj.rig.rig import Rig

LEG, ARM = "leg_extension", "arm_orthosis"
REF = Sinusoid(0.1, 0.5, 4.0)


def leg() -> Participant:
    return load_participant(LEG, "subject1-rl")


def stim(**kw: Any) -> Stimulator:
    args = (
        dict(
            modulation="amplitude",
            frequency=30.0,
            channels=["quadriceps"],
            device_range=(0.0, 100.0),
            resolution=0.1,
        )
        | kw
    )
    return Stimulator(**args)


def sim(*controllers: Controller, **kw: Any) -> Simulation:
    return Simulation(
        LEG, leg(), kw.pop("stimulator", None) or stim(), list(controllers) or None, **kw
    )


def spec(**kw: Any) -> TrialSpec:
    args = (
        dict(
            name="t",
            rig=LEG,
            participant="subject1-rl",
            duration=0.1,
            stimulator=dict(
                modulation="amplitude",
                frequency=30.0,
                channels=["quadriceps"],
                device_range=[0.0, 100.0],
                resolution=0.1,
            ),
        )
        | kw
    )
    return TrialSpec(**args)


def participant_file(tmp: Path, old: str, new: str) -> Path:
    text = (participants_dir(LEG) / "subject1-rl.toml").read_text()
    assert old in text
    path = tmp / "edited.toml"
    path.write_text(text.replace(old, new, 1))
    return path


class Returns(OpenLoop):
    """A controller whose law returns ``value`` whatever its outputs."""

    def __init__(self, value: Any):
        super().__init__({"quadriceps": lambda t: 0.0})
        self.value = value

    def law(self, t, readings):
        return self.value


class ShortSignals(Controller):
    outputs, signal_names = ("quadriceps",), ("a", "b")

    def law(self, t, readings):
        self.signals = [1.0]
        return [0.0]


class DividesByZero(Controller):
    outputs = ("quadriceps",)

    def law(self, t, readings):
        return [1.0 / (0.05 - round(t, 3)) if t < 0.05 else 1.0 / 0.0]


class Fatigue:
    """A custom fatigue stage: ``mode`` "raise" (raises in advance), "nan" (sets phi = NaN)."""

    def __init__(self, mode: str):
        self.mode, self.phi = mode, 1.0

    def bind(self, dt):
        self.phi = 1.0

    def advance(self, x):
        if x > 0.01:
            if self.mode == "raise":
                raise RuntimeError("custom stage failed")
            self.phi = math.nan


class NoPhi:
    def bind(self, dt):
        pass

    def advance(self, x):
        pass


def custom_fatigue(stage: Any) -> Simulation:
    mu = leg().build_muscles()[0]
    mu.pools[0].fatigue = stage
    return Simulation(
        LEG, leg(), stim(), OpenLoop({"quadriceps": lambda t: 60.0}, units="mA"), muscles=[mu]
    )


def cli(*args: str) -> Callable[[Path], tuple[int, str]]:
    """A command line, run in process from the test's folder (``{tmp}`` is replaced by it)."""

    def run(tmp: Path) -> tuple[int, str]:
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main([a.replace("{tmp}", str(tmp)) for a in args])
            except SystemExit as exc:  # argparse's own errors (a wrong type, a wrong choice)
                code = exc.code
        return code, err.getvalue()

    return run


@dataclass(frozen=True)
class Case:
    id: str
    run: Callable[[Path], Any]
    error: type[Exception] | None  # None: a command line that must exit 2 with a message
    says: tuple[str, ...]  # substrings of the message (the parameter, the value, the range)


def case(id: str, run: Callable[[Path], Any], error: type[Exception] | None, *says: str) -> Case:
    return Case(id, run, error, says)


RUN = (
    "run",
    "leg-tracking",
    "--rerun",
    "none",
    "--no-progress",
    "--no-figures",
    "--out",
    "{tmp}/out",
)

CASES = [
    # ---- command line
    case(
        "cli-unknown-scenario",
        cli("run", "no-such-scenario"),
        None,
        "unknown scenario 'no-such-scenario'",
        "leg-tracking",
    ),
    case(
        "cli-unknown-controller",
        cli(*RUN, "--controller", "mpc"),
        None,
        "'mpc'",
        "choose one of",
        "rise",
    ),
    case(
        "cli-empty-controller",
        cli(*RUN, "--controller", ""),
        None,
        "'controller' = ''",
        "controller name",
    ),
    case("cli-negative-seed", cli(*RUN, "--seed", "-1"), None, "'seed' = -1", "integer >= 0"),
    case("cli-fractional-seed", cli(*RUN, "--seed", "1.7"), None, "--seed", "'1.7'"),
    case("cli-out-is-a-file", cli(*RUN[:-1], "{tmp}/file"), None, "'out'", "file", "not a file"),
    case(
        "cli-out-unwritable",
        cli(*RUN[:-1], "/proc/fesmj-test"),
        None,
        "'out'",
        "/proc",
        "can create and write",
    ),
    case("cli-out-empty", cli(*RUN[:-1], ""), None, "'out' = ''", "folder path"),
    case("cli-duration-zero", cli(*RUN, "--duration", "0"), None, "'duration' = 0", "(0, 21600]"),
    case(
        "cli-duration-negative",
        cli(*RUN, "--duration", "-3"),
        None,
        "'duration' = -3",
        "(0, 21600]",
    ),
    case(
        "cli-duration-below-a-step",
        cli(*RUN, "--duration", "1e-9"),
        None,
        "'duration' = 1e-09",
        "one physics step",
    ),
    case("cli-duration-huge", cli(*RUN, "--duration", "1e12"), None, "'duration'", "(0, 21600]"),
    case(
        "cli-duration-nan", cli(*RUN, "--duration", "nan"), None, "'duration' = nan", "seconds in"
    ),
    case(
        "cli-duration-inf", cli(*RUN, "--duration", "inf"), None, "'duration' = inf", "seconds in"
    ),
    case("cli-duration-not-a-number", cli(*RUN, "--duration", "ten"), None, "--duration", "'ten'"),
    case(
        "cli-duration-fixed-protocol",
        cli(
            "run", "leg-identification", "--rerun", "none", "--duration", "5", "--out", "{tmp}/out"
        ),
        None,
        "'duration' = 5.0",
        "fixed durations",
    ),
    case(
        "cli-unknown-participant",
        cli(*RUN, "--participant", "nobody"),
        None,
        "'nobody'",
        "subject1-rl",
    ),
    case(
        "cli-participant-twice",
        cli(*RUN, "--participant", "subject1-rl", "--participant", "subject1-rl"),
        None,
        "'--participant'",
        "each participant once",
    ),
    case(
        "cli-rerun-unknown-mode",
        cli("run", "leg-tracking", "--rerun", "movie"),
        None,
        "'--rerun' = 'movie'",
        "spawn | save",
    ),
    case(
        "cli-rerun-save-not-rrd",
        cli("run", "leg-tracking", "--rerun", "save", "{tmp}/x.txt"),
        None,
        "'--rerun save'",
        "x.txt",
        "ending in .rrd",
    ),
    case(
        "cli-rerun-without-mode",
        cli("run", "leg-tracking", "--rerun"),
        None,
        "'--rerun' = None",
        "spawn | save",
    ),
    case("cli-workers-zero", cli(*RUN, "--workers", "0"), None, "'workers' = 0", "integer >= 1"),
    case(
        "cli-unknown-executor",
        cli(*RUN, "--executor", "gpu"),
        None,
        "--executor",
        "'gpu'",
        "serial",
    ),
    case(
        "cli-sweep-setting-without-values",
        cli("sweep", "leg-tracking", "--set", "rise.ks", "--out", "{tmp}/s"),
        None,
        "rise.ks",
        "ADDRESS=V1,V2",
    ),
    case(
        "cli-sweep-unknown-parameter",
        cli(
            "sweep",
            "leg-tracking",
            "--duration",
            "0.1",
            "--set",
            "rise.kq=1,2",
            "--out",
            "{tmp}/s",
            "--executor",
            "serial",
        ),
        None,
        "'kq'",
        "ks",
    ),
    case(
        "cli-sweep-unknown-controller",
        cli(
            "sweep",
            "leg-tracking",
            "--duration",
            "0.1",
            "--set",
            "mpc.k=1",
            "--out",
            "{tmp}/s",
            "--executor",
            "serial",
        ),
        None,
        "'mpc'",
        "rise",
    ),
    case(
        "cli-sweep-a-scenario-that-fits-its-trials",
        cli(
            "sweep",
            "async-ripple",
            "--participant",
            "downey-ripple-a",
            "--out",
            "{tmp}/s",
            "--executor",
            "serial",
        ),
        None,
        "'async-ripple'",
        "fesmj run",
    ),
    case("cli-no-command", cli(), None, "required"),
    # ---- run options (the Python API of a scenario run)
    case(
        "options-fractional-seed",
        lambda tmp: RunOptions(seed=1.7),
        ParameterError,
        "'seed' = 1.7",
        "integer >= 0",
    ),
    case("options-bool-seed", lambda tmp: RunOptions(seed=True), ParameterError, "'seed' = True"),
    case(
        "options-duration-string",
        lambda tmp: RunOptions(duration="30"),
        ParameterError,
        "'duration' = '30'",
    ),
    case(
        "options-participants-string",
        lambda tmp: RunOptions(participants="S1"),
        ParameterError,
        "'participants'",
        "sequence of participant names",
    ),
    case(
        "options-executor",
        lambda tmp: RunOptions(executor="gpu"),
        ParameterError,
        "'executor' = 'gpu'",
        "process",
    ),
    case(
        "options-rerun",
        lambda tmp: RunOptions(rerun="movie"),
        ParameterError,
        "'rerun' = 'movie'",
        "spawn",
    ),
    case(
        "options-rerun-path",
        lambda tmp: RunOptions(rerun="save", rerun_path="a.txt"),
        ParameterError,
        "'rerun_path' = 'a.txt'",
        ".rrd",
    ),
    case("options-csv", lambda tmp: RunOptions(csv="yes"), ParameterError, "'csv' = 'yes'", "True"),
    case(
        "options-bind", lambda tmp: RunOptions(bind=""), ParameterError, "'bind' = ''", "127.0.0.1"
    ),
    case(
        "options-out-file",
        lambda tmp: RunOptions(out=tmp / "file"),
        ParameterError,
        "'out'",
        "not a file",
    ),
    # ---- participants
    case(
        "participant-unknown-rig",
        lambda tmp: load_participant("lego", "S1"),
        UnknownNameError,
        "unknown rig 'lego'",
        "leg_extension",
    ),
    case(
        "participant-unknown-name",
        lambda tmp: load_participant(LEG, "nobody"),
        UnknownNameError,
        "'nobody'",
        "subject1-rl",
    ),
    case(
        "participant-missing-file",
        lambda tmp: load_participant(LEG, tmp / "none.toml"),
        ModelFileError,
        "none.toml",
    ),
    case(
        "participant-not-toml",
        lambda tmp: load_participant(LEG, participant_file(tmp, "[muscles", "[[muscles")),
        ModelFileError,
        "not valid TOML",
    ),
    case(
        "participant-optimal-pose-number",
        lambda tmp: load_participant(
            LEG,
            participant_file(tmp, "optimal_pose = { knee_joint = 0.5236 }", "optimal_pose = 0.5"),
        ),
        ParameterError,
        "optimal_pose",
        "0.5",
    ),
    case(
        "participant-negative-emd",
        lambda tmp: Participant("bad", {"quadriceps": dict(leg().muscles["quadriceps"], emd=-0.1)}),
        ParameterError,
        "'muscles.quadriceps.emd' = -0.1",
        ">= 0",
    ),
    case(
        "participant-missing-max-force",
        lambda tmp: Participant(
            "bad",
            {
                "quadriceps": {
                    k: v for k, v in leg().muscles["quadriceps"].items() if k != "max_force"
                }
            },
        ),
        ParameterError,
        "muscles.quadriceps.max_force",
    ),
    case(
        "participant-misspelt-key",
        lambda tmp: Participant(
            "bad", {"quadriceps": dict(leg().muscles["quadriceps"], treshold=3.0)}
        ),
        ParameterError,
        "treshold",
    ),
    case(
        "participant-override-unknown",
        lambda tmp: leg().with_overrides({"muscles.quadriceps.max_forse": 1.0}),
        ParameterError,
        "max_forse",
        "max_force",
    ),
    # ---- muscle stages
    case(
        "recruitment-threshold-at-saturation",
        lambda tmp: LinearRecruitment(80.0, 80.0),
        ParameterError,
        "'saturation' = 80.0",
        "> threshold (80)",
    ),
    case(
        "recruitment-nan",
        lambda tmp: LinearRecruitment(math.nan, 80.0),
        ParameterError,
        "'threshold' = nan",
    ),
    case(
        "delay-negative",
        lambda tmp: ElectromechanicalDelay(-0.01),
        ParameterError,
        "'emd' = -0.01",
        ">= 0",
    ),
    case(
        "activation-rate-zero", lambda tmp: FirstOrderActivation(0.0), ParameterError, "rate", "> 0"
    ),
    case(
        "fatigue-min-fitness",
        lambda tmp: RienerFatigue(30.0, 60.0, 1.5),
        ParameterError,
        "min_fitness",
        "1.5",
    ),
    case(
        "fatigue-time-negative",
        lambda tmp: RienerFatigue(-30.0, 60.0, 0.2),
        ParameterError,
        "fatigue_time",
        "-30",
    ),
    case(
        "custom-stage-without-phi",
        lambda tmp: custom_fatigue(NoPhi()),
        ParameterError,
        "muscles['quadriceps'].pools[0].fatigue",
        "NoPhi",
        "missing phi",
    ),
    case(
        "custom-stage-raises",
        lambda tmp: custom_fatigue(Fatigue("raise")).run(0.3),
        ComponentError,
        "muscle/quadriceps/pool0.fatigue (Fatigue)",
        "RuntimeError: custom stage failed",
        "at t = 0.06",
    ),
    case(
        "custom-stage-nan-fatigue",
        lambda tmp: custom_fatigue(Fatigue("nan")).run(0.3),
        SimulationDivergedError,
        "first in muscle/quadriceps/fatigue",
        "t = 0.06",
    ),
    # ---- controllers and references
    case(
        "rise-negative-gain",
        lambda tmp: RISE(REF, ks=-1.0, alpha1=1.0, alpha2=1.0, beta=1.0),
        ParameterError,
        "'ks' = -1.0",
    ),
    case(
        "rise-nan-gain",
        lambda tmp: RISE(REF, ks=1.0, alpha1=math.nan, alpha2=1.0, beta=1.0),
        ParameterError,
        "'alpha1' = nan",
    ),
    case(
        "rise-negative-start",
        lambda tmp: RISE(REF, ks=1.0, alpha1=1.0, alpha2=1.0, beta=1.0, nu0=-5.0),
        ParameterError,
        "'nu0' = -5.0",
    ),
    case(
        "tuning-constraint-malformed",
        lambda tmp: parse_constraint("leg-step-load:steady_state_error_low_deg<1"),
        ParameterError,
        "'constraint'",
        "SCENARIO:METRIC<=LIMIT",
    ),
    case("pd-negative-gain", lambda tmp: PD(REF, kp=-0.5, kd=1.0), ParameterError, "'kp' = -0.5"),
    case(
        "spec-edit-gravity-scalar",
        lambda tmp: Rig(LEG, spec_edits=[["set_gravity", {"gravity": 9.81}]]),
        ParameterError,
        "'gravity' = 9.81",
        "three finite numbers",
    ),
    case(
        "spec-edit-inertia-below-armature",
        lambda tmp: Rig(LEG, spec_edits=[["scale_joint_inertia", {"factor": 0.5}]]),
        ParameterError,
        "'factor' = 0.5",
        "armature",
    ),
    case(
        "spec-edit-lock-unknown-joint",
        lambda tmp: Rig(LEG, spec_edits=[["lock_joint", {"joint": "hip", "angle": 0.1}]]),
        UnknownNameError,
        "unknown joint 'hip'",
    ),
    case(
        "sinusoid-high-below-low",
        lambda tmp: Sinusoid(0.5, 0.1, 4.0),
        ParameterError,
        "'high' = 0.1",
        "> low (0.5)",
    ),
    case(
        "sinusoid-period-zero",
        lambda tmp: Sinusoid(0.1, 0.5, 0.0),
        ParameterError,
        "'period' = 0.0",
        "> 0",
    ),
    case(
        "steps-unsorted-times",
        lambda tmp: Steps([0.0, 2.0, 1.0], [0.1, 0.2, 0.3]),
        ParameterError,
        "times",
    ),
    case(
        "controller-two-commands-for-one-output",
        lambda tmp: sim(Returns([40.0, 41.0])).run(0.01),
        ControllerOutputError,
        "returned 2 values for its 1 outputs",
        "t = 0.0000 s",
    ),
    case(
        "controller-empty-list",
        lambda tmp: sim(Returns([])).run(0.01),
        ControllerOutputError,
        "returned 0 values",
    ),
    case(
        "controller-none",
        lambda tmp: sim(Returns(None)).run(0.01),
        ControllerOutputError,
        "returned None",
    ),
    case(
        "controller-scalar",
        lambda tmp: sim(Returns(40.0)).run(0.01),
        ControllerOutputError,
        "returned 40.0",
    ),
    case(
        "controller-string",
        lambda tmp: sim(Returns(["40"])).run(0.01),
        ControllerOutputError,
        "output 'quadriceps' is '40'",
    ),
    case(
        "controller-inf",
        lambda tmp: sim(Returns([math.inf])).run(0.01),
        ControllerOutputError,
        "is inf",
    ),
    case(
        "controller-short-signals",
        lambda tmp: sim(ShortSignals()).run(0.01),
        ControllerOutputError,
        "self.signals has 1 values for the 2 signal_names",
    ),
    case(
        "controller-law-raises",
        lambda tmp: sim(DividesByZero()).run(0.1),
        ComponentError,
        "controller/controller (DividesByZero)",
        "ZeroDivisionError",
        "at t = 0.05",
    ),
    case(
        "controller-unknown-sensor",
        lambda tmp: sim(PD(REF, 1.0, 1.0, angle_sensor="hip_angle")),
        UnknownNameError,
        "sensor 'hip_angle'",
        "knee_angle",
    ),
    case(
        "controller-units-mismatch",
        lambda tmp: sim(
            RISE(REF, ks=1.0, alpha1=1.0, alpha2=1.0, beta=1.0),
            stimulator=stim(modulation="pulse_width", device_range=(20.0, 500.0), resolution=1.0),
        ),
        ParameterError,
        "units",
        "'us'",
    ),
    case(
        "controllers-share-an-output",
        lambda tmp: Simulation(
            LEG,
            leg(),
            stim(),
            {
                "a": OpenLoop({"quadriceps": lambda t: 0.0}),
                "b": OpenLoop({"quadriceps": lambda t: 1.0}),
            },
        ),
        ParameterError,
        "controller 'a' drives 'quadriceps'",
    ),
    case(
        "controller-unknown-output",
        lambda tmp: sim(OpenLoop({"hamstrings": lambda t: 0.0})),
        ParameterError,
        "hamstrings",
    ),
    # ---- stimulator
    case(
        "stimulator-modulation",
        lambda tmp: stim(modulation="frequency"),
        ParameterError,
        "'modulation' = 'frequency'",
    ),
    case(
        "stimulator-negative-frequency",
        lambda tmp: stim(frequency=-30.0),
        ParameterError,
        "'frequency' = -30.0",
    ),
    case(
        "stimulator-frequency-above-step-rate",
        lambda tmp: sim(stimulator=stim(frequency=2000.0)),
        ParameterError,
        "'frequency' = 2000.0",
        "1 / timestep",
    ),
    case(
        "stimulator-comfort-above-range",
        lambda tmp: stim(comfort_limit=120.0),
        ParameterError,
        "'comfort_limit' = 120.0",
    ),
    case(
        "stimulator-range-reversed",
        lambda tmp: stim(device_range=(100.0, 10.0)),
        ParameterError,
        "'device_range'",
    ),
    case(
        "stimulator-resolution-above-maximum",
        lambda tmp: stim(resolution=200.0),
        ParameterError,
        "'resolution' = 200.0",
    ),
    case(
        "stimulator-resolution-above-comfort",
        lambda tmp: stim(resolution=50.0, comfort_limit=40.0),
        ParameterError,
        "'resolution' = 50.0",
        "comfort limit of channel 'quadriceps' (40)",
        "never delivers",
    ),
    case("stimulator-no-channels", lambda tmp: stim(channels=[]), ParameterError, "'channels'"),
    case(
        "stimulator-duplicate-channels",
        lambda tmp: stim(channels=["a", "a"]),
        ParameterError,
        "distinct",
    ),
    case(
        "stimulator-phase-one",
        lambda tmp: stim(phases=[1.0]),
        ParameterError,
        "'phases[0]' = 1.0",
        "[0, 1)",
    ),
    case(
        "stimulator-unknown-channel",
        lambda tmp: sim(stimulator=stim(channels=["quads"])),
        UnknownNameError,
        "quads",
    ),
    # ---- simulation and models
    case(
        "simulation-unknown-model",
        lambda tmp: Simulation("lego", leg(), stim()),
        UnknownNameError,
        "unknown model 'lego'",
        "leg_extension",
    ),
    case(
        "simulation-missing-mjcf",
        lambda tmp: Simulation(tmp / "missing.xml", leg(), stim()),
        ModelFileError,
        "missing.xml",
    ),
    case(
        "simulation-bad-mjcf",
        lambda tmp: (
            (tmp / "bad.xml").write_text("<mujoco><worldbody><geom type='x'/></worldbody></mujoco>")
            and Simulation(tmp / "bad.xml", leg(), stim())
        ),
        ModelFileError,
        "bad.xml",
    ),
    case(
        "simulation-timestep-zero",
        lambda tmp: sim(timestep=0.0),
        ParameterError,
        "'timestep' = 0.0",
        "> 0",
    ),
    case(
        "simulation-control-period",
        lambda tmp: sim(control_period=0.0025),
        ParameterError,
        "'control_period' = 0.0025",
        "whole multiple",
    ),
    case("simulation-negative-seed", lambda tmp: sim(seed=-1), ParameterError, "'seed' = -1"),
    case("simulation-fractional-seed", lambda tmp: sim(seed=1.7), ParameterError, "'seed' = 1.7"),
    case(
        "simulation-run-below-a-step",
        lambda tmp: sim().run(1e-9),
        ParameterError,
        "'duration' = 1e-09",
        "one physics step",
    ),
    case(
        "simulation-run-negative", lambda tmp: sim().run(-1.0), ParameterError, "'duration' = -1.0"
    ),
    case(
        "simulation-unknown-muscle",
        lambda tmp: Simulation(ARM, leg(), stim()),
        UnknownNameError,
        "quadriceps",
    ),
    case(
        "simulation-measurement-unknown-sensor",
        lambda tmp: sim(measurements={"hip": Encoder(1024)}),
        UnknownNameError,
        "'hip'",
    ),
    case("encoder-counts-zero", lambda tmp: Encoder(0), ParameterError, "counts_per_rev"),
    case(
        "encoder-velocity-tau-negative",
        lambda tmp: EncoderVelocity("knee_angle", tau=-1.0),
        ParameterError,
        "tau",
    ),
    case("noise-negative", lambda tmp: GaussianNoise(-1.0), ParameterError, "'std' = -1.0", ">= 0"),
    case(
        "snapshot-of-another-rig",
        lambda tmp: Simulation(
            ARM,
            load_participant(ARM, "S1"),
            stim(
                modulation="pulse_width",
                channels=["biceps", "triceps"],
                device_range=(20.0, 500.0),
                resolution=1.0,
            ),
        ).restore(sim().snapshot()),
        ParameterError,
        "snapshot",
    ),
    case("event-without-name", lambda tmp: Event.from_data({"at": 1.0}), ParameterError, "name"),
    case(
        "event-unknown-action",
        lambda tmp: Event.from_data({"name": "e", "actions": [{"type": "explode"}]}),
        UnknownNameError,
        "'explode'",
    ),
    # ---- trials as data
    case(
        "spec-duration-zero",
        lambda tmp: spec(duration=0.0),
        ParameterError,
        "'duration' = 0.0",
        "(0, 21600]",
    ),
    case(
        "spec-duration-huge",
        lambda tmp: spec(duration=1e12),
        ParameterError,
        "'duration'",
        "(0, 21600]",
    ),
    case(
        "spec-not-json",
        lambda tmp: spec(tags={"f": object()}),
        ParameterError,
        "TrialSpec.tags",
        "plain JSON",
    ),
    case(
        "spec-duplicate-controller-names",
        lambda tmp: spec(controllers=[{"name": "a", "type": "pd"}, {"name": "a", "type": "pd"}]),
        ParameterError,
        "one distinct 'name' per controller",
    ),
    case(
        "spec-unknown-address",
        lambda tmp: spec().with_values({"nothing": 1}),
        UnknownNameError,
        "'nothing'",
    ),
    case(
        "spec-unknown-component",
        lambda tmp: build_simulation(spec(controllers=[{"name": "a", "type": "mpc"}])),
        UnknownNameError,
        "'mpc'",
    ),
    case(
        "spec-component-bad-arguments",
        lambda tmp: build_simulation(spec(controllers=[{"name": "a", "type": "pd", "kq": 1}])),
        ParameterError,
        "component 'pd'",
        "kq",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_bad_input_gives_a_typed_error_that_names_it(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT next to the process
    (tmp_path / "file").write_text("")
    if case.error is None:
        code, err = case.run(tmp_path)
        assert code == 2 and "Traceback" not in err, err
        message = err
    else:
        with pytest.raises(case.error) as info:
            case.run(tmp_path)
        message = str(info.value)
    for text in case.says:
        assert text in message, message


def test_the_table_is_large_and_its_ids_distinct():
    assert len(CASES) >= 60 and len({c.id for c in CASES}) == len(CASES)


# ---- legal but suspicious: a warning in the output and in the record


def warned(run: Callable[[], Simulation], caplog) -> tuple[list[str], list[str]]:
    with caplog.at_level(logging.WARNING, logger="fesmj"):
        s = run()
        record = s.record()
    return [r.getMessage() for r in caplog.records], record.meta["warnings"]


WARNINGS = [
    (
        "reference-beyond-the-joint-range",
        lambda: _ran(sim(PD(Sinusoid(0.1, 3.0, 4.0), 1.0, 1.0)), 2.0),
        [
            "reference spans 5.7 to 171.9 deg",
            "beyond the range of joint 'knee_joint'",
            "-20.1 to 90.0 deg",
        ],
    ),
    (
        "coarse-resolution",
        lambda: _ran(sim(stimulator=stim(resolution=10.0, comfort_limit=60.0)), 0.01),
        ["resolution 10 mA leaves 6 levels", "comfort limit 60 mA"],
    ),
    (
        "duration-below-a-control-period",
        lambda: _ran(
            sim(OpenLoop({"quadriceps": lambda t: 0.0}, units="mA"), control_period=0.01), 0.005
        ),
        ["duration 0.005 s is shorter than a control period (0.01 s)"],
    ),
]


def _ran(s: Simulation, duration: float) -> Simulation:
    s.run(duration)
    return s


@pytest.mark.parametrize("run,says", [w[1:] for w in WARNINGS], ids=[w[0] for w in WARNINGS])
def test_a_suspicious_input_is_warned_in_the_output_and_the_record(run, says, caplog):
    logged, recorded = warned(run, caplog)
    for text in says:
        assert any(text in m for m in logged), logged
        assert any(text in m for m in recorded), recorded


def test_a_seed_that_changes_nothing_is_said_so(tmp_path):
    code, err = cli(*RUN, "--duration", "0.2", "--seed", "3")(tmp_path)
    assert code == 0 and "--seed 3 changes nothing here" in err
    code, err = cli(
        "run",
        "leg-fatigue-2min",
        "--controller",
        "fc",
        "--duration",
        "0.2",
        "--seed",
        "3",
        "--rerun",
        "none",
        "--no-figures",
        "--executor",
        "serial",
        "--out",
        str(tmp_path / "fc"),
    )(tmp_path)
    assert code == 0 and "changes nothing" not in err  # the NN's initial weights come from the seed


def test_rerun_never_swallows_the_scenario(tmp_path):
    code, err = cli(
        "run",
        "--rerun",
        "none",
        "leg-tracking",
        "--duration",
        "0.1",
        "--no-progress",
        "--no-figures",
        "--out",
        str(tmp_path / "out"),
    )(tmp_path)
    assert code == 0, err
    code, err = cli(
        "run",
        "--rerun",
        "save",
        "leg-tracking",
        "--duration",
        "0.1",
        "--no-progress",
        "--no-figures",
        "--out",
        str(tmp_path / "out"),
    )(tmp_path)
    assert (
        code == 0 and (tmp_path / "out" / "leg-tracking" / "latest" / "leg-tracking.rrd").is_file()
    ), err
