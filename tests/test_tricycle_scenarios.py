"""The tricycle scenarios of paper 003: a power balance over a trial, and the paper's claims -- mean
cadence near 49 RPM, adaptation lowering the SDs for every participant, assisting motors, the
saturated stimulation of P2 and P3, stimulation rising with fatigue, volition taking over.

P4 comes from the 180-s regression runs (``tests/test_regression.py``, run once per session); P1-P3
from 35-s trials (a 5-s ramp and 30 s of control), enough for the effects to show."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import mujoco
import numpy as np
import pytest

from fesmj.experiment.trial import TrialSpec, run_trial
from fesmj.models import scene_path
from fesmj.scenarios.tricycle import common

from .test_regression import run as regression_run

JOINTS = ("hip_left", "knee_left", "hip_right", "knee_right", "crank_left", "crank_right")


def short_trial(item: tuple[str, str]) -> tuple[str, dict]:
    who, protocol = item
    spec = TrialSpec(**common.trial("test", f"{who}-{protocol}", who, protocol, 35.0, t_on=5.0))
    return spec.name, run_trial(spec).metrics


@pytest.fixture(scope="module")
def claims(tmp_path_factory) -> dict[str, dict]:
    """Every participant's Protocol A and B metrics: P4 at 180 s, P1-P3 at 35 s."""
    metrics = dict(regression_run("tricycle-cadence", "adaptive-admittance+P4", tmp_path_factory))
    with ProcessPoolExecutor(2) as pool:
        metrics.update(
            pool.map(short_trial, [(w, p) for w in ("P1", "P2", "P3") for p in ("A", "B")])
        )
    return metrics


def test_power_balance_over_a_trial():
    """Over 6 s of P4 in Protocol A after a 3-s ramp: the change of kinetic + potential energy
    equals the work of the motors, muscles and rider torques (``actuator_torque`` x velocity), of
    the passive joint moments and of the cranks' viscous (0.4 N m s/rad) and Coulomb (2 N m)
    friction, within 1 % of the work put in (the rest: the integrator and the soft closed
    chains)."""
    rec = run_trial(TrialSpec(**common.trial("test", "balance", "P4", "A", 10.0, t_on=3.0))).record
    m = mujoco.MjModel.from_xml_path(str(scene_path(common.RIG)))
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)

    def energy(i: int) -> float:
        d.qpos[:] = [rec[f"joint/{j}/angle"][i] for j in JOINTS]
        d.qvel[:] = [rec[f"joint/{j}/velocity"][i] for j in JOINTS]
        mujoco.mj_forward(m, d)
        return float(d.energy.sum())

    i0, i1 = 4000, len(rec.time) - 1
    work = {
        "actuators": sum(
            rec[f"joint/{j}/actuator_torque"] * rec[f"joint/{j}/velocity"] for j in JOINTS
        ),
        "passive": sum(
            rec[f"joint/{j}/passive_torque"] * rec[f"joint/{j}/velocity"] for j in JOINTS[:4]
        ),
        "friction": sum(
            -0.4 * w * w - 2.0 * np.abs(w)
            for w in (rec[f"joint/crank_{x}/velocity"] for x in ("left", "right"))
        ),
    }
    work = {k: float(np.sum(v[i0:i1]) * 0.001) for k, v in work.items()}
    assert (
        min(np.abs(rec["joint/crank_left/velocity"][i0:])) > 0.5
    )  # sliding: Coulomb friction is 2 N m
    assert energy(i1) - energy(i0) == pytest.approx(
        sum(work.values()), abs=0.01 * work["actuators"]
    )
    assert work["passive"] < 0.0 and work["friction"] < -0.5 * work["actuators"]


@pytest.mark.parametrize("who", common.PARTICIPANTS)
def test_mean_cadence_is_near_49_rpm_and_the_motors_assist(claims, who):
    """Table I's mean cadences lie in 47.6-50.3 RPM (P1 B lowest, P4 C highest)."""
    for protocol in ("A", "B"):
        m = claims[f"{who}-{protocol}"]
        assert 47.5 < m["cadence_mean_rpm"] < 50.5, (who, protocol)
        assert (
            m["motor_current_mean_A_left"] < 0.0 < m["motor_current_mean_A_right"]
        )  # mirror-mounted, assisting


@pytest.mark.parametrize("who", common.PARTICIPANTS)
def test_adaptation_lowers_the_sd_of_the_admitted_cadence_error_and_of_the_cadence(claims, who):
    a, b = claims[f"{who}-A"], claims[f"{who}-B"]
    for x in common.SIDES:
        assert a[f"admitted_cadence_error_sd_rpm_{x}"] < b[f"admitted_cadence_error_sd_rpm_{x}"], (
            who,
            x,
        )
        assert a[f"cadence_sd_rpm_{x}"] < b[f"cadence_sd_rpm_{x}"], (who, x)


@pytest.mark.parametrize(("who", "at_limit"), (("P2", 0.2), ("P3", 0.9)))
def test_p2_and_p3_reach_their_limits_and_the_motor_holds_cadence(claims, who, at_limit):
    """Paper 003: P2's and P3's stimulation "was saturated early in the experiment" and the motor
    held the admitted cadence near the desired one. In the first 30 s after the switch-on P3 is at
    her 45-us limit nearly throughout, P2 at his 65 us part of the time (all of it from about 100 s
    on in the full trial: models/split_crank_tricycle/README.md)."""
    for protocol in ("A", "B"):
        m = claims[f"{who}-{protocol}"]
        for x in common.SIDES:
            assert m[f"stimulation_saturated_fraction_{x}"] > at_limit, (protocol, x)
        assert m["admitted_cadence_mean_rpm"] > 48.0


def test_stimulation_rises_as_the_muscles_fatigue(claims):
    """Paper 003: "across all trials" the stimulation needed rises as the riders fatigue. P4, who
    never reaches his limit: more stimulation over the last 40 s than over the first 40 s after the
    switch-on, in both protocols, as the recruited units' fitness falls; P1's builds up from below
    his 130-us limit after the switch-on (at it less than half of the first 30 s)."""
    for protocol in ("A", "B"):
        m = claims[f"P4-{protocol}"]
        for x in common.SIDES:
            assert (
                m[f"stimulation_mean_us_last_40s_{x}"]
                > 1.1 * m[f"stimulation_mean_us_first_40s_{x}"]  # measured: A +51 %, B +18 %
            ), (protocol, x)
            assert m[f"stimulation_saturated_fraction_{x}"] < 0.2
        assert m["fitness_end_quadriceps_left"] < 0.9
    assert claims["P1-A"]["stimulation_saturated_fraction_left"] < 0.5


def test_volition_takes_over_from_stimulation_and_the_cycle_assists_less(tmp_path_factory, claims):
    """Protocol C (P4 pedalling towards the displayed cadence): his stimulation is withdrawn, the
    mean cadence is at or above the desired 50 RPM, and the left motor assists less than in
    Protocol A."""
    c = regression_run("tricycle-volition", "adaptive-admittance", tmp_path_factory)["P4-C"]
    a = claims["P4-A"]
    assert c["volition_mean_Nm"] > 0.2
    assert c["stimulation_mean_us_last_40s_left"] < 0.5 * a["stimulation_mean_us_last_40s_left"]
    assert c["cadence_mean_rpm"] > 49.9 and c["admitted_cadence_mean_rpm"] > 49.9
    assert a["motor_current_mean_A_left"] < c["motor_current_mean_A_left"] < 0.0


def test_a_trial_resumes_bit_for_bit_from_a_snapshot():
    """The controllers' and the pattern's state (filters, estimates, torque averages, the rider's
    effort) is in the snapshot: restoring it repeats the trial exactly."""
    from fesmj.experiment.trial import build_simulation

    sim = build_simulation(TrialSpec(**common.trial("test", "snap", "P4", "C", 4.0, t_on=1.0)))
    sim.run(2.0)
    snap = sim.snapshot()
    first = sim.run(1.0)
    sim.restore(snap)
    again = sim.run(1.0)
    for column in (
        "controller/adaptive-admittance/theta_4_left",
        "controller/rider/effort",
        "sensor/power_meter_right/z",
        "stim/quadriceps_left/delivered",
        "controller/adaptive-admittance/tau_left",
    ):
        np.testing.assert_array_equal(first[column], again[column])


def test_the_rider_pedals_in_the_rerun_recording(tmp_path):
    from fesmj.view.rerun_sink import RerunSink

    from .test_rerun import body_poses, read_rrd

    path = tmp_path / "tri.rrd"
    run_trial(
        TrialSpec(**common.trial("test", "rrd", "P2", "A", 3.0, t_on=1.0)),
        sinks=[RerunSink("save", path)],
    )
    points = body_poses(read_rrd(path), "shank_left")[1]
    assert len(points) > 50 and np.ptp(points[:, 2]) > 0.05  # the knee rises and falls


def test_the_meter_reports_the_time_average_torque_of_each_revolution():
    """The SRM meter's report (ANT+ crank torque frequency: one value per revolution, the torque
    ticks of that revolution over its period) against closed forms: a torque tau0 + A sin(q) on a
    crank whose speed swings with the angle, w = w0 (1 + e cos q), averages over a revolution to
    tau0 + A <sin q>_t, and <sin q>_t = 0 for that speed (sin q / w is odd about q = 0), so each
    revolution reads tau0 whatever A; so does a steady crank under tau0 + A cos(q)."""
    dt, w0, e = 1e-4, 2.0 * np.pi / 1.2, 0.3
    q = [0.0]
    while q[-1] < 2.0 * np.pi * 10.5:
        q.append(q[-1] + dt * w0 * (1.0 + e * np.cos(q[-1])))
    q = np.asarray(q)
    t = dt * np.arange(q.size)
    reported = common.torque_per_revolution(t, q, 0.4 + 12.0 * np.sin(q))
    assert reported.size == 10
    np.testing.assert_allclose(reported, 0.4, atol=2e-3)
    steady = common.torque_per_revolution(t, w0 * t, 0.4 + 12.0 * np.cos(w0 * t))
    np.testing.assert_allclose(steady, 0.4, atol=2e-3)
    assert common.torque_per_revolution(t[:10], q[:10], q[:10]).size == 0
