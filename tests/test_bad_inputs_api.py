"""More of the table of bad inputs (:mod:`tests.test_bad_inputs`), by class of input: the types and
physical ranges of the Python API (a trial spec, a simulation's arguments, a participant file, a
stimulator, a controller's gains, a muscle stage, a calibration record), each class tried the way a
user would try next (text, bool, None, NaN, infinity, negative, zero, huge); the sweep's ``--set``
values; repeated and ignored flags; a closed standard output; control characters in messages; a
failed simulation that must be reset; a trial without controllers in the compiled loop. And the
check that all this validation accepts every participant file and scenario of the repository."""

from __future__ import annotations

import math
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fesmj import (
    ComponentError,
    Controller,
    ModelFileError,
    OpenLoop,
    ParameterError,
    Participant,
    Simulation,
    SimulationDivergedError,
    UnknownNameError,
    load_participant,
)
from fesmj.cli import build_parser
from fesmj.cli_checks import check_rerun_path, flag_warnings
from fesmj.controllers import PD, RISE
from fesmj.engine.block_template import close_empty_blocks
from fesmj.errors import SimulationFailedError, printable
from fesmj.experiment import registry
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import Chain, TrialSpec, build_simulation
from fesmj.fit import replay_spec
from fesmj.fit.problems import RecordTarget
from fesmj.models import list_models, models_dir
from fesmj.participant import list_participants
from fesmj.parts.muscle import (
    ElectromechanicalDelay,
    FirstOrderActivation,
    LinearRecruitment,
    SlowingActivation,
)
from tests.test_bad_inputs import (
    LEG,
    REF,
    Case,
    Fatigue,
    case,
    cli,
    custom_fatigue,
    leg,
    participant_file,
    sim,
    spec,
    stim,
)

SWEEP = (
    "sweep",
    "leg-tracking",
    "--participant",
    "subject1-rl",
    "--duration",
    "0.05",
    "--executor",
    "serial",
    "--no-progress",
    "--out",
    "{tmp}/s",
)
RUN = (
    "run",
    "leg-tracking",
    "--duration",
    "0.05",
    "--executor",
    "serial",
    "--no-progress",
    "--no-figures",
    "--out",
    "{tmp}/out",
)
GAINS = dict(ks=1.0, alpha1=1.0, alpha2=1.0, beta=1.0)


def edited(old: str, new: str):
    """A participant file of subject1-rl with ``old`` replaced by ``new``, loaded."""
    return lambda tmp: load_participant(LEG, participant_file(tmp, old, new))


def simulated(old: str, new: str):
    """A simulation of an edited participant file (for the checks made where the participant meets
    the stimulator)."""
    return lambda tmp: Simulation(
        LEG, load_participant(LEG, participant_file(tmp, old, new)), stim()
    )


def binary_file(tmp: Path) -> Participant:
    path = tmp / "binary.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe garbage")
    return load_participant(LEG, path)


def renamed(tmp: Path, old: str, new: str) -> Simulation:
    """The leg rig's MJCF copied with ``old`` renamed ``new`` everywhere, simulated."""
    shutil.copytree(models_dir() / LEG, tmp / LEG, ignore=shutil.ignore_patterns("participants"))
    for f in (tmp / LEG).glob("*.xml"):
        f.write_text(f.read_text().replace(old, new))
    return Simulation(tmp / LEG / "scene.xml", leg(), stim())


def record_at(value: float):
    """The replay of a calibration record whose stimulation is ``value`` throughout."""
    t = np.arange(0.0, 0.3, 0.01)
    record = RecordTarget(
        t, {"quadriceps": np.full(len(t), value)}, {"joint/knee_joint/angle": 0 * t}, path="lab.csv"
    )
    return lambda tmp: replay_spec(spec(), record)


CASES: list[Case] = [
    # ---- fesmj sweep --set: the value named by its address, with its type or range
    case(
        "sweep-max-force-text",
        cli(*SWEEP, "--set", "participant.muscles.quadriceps.max_force=lots"),
        None,
        "'muscles.quadriceps.max_force' = 'lots'",
        "finite real number",
    ),
    case(
        "sweep-duration-text",
        cli(*SWEEP, "--set", "duration=long"),
        None,
        "'duration' = 'long'",
        "(0, 21600]",
    ),
    case("sweep-nan-gain", cli(*SWEEP, "--set", "rise.ks=nan"), None, "'rise.ks' = nan", "finite"),
    case("sweep-inf-gain", cli(*SWEEP, "--set", "rise.ks=inf"), None, "'rise.ks' = inf", "finite"),
    case("sweep-text-gain", cli(*SWEEP, "--set", "rise.ks=high"), None, "'ks' = 'high'"),
    case("sweep-negative-gain", cli(*SWEEP, "--set", "rise.ks=-3"), None, "'ks' = -3", "> 0"),
    case(
        "sweep-huge-emd",
        cli(*SWEEP, "--set", "participant.muscles.quadriceps.emd=5000"),
        None,
        "'muscles.quadriceps.emd' = 5000",
        "[0, 1]",
    ),
    case(
        "sweep-text-frequency",
        cli(*SWEEP, "--set", "stimulator.frequency=fast"),
        None,
        "'frequency' = 'fast'",
    ),
    case(
        "sweep-address-twice",
        cli(*SWEEP, "--set", "rise.ks=10,12", "--set", "rise.ks=14"),
        None,
        "each address once",
        "rise.ks=V1,V2",
    ),
    # ---- fesmj run: a Rerun recording never creates folders outside --out
    case(
        "run-rerun-save-in-a-missing-folder",
        cli(*RUN, "--rerun", "save", "{tmp}/nowhere/deeper/x.rrd"),
        None,
        "'--rerun save'",
        "nowhere/deeper/x.rrd",
        "only inside --out",
    ),
    # ---- trial specs: the types of the fields
    case(
        "spec-duration-text", lambda tmp: spec(duration="10"), ParameterError, "'duration' = '10'"
    ),
    case(
        "spec-duration-bool", lambda tmp: spec(duration=True), ParameterError, "'duration' = True"
    ),
    case(
        "spec-duration-none", lambda tmp: spec(duration=None), ParameterError, "'duration' = None"
    ),
    case("spec-duration-nan", lambda tmp: spec(duration=math.nan), ParameterError, "'duration'"),
    case(
        "spec-duration-list", lambda tmp: spec(duration=[1.0]), ParameterError, "'duration' = [1.0]"
    ),
    case(
        "spec-participant-none",
        lambda tmp: spec(participant=None),
        ParameterError,
        "'participant' = None",
        "participant name",
    ),
    case(
        "spec-participant-number", lambda tmp: spec(participant=5), ParameterError, "'participant'"
    ),
    case("spec-name-empty", lambda tmp: spec(name=""), ParameterError, "'name' = ''"),
    case("spec-rig-none", lambda tmp: spec(rig=None), ParameterError, "'rig' = None"),
    case(
        "spec-controllers-text",
        lambda tmp: spec(controllers="rise"),
        ParameterError,
        "'controllers' = 'rise'",
        "a list, each item a controller table",
    ),
    case(
        "spec-controllers-table",
        lambda tmp: spec(controllers={"name": "rise", "type": "rise"}),
        ParameterError,
        "'controllers'",
    ),
    case(
        "spec-controller-text",
        lambda tmp: spec(controllers=["rise"]),
        ParameterError,
        "'controllers[0]' = 'rise'",
    ),
    case(
        "spec-controller-without-type",
        lambda tmp: spec(controllers=[{"name": "a"}]),
        ParameterError,
        "'controllers[0].type' = None",
    ),
    case(
        "spec-stimulator-none",
        lambda tmp: spec(stimulator=None),
        ParameterError,
        "'stimulator' = None",
        "Stimulator settings",
    ),
    case(
        "spec-stimulator-extra-key",
        lambda tmp: spec(stimulator=dict(spec().stimulator, colour="red")),
        ParameterError,
        "'stimulator.colour' = 'red'",
        "frequency",
    ),
    case(
        "spec-stimulator-missing-frequency",
        lambda tmp: spec(
            stimulator={k: v for k, v in spec().stimulator.items() if k != "frequency"}
        ),
        ParameterError,
        "'stimulator.frequency' = None",
        "required",
    ),
    case(
        "spec-from-dict-extra-key",
        lambda tmp: TrialSpec.from_dict(dict(spec().to_dict(), colour=1)),
        ParameterError,
        "'TrialSpec key' = 'colour'",
        "duration",
    ),
    case(
        "spec-from-dict-missing-rig",
        lambda tmp: TrialSpec.from_dict({k: v for k, v in spec().to_dict().items() if k != "rig"}),
        ParameterError,
        "'TrialSpec.rig' = None",
    ),
    case("spec-from-dict-list", lambda tmp: TrialSpec.from_dict([1]), ParameterError, "TrialSpec"),
    case("spec-timestep-text", lambda tmp: spec(timestep="1e-3"), ParameterError, "'timestep'"),
    case("spec-timestep-zero", lambda tmp: spec(timestep=0.0), ParameterError, "'timestep' = 0.0"),
    case(
        "spec-control-period-negative",
        lambda tmp: spec(control_period=-0.01),
        ParameterError,
        "'control_period' = -0.01",
    ),
    case("spec-fatigue-text", lambda tmp: spec(fatigue="no"), ParameterError, "'fatigue' = 'no'"),
    case("spec-native-number", lambda tmp: spec(native=1), ParameterError, "'native' = 1"),
    case("spec-seed-bool", lambda tmp: spec(seed=True), ParameterError, "'seed' = True"),
    case("spec-seed-negative", lambda tmp: spec(seed=-2), ParameterError, "'seed' = -2"),
    case("spec-seed-fraction", lambda tmp: spec(seed=0.5), ParameterError, "'seed' = 0.5"),
    case("spec-overrides-list", lambda tmp: spec(overrides=[1]), ParameterError, "'overrides'"),
    case("spec-events-text", lambda tmp: spec(events="load"), ParameterError, "'events' = 'load'"),
    case(
        "spec-metrics-table", lambda tmp: spec(metrics={"type": "rms"}), ParameterError, "metrics"
    ),
    case(
        "spec-edits-malformed",
        lambda tmp: spec(spec_edits=[["lock_joint"]]),
        ParameterError,
        "'spec_edits'",
        "[name, {args}]",
    ),
    case(
        "spec-nan-inside-a-controller",
        lambda tmp: spec(controllers=[{"name": "rise", "type": "rise", "ks": math.nan}]),
        ParameterError,
        "'TrialSpec.controllers[rise].ks' = nan",
    ),
    case(
        "spec-value-nan-by-address",
        lambda tmp: spec().with_values({"duration": math.nan}),
        ParameterError,
        "'duration' = nan",
    ),
    case(
        "spec-value-object-by-address",
        lambda tmp: spec().with_values({"seed": object()}),
        ParameterError,
        "'seed'",
        "plain JSON data",
    ),
    # ---- a simulation's arguments
    case(
        "sim-participant-name",
        lambda tmp: Simulation(LEG, "subject1-rl", stim()),
        ParameterError,
        "'participant' = 'subject1-rl'",
        "load_participant",
    ),
    case("sim-participant-none", lambda tmp: Simulation(LEG, None, stim()), ParameterError, "None"),
    case(
        "sim-stimulator-settings",
        lambda tmp: Simulation(LEG, leg(), {"modulation": "amplitude"}),
        ParameterError,
        "'stimulator' = 'a dict'",
        "fesmj.Stimulator",
    ),
    case("sim-stimulator-none", lambda tmp: Simulation(LEG, leg(), None), ParameterError, "stimul"),
    case(
        "sim-controllers-name",
        lambda tmp: Simulation(LEG, leg(), stim(), "rise"),
        ParameterError,
        "'controllers' = 'rise'",
        "fesmj.Controller",
    ),
    case(
        "sim-controllers-number",
        lambda tmp: Simulation(LEG, leg(), stim(), 5),
        ParameterError,
        "'controllers' = 5",
    ),
    case(
        "sim-controllers-names",
        lambda tmp: Simulation(LEG, leg(), stim(), ["rise"]),
        ParameterError,
        "controllers['0']",
        "fesmj.Controller",
    ),
    case(
        "sim-model-number", lambda tmp: Simulation(5, leg(), stim()), ParameterError, "'model' = 5"
    ),
    case("sim-model-none", lambda tmp: Simulation(None, leg(), stim()), ParameterError, "'model'"),
    case(
        "sim-measurements-list",
        lambda tmp: sim(measurements=["knee_angle"]),
        ParameterError,
        "'measurements'",
    ),
    case("sim-events-text", lambda tmp: sim(events="load"), ParameterError, "'events' = 'load'"),
    case(
        "sim-events-tables",
        lambda tmp: sim(events=[{"name": "e"}]),
        ParameterError,
        "'events[0]'",
        "Event",
    ),
    case("sim-muscles-text", lambda tmp: sim(muscles=["quadriceps"]), ParameterError, "muscles[0]"),
    case(
        "sim-reference-none",
        lambda tmp: sim(RISE(None, **GAINS)),
        ParameterError,
        "'RISE 'rise'.reference' = None",
        "trajectory",
    ),
    case(
        "sim-reference-number",
        lambda tmp: sim(PD(0.5, kp=1.0, kd=1.0)),
        ParameterError,
        "reference' = 'float'",
    ),
    case("run-text", lambda tmp: sim().run("1"), ParameterError, "'duration' = '1'"),
    case("run-bool", lambda tmp: sim().run(True), ParameterError, "'duration' = True"),
    case("run-none", lambda tmp: sim().run(None), ParameterError, "'duration' = None"),
    case("run-nan", lambda tmp: sim().run(math.nan), ParameterError, "'duration' = nan"),
    case("run-inf", lambda tmp: sim().run(math.inf), ParameterError, "'duration' = inf"),
    # ---- participant files
    case(
        "participant-binary-file",
        binary_file,
        ModelFileError,
        "binary.toml",
        "not valid TOML",
    ),
    case(
        "participant-name-number",
        lambda tmp: load_participant(LEG, 5),
        ParameterError,
        "'participant' = 5",
    ),
    case(
        "participant-max-force-bool",
        edited("max_force = 836.0", "max_force = true"),
        ParameterError,
        "'muscles.quadriceps.max_force' = True",
        "finite real number",
    ),
    case(
        "participant-max-force-text",
        edited("max_force = 836.0", 'max_force = "738"'),
        ParameterError,
        "'muscles.quadriceps.max_force' = '738'",
    ),
    case(
        "participant-max-force-nan",
        edited("max_force = 836.0", "max_force = nan"),
        ParameterError,
        "'muscles.quadriceps.max_force' = nan",
    ),
    case(
        "participant-max-force-negative",
        edited("max_force = 836.0", "max_force = -1.0"),
        ParameterError,
        "'muscles.quadriceps.max_force' = -1.0",
        "> 0",
    ),
    case(
        "participant-emd-huge",
        edited("emd = 0.06", "emd = 5000.0"),
        ParameterError,
        "'muscles.quadriceps.emd' = 5000.0",
        "seconds in [0, 1]",
    ),
    case(
        "participant-emd-above-a-second",
        edited("emd = 0.06", "emd = 1.5"),
        ParameterError,
        "'muscles.quadriceps.emd' = 1.5",
    ),
    case(
        "participant-emd-inf",
        edited("emd = 0.06", "emd = inf"),
        ParameterError,
        "'muscles.quadriceps.emd' = inf",
    ),
    case(
        "participant-emd-text",
        edited("emd = 0.06", 'emd = "0.05"'),
        ParameterError,
        "'muscles.quadriceps.emd' = '0.05'",
    ),
    case(
        "participant-activation-rate-huge",
        edited("activation_rate = 12.5", "activation_rate = 1e9"),
        ParameterError,
        "'muscles.quadriceps.activation_rate' = 1000000000.0",
        "(0, 1000]",
    ),
    case(
        "participant-activation-rate-bool",
        edited("activation_rate = 12.5", "activation_rate = true"),
        ParameterError,
        "'muscles.quadriceps.activation_rate' = True",
    ),
    case(
        "participant-threshold-text",
        edited("threshold = 30.0", 'threshold = "30"'),
        ParameterError,
        "'muscles.quadriceps.threshold' = '30'",
    ),
    case(
        "participant-saturation-beyond-the-device",
        simulated("saturation = 80.0", "saturation = 1e308"),
        ParameterError,
        "'muscles.quadriceps.saturation' = 1e+308",
        "10000 times the maximum 100 mA",
    ),
    case(
        "participant-fatigue-text",
        edited("pulses = 1515.5", 'pulses = "long"'),
        ParameterError,
        "'muscles.quadriceps.fatigue.pulses' = 'long'",
    ),
    case(
        "participant-pose-angle-text",
        simulated("knee_joint = 0.5236", 'knee_joint = "0.5"'),
        ParameterError,
        "optimal_pose.knee_joint' = '0.5'",
    ),
    case(
        "model-renamed-joint",
        lambda tmp: renamed(tmp, "knee_joint", "knee2"),
        UnknownNameError,
        "joint of model",
        "leg_extension/scene.xml",
        "'knee_joint'",
        "knee2",
    ),
    case(
        "model-renamed-actuator",
        lambda tmp: renamed(tmp, '"quadriceps"', '"quads"'),
        UnknownNameError,
        "'quadriceps'",
        "quads",
    ),
    # ---- the stimulator's settings
    case(
        "stimulator-range-text",
        lambda tmp: stim(device_range=("0", "100")),
        ParameterError,
        "'device_range[0]' = '0'",
    ),
    case(
        "stimulator-range-three",
        lambda tmp: stim(device_range=(0.0, 50.0, 100.0)),
        ParameterError,
        "'device_range'",
        "(low, high)",
    ),
    case("stimulator-range-none", lambda tmp: stim(device_range=None), ParameterError, "range"),
    case("stimulator-range-bool", lambda tmp: stim(device_range=(0, True)), ParameterError, "True"),
    case("stimulator-frequency-text", lambda tmp: stim(frequency="30"), ParameterError, "'30'"),
    case("stimulator-frequency-inf", lambda tmp: stim(frequency=math.inf), ParameterError, "inf"),
    case("stimulator-resolution-text", lambda tmp: stim(resolution="0.1"), ParameterError, "'0.1'"),
    case("stimulator-comfort-text", lambda tmp: stim(comfort_limit="40"), ParameterError, "'40'"),
    case("stimulator-phase-text", lambda tmp: stim(phases=["0"]), ParameterError, "'phases[0]'"),
    case("stimulator-channels-none", lambda tmp: stim(channels=None), ParameterError, "channels"),
    case("stimulator-channel-number", lambda tmp: stim(channels=[1]), ParameterError, "channels"),
    case("stimulator-modulation-list", lambda tmp: stim(modulation=[]), ParameterError, "modulat"),
    case(
        "stimulator-fixed-width-negative",
        lambda tmp: stim(fixed_pulse_width=-300.0),
        ParameterError,
        "'fixed_pulse_width' = -300.0",
    ),
    # ---- controllers' gains and muscle stages built directly
    case("rise-gain-text", lambda tmp: RISE(REF, **dict(GAINS, ks="1")), ParameterError, "'ks'"),
    case("rise-gain-bool", lambda tmp: RISE(REF, **dict(GAINS, ks=True)), ParameterError, "True"),
    case(
        "rise-gain-inf", lambda tmp: RISE(REF, **dict(GAINS, beta=math.inf)), ParameterError, "inf"
    ),
    case("rise-start-text", lambda tmp: RISE(REF, **GAINS, nu0="30"), ParameterError, "'nu0'"),
    case("pd-gain-text", lambda tmp: PD(REF, kp="1", kd=1.0), ParameterError, "'kp' = '1'"),
    case(
        "delay-huge", lambda tmp: ElectromechanicalDelay(5000.0), ParameterError, "'emd'", "[0, 1]"
    ),
    case("delay-inf", lambda tmp: ElectromechanicalDelay(math.inf), ParameterError, "'emd' = inf"),
    case(
        "delay-text", lambda tmp: ElectromechanicalDelay("0.05"), ParameterError, "'emd' = '0.05'"
    ),
    case(
        "activation-rate-huge",
        lambda tmp: FirstOrderActivation(1e9),
        ParameterError,
        "'activation_rate'",
        "(0, 1000]",
    ),
    case(
        "slowing-activation-rate-huge",
        lambda tmp: SlowingActivation(5000.0, 1.5),
        ParameterError,
        "'activation_rate' = 5000.0",
    ),
    case("activation-rate-inf", lambda tmp: FirstOrderActivation(math.inf), ParameterError, "inf"),
    case("recruitment-text", lambda tmp: LinearRecruitment("30", 80.0), ParameterError, "'30'"),
    # ---- calibration records: the stimulation within the device's range
    case(
        "record-negative-stimulation",
        record_at(-500.0),
        ParameterError,
        "record lab.csv: stimulation of channel 'quadriceps'",
        "-500.0",
        "mA in [0, 100]",
    ),
    case(
        "record-huge-stimulation",
        record_at(1e12),
        ParameterError,
        "1000000000000.0",
        "mA in [0, 100]",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_bad_input_gives_a_typed_error_that_names_it(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT next to the process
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
    assert len(CASES) >= 100 and len({c.id for c in CASES}) == len(CASES)


def test_a_nan_set_by_address_names_the_address_not_the_whole_field(tmp_path):
    code, err = cli(*SWEEP, "--set", "rise.ks=nan")(tmp_path)
    assert code == 2 and "'rise.ks' = nan" in err and "controllers" not in err, err


def test_no_folder_is_created_outside_out_for_a_rerun_recording(tmp_path):
    code, err = cli(*RUN, "--rerun", "save", "{tmp}/nowhere/deeper/x.rrd")(tmp_path)
    assert code == 2 and not (tmp_path / "nowhere").exists(), err
    out = tmp_path / "out"
    check_rerun_path(out / "new" / "x.rrd", out)  # inside --out: fesmj may create it
    check_rerun_path(tmp_path / "x.rrd", out)  # an existing folder
    with pytest.raises(ParameterError, match="only inside --out"):
        check_rerun_path(tmp_path / "file" / "x.rrd", out)


# ---- repeated flags and flags the executor ignores


def parsed(*argv: str) -> list[str]:
    return flag_warnings(build_parser().parse_args(["run", "leg-tracking", *argv]))


@pytest.mark.parametrize(
    "argv,says",
    [
        (
            ["--executor", "serial", "--executor", "process"],
            ["--executor given 2 times", "process"],
        ),
        (["--duration", "5", "--duration", "2"], ["--duration given 2 times (5.0, 2.0)", "2.0"]),
        (["--out", "a", "--out", "b"], ["--out given 2 times", "the last, b, is used"]),
        (["--seed", "1", "--seed", "2", "--seed", "3"], ["--seed given 3 times", "the last, 3"]),
        (["--executor", "serial", "--workers", "4"], ["--workers 4 is ignored", "serial"]),
        (["--address", "10.0.0.1:6379"], ["--address 10.0.0.1:6379 is ignored", "--executor ray"]),
    ],
)
def test_a_repeated_or_ignored_flag_is_warned_naming_what_is_used(argv, says):
    (warning,) = parsed(*argv)
    for text in says:
        assert text in warning, warning


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--executor", "serial", "--executor", "serial"],
        ["--executor", "ray", "--address", "10.0.0.1:6379", "--workers", "4"],
        ["--executor", "process", "--workers", "2"],
        ["--controller", "pd", "--controller", "rise"],  # both run (issue 21: the last alone did)
    ],
)
def test_flags_given_once_or_used_are_not_warned(argv):
    assert parsed(*argv) == []


def test_the_warning_reaches_the_command_line_output(tmp_path):
    code, err = cli(*RUN, "--rerun", "none", "--executor", "serial", "--workers", "3")(tmp_path)
    assert code == 0 and "fesmj: warning: --workers 3 is ignored" in err, err


# ---- a closed standard output


def test_a_closed_output_ends_quietly_with_the_sigpipe_status():
    read, write = os.pipe()
    os.close(read)  # the reader is gone before fesmj writes: every write fails with EPIPE
    try:
        done = subprocess.run(
            [sys.executable, "-m", "fesmj", "list"],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write)
    assert done.returncode == 141 and done.stderr == "", done.stderr


# ---- messages escape control characters


@pytest.mark.parametrize(
    "text,shown",
    [
        ("a\x1b[31mred", "a\\x1b[31mred"),
        ("abc\u202edef", "abc\\u202edef"),
        ("one\nfesmj: error: forged", "one\\nfesmj: error: forged"),
        ("cr\rover", "cr\\rover"),
        ("zero\u200bwidth", "zero\\u200bwidth"),
        ("tab\there", "tab\\there"),
        ("plain é µ ° ± → text", "plain é µ ° ± → text"),
    ],
)
def test_printable_escapes_control_and_format_characters_only(text, shown):
    assert printable(text) == shown


@pytest.mark.parametrize(
    "make",
    [
        lambda bad: load_participant(LEG, bad),
        lambda bad: ParameterError(bad, bad, bad),
        lambda bad: UnknownNameError(bad, bad, [bad]),
        lambda bad: ModelFileError(f"MJCF file not found: {bad}"),
        lambda bad: ComponentError(bad, 0.0, RuntimeError(bad)),
    ],
    ids=["participant-name", "parameter", "unknown-name", "model-file", "component"],
)
def test_error_messages_show_control_characters_escaped(make, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = "x\x1b[2J\u202eevil\n"
    try:
        error = make(bad)
    except Exception as raised:
        error = raised
    message = str(error)
    assert not any(c in message for c in "\x1b\u202e\n") and "\\x1b[2J\\u202eevil" in message


def test_the_command_line_prints_an_escaped_name(tmp_path):
    code, err = cli("run", "leg\x1b[2Jtracking\u202e", "--out", "{tmp}/out")(tmp_path)
    assert code == 2 and "\x1b" not in err and "\u202e" not in err and "leg\\x1b[2J" in err, err


# ---- a failed simulation refuses to continue until it is reset


class RaisesOnce(Controller):
    """Raises at its first call at or after 0.05 s, then behaves."""

    outputs = ("quadriceps",)

    def __init__(self):
        self.raised = False

    def law(self, t, readings):
        if t >= 0.05 and not self.raised:
            self.raised = True
            raise RuntimeError("once")
        return [0.0]


def test_a_failed_simulation_refuses_to_run_on_until_reset():
    s = sim(RaisesOnce())
    with pytest.raises(ComponentError, match="once"):
        s.run(0.1)
    for again in (lambda: s.run(0.1), lambda: s.step(1)):
        with pytest.raises(SimulationFailedError, match=r"call reset\(\)") as info:
            again()
        assert "t = 0.0500 s" in str(info.value) and "RuntimeError: once" in str(info.value)
    copy = pickle.loads(pickle.dumps(info.value))
    assert isinstance(copy, SimulationFailedError) and copy.time == info.value.time
    s.reset()
    assert len(s.run(0.1).time) == 100  # the controller raised once: now the whole trial runs


def test_a_restored_snapshot_is_a_state_to_continue_from():
    s = sim(RaisesOnce())
    s.run(0.02)
    snap = s.snapshot()
    with pytest.raises(ComponentError):
        s.run(0.1)
    s.restore(snap)
    assert s.run(0.01).time[-1] == pytest.approx(0.029)


def test_a_diverged_simulation_refuses_too():
    s = custom_fatigue(Fatigue("nan"))
    with pytest.raises(SimulationDivergedError):
        s.run(0.3)
    with pytest.raises(SimulationFailedError, match="diverged"):
        s.run(0.1)


# ---- a trial without controllers runs in the compiled loop


def test_a_trial_without_controllers_runs_compiled_as_the_python_loop_does(caplog):
    records = {}
    for loop in ("compiled", "python"):
        s = Simulation(
            LEG, leg(), stim(), None, events=[], loop=loop, measurements=None, muscles=()
        )
        records[loop] = s.run(0.05)
        assert (s._compiled is not None) == (loop == "compiled") and s.warnings == []
    a, b = records["compiled"], records["python"]
    assert all(np.array_equal(a.columns[k], b.columns[k], equal_nan=True) for k in a.columns)


def test_an_empty_block_of_generated_source_gets_a_pass():
    lines = ["def f(x):", "    if x:", "        # nothing here", "    return x", "    while x:"]
    closed = close_empty_blocks(lines)
    assert closed == [
        "def f(x):",
        "    if x:",
        "        pass",
        "        # nothing here",
        "    return x",
        "    while x:",
        "        pass",
    ]
    compile("\n".join(closed), "<test>", "exec")
    full = ["def f(x):", "    if x:", "        x += 1", "    return x"]
    assert close_empty_blocks(full) == full  # unchanged: the same source, the same cache key


def test_an_open_loop_trial_with_a_pattern_of_its_own_is_unaffected():
    s = sim(OpenLoop({"quadriceps": lambda t: 40.0}, units="mA"), loop="python")
    assert s.run(0.05).columns["stim/quadriceps/delivered"][-1] == 40.0


# ---- the validation accepts everything the repository holds


def test_every_participant_file_of_the_repository_loads():
    loaded = [load_participant(rig, who) for rig in list_models() for who in list_participants(rig)]
    assert len(loaded) >= 30


def test_every_scenario_trial_of_the_repository_is_a_valid_spec():
    count = 0
    for sc in registry.table("scenario").values():
        for who in sc.participants or (None,):
            for job in sc.plan(RunOptions(participants=(who,) if who else None)):
                specs = job.specs if isinstance(job, Chain) else [job]
                for s in specs:
                    if isinstance(s, TrialSpec):
                        assert TrialSpec.from_dict(s.to_dict()) == s
                        count += 1
    assert count >= 100


@pytest.mark.parametrize("scenario", ["leg-tracking", "async-rise", "tricycle-cadence"])
def test_scenario_simulations_still_build(scenario):
    """Including the async cohort's channels whose saturation is far above the device's maximum
    (a weak or an unresponsive channel: legal) and the tricycle's two muscles per leg."""
    sc = registry.table("scenario")[scenario]
    for who in (sc.participants or (None,))[:4]:
        job: Any = sc.plan(RunOptions(participants=(who,) if who else None))[0]
        build_simulation(job.specs[0] if isinstance(job, Chain) else job)
