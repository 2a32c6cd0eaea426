"""Calibration (fesmj.fit.calibrate): parameters recovered from synthetic records and metrics
generated with known values, their standard errors covering the truth under noise, the participant
file's provenance round trip, typed errors for bad input, and ``fesmj calibrate`` end to end.

Tolerances: a noise-free record replayed through the same protocol has zero residual at the truth,
so the fit must land within 1e-4 (relative) of it; with 0.5 deg of white noise on 300 samples the
fit must lie within 3 SE of the truth and the SE must be below 5 % of the value; the EMD metric is
quantised by the 1 ms physics step and the encoder count, so the pure delay is recovered within
2 ms."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from fesmj.cli import main
from fesmj.errors import ParameterError, UnknownNameError
from fesmj.experiment import registry
from fesmj.experiment.executors import make_executor
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import run_trial
from fesmj.fit import (
    FitParameter,
    MetricProblem,
    MetricTarget,
    RecordProblem,
    RecordTarget,
    calibrate,
    calibrate_scenario,
    load_record,
    participant_file,
    replay_spec,
    scenario_jobs,
    start_values,
    uncertainty,
    write_participant,
)
from fesmj.participant import load_participant

LEG, ARM = "subject1-rl", "S1"
FORCE, RATE = (
    "participant.muscles.quadriceps.max_force",
    "participant.muscles.quadriceps.activation_rate",
)
TRUTH = {FORCE: 1100.0, RATE: 12.5}
LEG_FIT = [FitParameter(FORCE, 600.0, 1600.0, 850.0), FitParameter(RATE, 5.0, 25.0, 8.0)]
ANGLE = "joint/knee_joint/angle"
TRAINS = (
    (0.3, 1.3, 45.0),
    (1.8, 2.4, 60.0),
)  #: s, s, mA: two open-loop trains, edges on the 10 ms samples


def leg_template():
    return scenario_jobs(
        registry.table("scenario")["leg-fatigue-30s"], RunOptions(participants=(LEG,))
    )[1]


def write_record(path, template, truth, noise_deg=0.0, seed=1):
    """A lab-style record: 3 s at 100 Hz of the trains and the knee angle simulated with ``truth``
    (plus white noise), as CSV (or Parquet when ``path`` ends so)."""
    t = np.round(np.arange(0.0, 3.0, 0.01), 6)
    cmd = np.zeros_like(t)
    for on, off, v in TRAINS:
        cmd[(t >= on - 1e-9) & (t < off - 1e-9)] = v
    spec = replay_spec(template, RecordTarget(t, {"quadriceps": cmd}, {}))
    sim = run_trial(spec.with_values(truth)).record
    angle = np.interp(t, sim.time, sim[ANGLE]) + np.random.default_rng(seed).normal(
        0.0, math.radians(noise_deg), len(t)
    )
    columns = {"time": t, "stim/quadriceps/command": cmd, ANGLE: angle}
    if str(path).endswith(".parquet"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(columns), path)
    else:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(columns)
            w.writerows(zip(*(map(repr, map(float, c)) for c in columns.values()), strict=True))
    return path


@pytest.fixture(scope="module")
def leg_fit(tmp_path_factory):
    template = leg_template()
    path = write_record(tmp_path_factory.mktemp("rec") / "lab.csv", template, TRUTH)
    problem = RecordProblem(template, load_record(path, ["quadriceps"], [ANGLE]))
    return template, calibrate(problem, LEG_FIT, [p.start for p in LEG_FIT])


def test_leg_strength_and_activation_rate_recovered_from_a_noise_free_record(leg_fit):
    _, result = leg_fit
    assert result.start_cost > 1e-3  # the start is visibly wrong
    for p, v in zip(result.parameters, result.values, strict=True):
        assert v == pytest.approx(TRUTH[p.address], rel=1e-4)
    assert result.residuals[0]["rms_error"] < 1e-6  # rad
    assert result.uncertainty == "ok" and result.m == 300
    for p, v, se in zip(result.parameters, result.values, result.se, strict=True):
        assert abs(v - TRUTH[p.address]) <= 3 * se + 1e-6 * TRUTH[p.address]
    assert result.bound_hit == ["", ""]


def test_noisy_record_fit_and_its_standard_errors_cover_the_truth(tmp_path):
    template = leg_template()
    path = write_record(tmp_path / "noisy.parquet", template, TRUTH, noise_deg=0.5)
    problem = RecordProblem(template, load_record(path, ["quadriceps"], [ANGLE]))
    result = calibrate(problem, LEG_FIT, [p.start for p in LEG_FIT], make_executor("process", 2))
    assert result.uncertainty == "ok"
    for p, v, se in zip(result.parameters, result.values, result.se, strict=True):
        truth = TRUTH[p.address]
        assert 0 < se < 0.05 * truth
        assert abs(v - truth) <= 3 * se, (p.address, v, se)
    assert result.residuals[0]["rms_error"] == pytest.approx(math.radians(0.5), rel=0.15)
    assert abs(result.correlation[0][1]) < 1


def test_the_global_method_recovers_the_strength_from_a_far_start(tmp_path):
    template = leg_template()
    path = write_record(tmp_path / "lab.csv", template, TRUTH)
    problem = RecordProblem(template, load_record(path, ["quadriceps"], [ANGLE]))
    result = calibrate(
        problem,
        [FitParameter(FORCE, 300.0, 3000.0)],
        [2900.0],
        method="global",
        popsize=4,
        generations=2,
        seed=3,
    )
    assert result.values[0] == pytest.approx(1100.0, rel=1e-4)
    assert "differential evolution" in result.message


def short_emd_trial():
    """The scenario's jobs and its biceps single-muscle EMD trial cut to one step (9 s)."""
    jobs, _ = scenario_jobs(
        registry.table("scenario")["arm-emd-identification"], RunOptions(participants=(ARM,))
    )
    single = next(j for j in jobs if j.name == f"{ARM}-biceps-single")
    short = single.with_values({"step-protocol.steps": 1, "duration": 9.0})
    return jobs, replace(
        short,
        metrics=[
            {**m, "steps_per_trial": 1} if "steps_per_trial" in m else m for m in short.metrics
        ],
    )


def test_arm_pure_delay_recovered_from_the_emd_protocol():
    jobs, short = short_emd_trial()
    measured = run_trial(short.with_values({"participant.muscles.biceps.emd": 0.07})).metrics[
        "emd_mean_ms"
    ]
    problem = MetricProblem(
        [short if j.name == short.name else j for j in jobs],
        [MetricTarget(short.name, "emd_mean_ms", measured)],
    )
    assert [j.name for j in problem.jobs] == [short.name]  # only the target's trial runs
    result = calibrate(
        problem,
        [FitParameter("participant.muscles.biceps.emd", 0.03, 0.15)],
        [0.11],
        diff_step=0.05,
    )
    assert abs(result.values[0] - 0.07) <= 0.002
    assert result.se == [None] and result.uncertainty.startswith("undefined: m = 1")


def test_uncertainty_of_a_linear_model_and_when_it_is_undefined():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(50, 2))
    r = rng.normal(size=50)
    cov, status = uncertainty(J, r)
    assert status == "ok"
    assert np.allclose(cov, np.sum(r**2) / 48 * np.linalg.inv(J.T @ J))
    assert uncertainty(J[:2], r[:2])[0] is None
    cov, status = uncertainty(np.column_stack([J[:, 0], np.zeros(50)]), r)
    assert cov is None and "rank-deficient" in status
    cov, status = uncertainty(
        np.column_stack([J[:, 0], J[:, 0] + 1e-8 * J[:, 1]]), r
    )  # nearly collinear
    assert cov is not None and status.startswith("ill-conditioned"), status


def test_provenance_round_trip(leg_fit, tmp_path):
    template, result = leg_fit
    result.command = "fesmj calibrate (test)"
    base = tmp_path / "base.toml"
    base.write_text(participant_file(template.rig, template.participant).read_text())
    out = write_participant(result, base, tmp_path / "cal" / "leg.toml")
    p = load_participant("leg_extension", out)
    for par, v in zip(result.parameters, result.values, strict=True):
        assert p.value(par.path) == pytest.approx(v, rel=1e-7)
        entry = p.provenance[par.path]
        assert entry["kind"] == "calibrated" and entry["command"] == result.command
        assert entry["targets"] == ["lab.csv:" + ANGLE] and entry["residual"] < 1e-6
    original = load_participant("leg_extension", base)
    numbers = [
        f"muscles.{m}.{k}"
        for m, t in original.muscles.items()
        for k, v in t.items()
        if isinstance(v, float)
    ]
    assert numbers and all(n in p.provenance for n in numbers)
    assert all(
        e["kind"] in ("paper", "calibrated", "literature", "unstated")
        for e in p.provenance.values()
    )
    assert "# " in out.read_text().split("[provenance]")[0]  # the human comments are kept
    again = write_participant(
        result, out, tmp_path / "again.toml"
    )  # a file with [provenance] in, one out
    q = load_participant("leg_extension", again)
    fitted = {par.path for par in result.parameters}
    assert {k: v for k, v in q.provenance.items() if k not in fitted} == {
        k: v for k, v in p.provenance.items() if k not in fitted
    }
    assert all(
        q.provenance[k]["kind"] == "calibrated"
        and "before: calibrated" in q.provenance[k]["source"]
        for k in fitted
    )
    assert q.muscles == p.muscles
    assert all(
        p.provenance[k] == v for k, v in original.provenance.items() if k not in fitted
    )  # kept as declared
    assert p.with_overrides({"muscles.quadriceps.emd": 0.07}).provenance == p.provenance


def test_a_value_inside_an_inline_table_is_written_in_place(leg_fit, tmp_path):
    _, result = leg_fit
    pose = "muscles.quadriceps.force_length.optimal_pose.knee_joint"
    one = replace(
        result,
        parameters=[FitParameter("participant." + pose, 0.0, 1.0)],
        start=[0.5],
        values=[0.61],
        se=[0.01],
        bound_hit=[""],
    )
    out = write_participant(one, participant_file("leg_extension", LEG), tmp_path / "pose.toml")
    p = load_participant("leg_extension", out)
    assert (
        p.value(pose) == 0.61
        and p.provenance[pose]["kind"] == "calibrated"
        and p.provenance[pose]["se"] == 0.01
    )


def test_serial_and_process_executors_give_the_same_residuals(tmp_path):
    from fesmj.fit.calibrate import _Evaluator

    template = leg_template()
    problem = RecordProblem(
        template,
        load_record(write_record(tmp_path / "lab.csv", template, TRUTH), ["quadriceps"], [ANGLE]),
    )
    points = [np.array([0.2, 0.3]), np.array([0.7, 0.1])]
    serial = _Evaluator(problem, LEG_FIT, make_executor("serial")).batch(points)
    pool = _Evaluator(problem, LEG_FIT, make_executor("process", 2)).batch(points)
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(serial, pool, strict=True))


@pytest.mark.parametrize(
    "bad, error, names",
    [
        ({"kind": "guessed", "source": "x"}, ParameterError, "kind"),
        ({"kind": "paper"}, ParameterError, "source"),
        ({"kind": "paper", "source": "x", "colour": 1}, ParameterError, "colour"),
    ],
)
def test_a_bad_provenance_entry_is_refused(tmp_path, bad, error, names):
    from fesmj.fit.files import _toml_value

    text = participant_text() + f'\n[provenance]\n"muscles.quadriceps.emd" = {_toml_value(bad)}\n'
    (tmp_path / "p.toml").write_text(text)
    with pytest.raises(error, match=names):
        load_participant("leg_extension", tmp_path / "p.toml")


def test_a_provenance_path_must_name_a_value(tmp_path):
    (tmp_path / "p.toml").write_text(
        participant_text() + '\n[provenance]\n"muscles.quadriceps.colour" = '
        '{ kind = "paper", source = "x" }\n'
    )
    with pytest.raises(ParameterError, match="colour"):
        load_participant("leg_extension", tmp_path / "p.toml")


def participant_text() -> str:
    """The leg's participant file without its own ``[provenance]`` table (its last table), so a test
    can append one."""
    return participant_file("leg_extension", LEG).read_text().split("\n[provenance]")[0]


def test_bad_inputs_name_the_thing(tmp_path):
    template = leg_template()
    with pytest.raises(UnknownNameError, match="muscles.quadriceps.strength"):
        start_values(template, [FitParameter("participant.muscles.quadriceps.strength", 1, 2)])
    with pytest.raises(UnknownNameError, match="muscles.hamstrings"):
        start_values(template, [FitParameter("participant.muscles.hamstrings.emd", 0.01, 0.2)])
    with pytest.raises(ParameterError, match="lower < upper"):
        FitParameter(FORCE, 1600.0, 600.0)
    with pytest.raises(ParameterError, match="participant.<dotted path>"):
        FitParameter("rise.ks", 1.0, 2.0)
    with pytest.raises(ParameterError, match="start"):
        start_values(template, [FitParameter(FORCE, 100.0, 200.0)])  # the file's value is outside
    with pytest.raises(ParameterError, match="start"):
        FitParameter.parse(f"{FORCE}=600:1600@2000") and start_values(
            template, [FitParameter.parse(f"{FORCE}=600:1600@2000")]
        )
    with pytest.raises(ParameterError, match="--fit"):
        FitParameter.parse(f"{FORCE}=600")
    with pytest.raises(ParameterError, match="--target"):
        MetricTarget.parse("S1/biceps/single/measured_emd_ms")
    path = write_record(tmp_path / "lab.csv", template, TRUTH)
    with pytest.raises(UnknownNameError, match="joint/knee_joint/torque"):
        load_record(path, ["quadriceps"], ["joint/knee_joint/torque"])
    with pytest.raises(UnknownNameError, match="stim/hamstrings/command"):
        load_record(path, ["hamstrings"], [ANGLE])
    with pytest.raises(ParameterError, match="--record"):
        load_record(tmp_path / "missing.csv", ["quadriceps"], [ANGLE])


def test_an_unknown_target_metric_or_row_is_named():
    _, short = short_emd_trial()
    fit = [FitParameter("participant.muscles.biceps.emd", 0.03, 0.15)]
    with pytest.raises(UnknownNameError, match="no_such_ms"):
        calibrate(MetricProblem([short], [MetricTarget(short.name, "no_such_ms", 1.0)]), fit, [0.1])
    with pytest.raises(UnknownNameError, match="S9/biceps"):
        calibrate(
            MetricProblem([short], [MetricTarget("S9/biceps", "emd_mean_ms", 1.0)]), fit, [0.1]
        )
    with pytest.raises(ParameterError, match="--target / --record"):
        calibrate_scenario(
            registry.table("scenario")["arm-emd-identification"],
            RunOptions(participants=(ARM,)),
            fit,
        )
    with pytest.raises(ParameterError, match="--participant"):  # whom to calibrate: one participant
        calibrate_scenario(
            registry.table("scenario")["arm-emd-identification"],
            RunOptions(),
            fit,
            [MetricTarget(short.name, "emd_mean_ms", 1.0)],
        )


def test_calibrate_command_end_to_end(tmp_path, capsys):
    template = leg_template()
    path = write_record(tmp_path / "lab.csv", template, {FORCE: 1300.0})
    out = tmp_path / "out"
    argv = [
        "calibrate",
        "leg-fatigue-30s",
        "--participant",
        LEG,
        "--fit",
        f"{FORCE}=600:1600@900",
        "--record",
        str(path),
        "--signal",
        ANGLE,
        "--out",
        str(out),
        "--executor",
        "serial",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "bound hit" in text and "max_force" in text and "RMS" in text
    data = json.loads((out / "calibration.json").read_text())
    assert data["values"][FORCE] == pytest.approx(1300.0, rel=1e-4)
    assert data["command"].startswith("fesmj calibrate leg-fatigue-30s") and data["evaluations"] > 1
    p = load_participant("leg_extension", out / f"{LEG}.toml")
    assert p.muscles["quadriceps"]["max_force"] == pytest.approx(1300.0, rel=1e-4)
    assert p.provenance["muscles.quadriceps.max_force"]["kind"] == "calibrated"
    assert main(argv[:4] + ["--fit", f"{FORCE}=1600:600", "--out", str(out)]) == 2
    assert "--fit" in capsys.readouterr().err
    assert (
        main(
            argv[:4]
            + [
                "--fit",
                f"{FORCE}=600:1600",
                "--record",
                str(path),
                "--signal",
                "nope",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "nope" in capsys.readouterr().err


def test_a_record_file_with_extra_text_columns_and_blank_lines_loads(tmp_path):
    """Only the columns a fit uses are read as numbers (a lab file's notes column is fine); a blank
    line (a trailing newline) is skipped; a used column that is not numeric is named."""
    (tmp_path / "lab.csv").write_text(
        "time,stim/quadriceps/command,note,angle\n0.0,0,start,0.1\n0.01,20,,0.2\n\n"
    )
    target = load_record(tmp_path / "lab.csv", ["quadriceps"], ["angle"])
    assert list(target.time) == [0.0, 0.01] and list(target.stimulation["quadriceps"]) == [
        0.0,
        20.0,
    ]
    (tmp_path / "bad.csv").write_text("time,stim/quadriceps/command,angle\n0.0,0,x\n0.01,20,0.2\n")
    with pytest.raises(ParameterError, match="column angle"):
        load_record(tmp_path / "bad.csv", ["quadriceps"], ["angle"])
