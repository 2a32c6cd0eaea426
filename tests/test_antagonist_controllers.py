"""PD-DC (paper 000 eqs 10-17) and the PD-A baseline (section V-C) on a biceps/triceps pair."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fesmj import ParameterError, load_participant
from fesmj.controllers.antagonistic_pair import estimates_from_table_i
from fesmj.controllers.pd_a import PDA, pd_a
from fesmj.controllers.pd_dc import PDDC, pd_dc
from fesmj.models import models_dir
from fesmj.participant import list_participants
from fesmj.parts.controller import ControlStack
from fesmj.parts.trajectories import Sinusoid, Steps

from .conftest import assert_kernel_is_pure

DT = 0.001
LIMITS = dict(
    thresholds={"biceps": 160.0, "triceps": 170.0}, saturations={"biceps": 420.0, "triceps": 450.0}
)
GAINS = dict(K=300.0, alpha=3.0, beta=0.2, kappa=8.0, tau=0.125)


def fake_rig() -> SimpleNamespace:
    """What Controller.bind reads from a Rig: sensor indices (no MjModel: the direction check is
    skipped)."""
    return SimpleNamespace(sensor_index={"elbow_angle": 0, "elbow_velocity": 1}.__getitem__)


def pddc(reference=None, dt: float = DT, **options) -> PDDC:
    params = {**GAINS, **LIMITS, **options}
    ctl = PDDC(reference or Sinusoid(0.0, math.radians(60.0), 4.0), **params)
    ctl.bind(fake_rig(), dt)
    return ctl


def pda(reference=None, **options) -> PDA:
    params = {"K": GAINS["K"], "alpha": GAINS["alpha"], **LIMITS, **options}
    ctl = PDA(reference or Sinusoid(0.0, math.radians(60.0), 4.0), **params)
    ctl.bind(fake_rig(), DT)
    return ctl


def random_readings(n: int, seed: int = 0, scale: float = 1.0) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    return [
        [float(a), float(b)]
        for a, b in zip(
            rng.uniform(-0.5, 1.5, n) * scale, rng.uniform(-3, 3, n) * scale, strict=True
        )
    ]


def run(ctl, readings, dt: float = DT, k0: int = 0):
    """compute at t = (k0 + k) dt for each reading; returns (outputs, signals as a dict of
    arrays)."""
    outs, sigs = [], []
    for k, r in enumerate(readings):
        outs.append(list(ctl.compute((k0 + k) * dt, r)))
        sigs.append(list(ctl.signals))
        assert len(ctl.signals) == len(ctl.signal_names)
    cols = np.array(sigs)
    return np.array(outs), {name: cols[:, i] for i, name in enumerate(ctl.signal_names)}


# ---------------------------------------------------------------- PD-DC equations


def test_contract():
    ctl = pddc()
    assert ctl.outputs == ("biceps", "triceps") and ctl.units == "us"
    assert ctl.signal_names == (
        "q_d",
        "error",
        "error_rate",
        "e2",
        "e_z",
        "v",
        "S1",
        "S2",
        "u_biceps",
        "u_triceps",
        "v_biceps",
        "v_triceps",
    )
    assert ctl.window == 125 and ctl.tau_effective == pytest.approx(0.125)
    assert len(ctl.s) == 2 + 125  # slot, sum, the ring of the last N values of v
    assert (PDDC.name, PDA.name) == ("pd-dc", "pd-a")
    with pytest.raises(
        ParameterError, match="units"
    ):  # the stack checks units when a simulation is built
        ControlStack(PDDC(Steps([0.0], [0.5]), **GAINS, **LIMITS)).bind(
            fake_rig(), DT, DT, "mA", ["biceps", "triceps"]
        )


def test_the_discretised_delay_loop_must_be_stable():
    """K beta dt >= 1 makes v_k = K y_k - K beta dt (v_{k-1} + ... + v_{k-N}) diverge by itself."""
    with pytest.raises(ParameterError) as exc:
        pddc(K=1000.0, beta=1.0)
    assert exc.value.name == "beta"
    pddc(K=1000.0, beta=1.0, tau=0.0)  # no window, no loop
    ctl = pddc(K=1000.0, beta=0.9)  # c = 0.9: the loop alone decays
    _, s = run(ctl, [[0.0, 0.0]] * 3000)  # constant input (q_d moves slowly)
    assert np.all(np.isfinite(s["v"])) and np.abs(s["v"]).max() < 1e4


def test_errors_and_switching_operators_follow_eqs_10_to_15():
    ref = Sinusoid(0.0, 1.0, 4.0)
    ctl = pddc(ref)
    readings = random_readings(3000, seed=1)
    _, s = run(ctl, readings)
    t = np.arange(len(readings)) * DT
    qd, qd_dot, _ = ref.evaluate(t)
    q, q_dot = np.array(readings).T
    np.testing.assert_allclose(s["q_d"], qd, atol=1e-12)
    np.testing.assert_allclose(s["error"], qd - q, atol=1e-12)  # (10)
    np.testing.assert_allclose(
        s["e2"], (qd_dot - q_dot) + GAINS["alpha"] * (qd - q) - GAINS["beta"] * s["e_z"], atol=1e-9
    )  # (11)
    np.testing.assert_allclose(s["v"], GAINS["K"] * s["e2"], rtol=1e-15, atol=0)  # (13)
    S1, S2 = s["S1"], s["S2"]
    assert np.all((S1 >= 0) & (S1 <= 1)) and np.all((S2 >= -1) & (S2 <= 0))
    np.testing.assert_allclose(S1 - S2, 1.0, atol=1e-15)
    np.testing.assert_allclose(S1 + S2, np.tanh(GAINS["kappa"] * s["e2"]), atol=1e-15)  # (15)
    assert np.ptp(S1) > 0.9  # the run crosses the switch


def test_e_z_is_the_integral_of_the_recorded_v_over_the_last_tau():
    for dt, tau in ((0.001, 0.125), (0.001, 0.0123), (0.002, 0.1), (0.001, 0.0)):
        ctl = pddc(dt=dt, tau=tau)
        n = round(tau / dt)
        assert ctl.window == n
        _, s = run(ctl, random_readings(1000, seed=2), dt=dt)  # several wraps of the ring
        v = np.concatenate([np.zeros(n), s["v"]])  # v = 0 before the first call
        expected = np.array([v[k : k + n].sum() * dt for k in range(len(s["v"]))])
        np.testing.assert_allclose(s["e_z"], expected, rtol=1e-12, atol=1e-9)
        assert np.all(s["e_z"] == 0.0) if n == 0 else np.ptp(s["e_z"]) > 0


def test_delay_compensation_is_what_makes_e2_differ_from_PD_A():
    """beta = 0 and kappa -> infinity turn PD-DC into PD-A (same e2, v and pulse widths)."""
    readings = random_readings(500, seed=3)
    a, sa = run(pddc(beta=0.0, kappa=1e9), readings)
    b, sb = run(pda(), readings)
    np.testing.assert_allclose(sa["e2"], sb["e2"], rtol=1e-15)
    assert np.all(np.abs(sa["e2"]) > 1e-6)  # so tanh(kappa e2) = +-1
    np.testing.assert_array_equal(a, b)


def test_normalisation_follows_eqs_16_17():
    ctl = pddc(K=2000.0)
    out, s = run(ctl, random_readings(2000, seed=4))
    for i, muscle, S in (
        (1, "triceps", s["S1"]),
        (0, "biceps", s["S2"]),
    ):  # raises_q = "triceps": muscle 1
        th, sat = LIMITS["thresholds"][muscle], LIMITS["saturations"][muscle]
        v_i = S * s["v"] + th  # (16)
        u = np.where(v_i <= th, 0.0, np.where(v_i >= sat, 1.0, S * s["v"] / (sat - th)))  # (17)
        np.testing.assert_allclose(s[f"u_{muscle}"], u, atol=1e-12)
        np.testing.assert_allclose(
            out[:, i], np.clip(v_i, 0.0, sat), atol=1e-9
        )  # delivered pulse width
        np.testing.assert_array_equal(out[:, i], s[f"v_{muscle}"])
        active = u > 0
        np.testing.assert_allclose(
            out[active, i], th + u[active] * (sat - th), rtol=1e-12
        )  # inverse of (17)
        assert 0.05 < active.mean() < 0.95


@pytest.mark.parametrize("subthreshold", ["deliver", "zero"])
@pytest.mark.parametrize("make", [pddc, pda], ids=["PD-DC", "PD-A"])
def test_outputs_are_never_negative_nor_above_saturation(make, subthreshold):
    # a huge K and, for PD-DC, a soft switch: the wrong-sign share S_i v reaches -0.14 K / kappa,
    # far below zero pulse width, and the right-sign share far above saturation
    ctl = make(
        K=5.0e4, subthreshold=subthreshold, **({"kappa": 0.5, "beta": 0.01} if make is pddc else {})
    )
    out, s = run(ctl, random_readings(3000, seed=5, scale=3.0))
    sat = np.array([LIMITS["saturations"]["biceps"], LIMITS["saturations"]["triceps"]])
    assert np.all(out >= 0.0) and np.all(out <= sat)
    assert np.any(out == sat)  # the saturation clip was exercised
    if make is pddc or subthreshold == "zero":  # PD-A's idle muscle sits exactly at threshold
        assert np.any(out == 0.0)
    for m in ("biceps", "triceps"):
        assert np.all((s[f"u_{m}"] >= 0) & (s[f"u_{m}"] <= 1))
    if subthreshold == "zero":
        u = np.column_stack([s["u_biceps"], s["u_triceps"]])
        np.testing.assert_array_equal(out == 0.0, u == 0.0)


@pytest.mark.parametrize("raises_q, extensor_q", [("triceps", True), ("biceps", False)])
def test_a_large_e2_drives_only_the_muscle_that_reduces_it(raises_q, extensor_q):
    """e2 >> 0 (q behind q_d): only the muscle that raises q goes above threshold; e2 << 0 the
    other. In the paper's convention (eq 1: + T_1 extension, - T_2 flexion) that is the triceps
    (S1, v_1)."""
    th = np.array([LIMITS["thresholds"]["biceps"], LIMITS["thresholds"]["triceps"]])
    up, down = (1, 0) if raises_q == "triceps" else (0, 1)
    for make in (pddc, pda):
        ctl = make(Steps([0.0], [0.5]), raises_q=raises_q)
        for q, sign in ((0.0, 1.0), (1.0, -1.0)):  # q_d = 0.5: e1 = +-0.5 rad, e2 ~ +-1.5 rad/s
            ctl.reset()
            out = np.array(ctl.compute(0.0, [q, 0.0]))
            e2 = ctl.signals[ctl.signal_names.index("e2")]
            assert np.sign(e2) == sign and abs(e2) > 1.0
            driven, idle = (up, down) if sign > 0 else (down, up)
            assert out[driven] > th[driven] and out[idle] <= th[idle]
            assert ctl.signals[ctl.signal_names.index(f"u_{ctl.outputs[idle]}")] == 0.0
            # physics: positive e2 asks q to rise; in the paper's q (extension positive) that is the
            # triceps
            assert (ctl.outputs[driven] == "triceps") == ((sign > 0) == extensor_q)


def test_PD_A_switches_on_the_sign_of_e_II():
    ctl = pda(Steps([0.0], [0.5]), K=100.0, alpha=2.0)
    th, sat = LIMITS["thresholds"], LIMITS["saturations"]
    # e_II = 2 (0.5 - q) - q'
    assert ctl.compute(0.0, [0.4, 0.0]) == [
        th["biceps"],
        pytest.approx(th["triceps"] + 100.0 * 0.2),
    ]
    assert ctl.signals[5:7] == [1.0, 0.0]
    assert ctl.compute(0.0, [0.5, 0.3]) == [
        pytest.approx(th["biceps"] + 100.0 * 0.3),
        th["triceps"],
    ]
    assert ctl.signals[5:7] == [0.0, -1.0]
    assert ctl.compute(0.0, [0.5, 0.0]) == [th["biceps"], th["triceps"]]  # e_II = 0: v = 0
    assert ctl.compute(0.0, [-5.0, 0.0]) == [th["biceps"], sat["triceps"]]
    zero = pda(Steps([0.0], [0.5]), K=100.0, alpha=2.0, subthreshold="zero")
    assert zero.compute(0.0, [0.4, 0.0]) == [0.0, pytest.approx(th["triceps"] + 20.0)]
    assert "e_z" not in ctl.signal_names


# ---------------------------------------------------------------- parameters, state


@pytest.mark.parametrize(
    "name, value",
    [
        ("K", -1.0),
        ("K", math.nan),
        ("alpha", -0.1),
        ("alpha", math.inf),
        ("beta", -1e-3),
        ("beta", math.nan),
        ("kappa", 0.0),
        ("kappa", -2.0),
        ("kappa", math.nan),
        ("tau", -0.01),
        ("tau", math.nan),
        ("tau", "soon"),
    ],
)
def test_bad_pd_dc_gains_raise_naming_the_parameter(name, value):
    with pytest.raises(ParameterError) as exc:
        PDDC(Steps([0.0], [0.5]), **{**GAINS, name: value}, **LIMITS)
    assert exc.value.name == name


@pytest.mark.parametrize(
    "name, value", [("K", -1.0), ("K", math.nan), ("alpha", -1.0), ("alpha", math.nan)]
)
def test_bad_pd_a_gains_raise_naming_the_parameter(name, value):
    with pytest.raises(ParameterError) as exc:
        PDA(Steps([0.0], [0.5]), **{"K": 1.0, "alpha": 1.0, name: value}, **LIMITS)
    assert exc.value.name == name


@pytest.mark.parametrize(
    "options, name",
    [
        (dict(thresholds={"biceps": -1.0, "triceps": 170.0}), "thresholds['biceps']"),
        (dict(thresholds={"biceps": 160.0, "triceps": math.nan}), "thresholds['triceps']"),
        (dict(saturations={"biceps": 160.0, "triceps": 450.0}), "saturations['biceps']"),
        (dict(saturations={"biceps": 420.0}), "saturations"),
        (dict(thresholds=(160.0, 170.0)), "thresholds"),
        (dict(raises_q="deltoid"), "raises_q"),
        (dict(subthreshold="off"), "subthreshold"),
        (dict(channels=("biceps",)), "channels"),
    ],
)
def test_bad_limits_and_options_raise_naming_the_parameter(options, name):
    with pytest.raises(ParameterError) as exc:
        PDDC(Steps([0.0], [0.5]), **GAINS, **{**LIMITS, **options})
    assert exc.value.name == name


@pytest.mark.parametrize("make", [pddc, pda], ids=["PD-DC", "PD-A"])
def test_state_round_trip_reproduces_later_outputs_bit_for_bit(make):
    ctl = make()
    readings = random_readings(1200, seed=6)
    run(ctl, readings[:700])  # past a wrap of the e_z ring
    state = ctl.get_state()
    assert (
        isinstance(state, np.ndarray) and state.dtype == np.float64 and state.shape == (len(ctl.s),)
    )
    a, sa = run(ctl, readings[700:], k0=700)
    ctl.set_state(state)
    assert ctl.get_state().tobytes() == state.tobytes()  # bit for bit
    b, sb = run(ctl, readings[700:], k0=700)
    np.testing.assert_array_equal(a, b)
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k])
    ctl.reset()  # reset = a fresh controller
    c, _ = run(ctl, readings[:300])
    d, _ = run(make(), readings[:300])
    np.testing.assert_array_equal(c, d)


def test_set_state_rejects_a_state_of_the_wrong_size():
    ctl = pddc()
    with pytest.raises(ParameterError):
        ctl.set_state(np.zeros(len(ctl.s) + 1))


@pytest.mark.parametrize(
    "make",
    [pddc, lambda: pddc(tau=0.0), pda, lambda: pda(raises_q="biceps", subthreshold="zero")],
    ids=["PD-DC", "PD-DC tau=0", "PD-A", "PD-A swapped"],
)
def test_kernel_is_pure(make):
    """The kernel reads only its arguments and writes only s, out and signals: two calls from copies
    of the same p, s and inputs give the same outputs, signals and next state, and leave p, the
    reference and the readings alone."""
    ctl = make()
    readings = random_readings(400, seed=8)
    run(ctl, readings[:300])  # a state with history (and a wrap of the ring for PD-DC)
    assert type(ctl).kernel in (pd_dc, pd_a)
    assert_kernel_is_pure(ctl, readings, 300, DT)


def test_table1_and_participant_estimates():
    est = estimates_from_table_i(load_participant("arm_orthosis", "S1"))
    assert est["thresholds"] == {"biceps": 160.0, "triceps": 170.0}
    assert est["saturations"] == {"biceps": 420.0, "triceps": 450.0}
    assert est["tau"] == pytest.approx(0.1245)
    assert "tau" not in estimates_from_table_i(load_participant("arm_orthosis", "S1"), delay=False)
    assert {"S1", "S2", "S3", "S4"} <= set(list_participants("arm_orthosis"))
    for who in ("S1", "S2", "S3", "S4"):  # the estimates are the participant file's Table I
        person = load_participant("arm_orthosis", who)
        table, est = person.paper["table_I"], estimates_from_table_i(person)
        for m in ("biceps", "triceps"):
            assert est["thresholds"][m] == table[f"threshold_{m}_us"]
            assert est["saturations"][m] == table[f"saturation_{m}_us"]
        assert est["tau"] == pytest.approx(
            0.5e-3 * (table["emd_biceps_ms"] + table["emd_triceps_ms"]), rel=1e-15
        )
        ctl = PDDC.from_table_i(
            Steps([0.0], [0.5]), person, **{k: v for k, v in GAINS.items() if k != "tau"}
        )
        assert (ctl.thresholds, ctl.saturations, ctl.tau) == (
            est["thresholds"],
            est["saturations"],
            est["tau"],
        )
        assert (
            PDA.from_table_i(Steps([0.0], [0.5]), person, K=1.0, alpha=1.0).thresholds
            == est["thresholds"]
        )
    with pytest.raises(ParameterError):  # no Table I: a leg participant
        estimates_from_table_i(load_participant("leg_extension", "subject1-rl"))
    person = SimpleNamespace(
        muscles={
            "biceps": dict(threshold=100.0, saturation=410.0, emd=0.10),
            "triceps": dict(threshold=90.0, saturation=390.0, emd=0.12),
        }
    )
    ctl = PDDC.from_participant(
        Steps([0.0], [0.5]), person, **{k: v for k, v in GAINS.items() if k != "tau"}
    )
    assert ctl.tau == pytest.approx(0.11) and ctl.saturations == {"biceps": 410.0, "triceps": 390.0}
    assert (
        PDA.from_participant(Steps([0.0], [0.5]), person, K=1.0, alpha=1.0).thresholds["triceps"]
        == 90.0
    )


# ---------------------------------------------------------------- closed loop on the arm orthosis

ARM = "arm_orthosis"
#: PD-DC gains for the virtual S1 (K us per rad/s, alpha 1/s, beta rad/s per us s, kappa s/rad): a
#: rounded optimum of the 8 s RMS error on this rig (about 4 deg for S1-S4; PD-A's best, K = 57 and
#: alpha = 5, gives about 5-6.5 deg). K beta dt = 0.08.
ARM_GAINS = dict(K=1000.0, alpha=6.0, beta=0.08, kappa=10.0)


def _arm_or_skip():
    arm = models_dir() / ARM
    if not (arm / "scene.xml").is_file() or not (arm / "participants" / "S1.toml").is_file():
        pytest.skip("models/arm_orthosis (scene.xml, participants/S1.toml) is not there yet")
    from fesmj import Simulation, Stimulator, load_participant

    # RehaStim: pulse widths 20-500 us in 1 us steps
    stim = Stimulator(
        "pulse_width", 35.0, ["biceps", "triceps"], device_range=(20.0, 500.0), resolution=1.0
    )
    return Simulation, stim, load_participant(ARM, "S1")


def test_pd_dc_tracks_the_paper_sinusoid_on_the_arm_orthosis():
    """PD-DC, 0-60 deg sinusoid of period 4 s, 8 s, participant S1 with Table I's estimates,
    35 Hz."""
    Simulation, stim, participant = _arm_or_skip()
    ref = Sinusoid(0.0, math.radians(60.0), 4.0)
    ctl = PDDC(ref, **ARM_GAINS, **estimates_from_table_i(participant))
    record = Simulation(ARM, participant, stim, ctl).run(8.0)
    q = np.asarray(record["sensor/elbow_angle"])
    qd = np.asarray(record["controller/pd-dc/q_d"])
    for name in (
        "controller/pd-dc/v",
        "controller/pd-dc/e_z",
        "stim/biceps/command",
        "stim/triceps/command",
    ):
        assert np.all(np.isfinite(np.asarray(record[name]))), name
    rms_error = float(np.sqrt(np.mean((qd - q) ** 2)))
    rms_trajectory = float(np.sqrt(np.mean((qd - qd.mean()) ** 2)))  # 30 / sqrt(2) = 21 deg
    assert rms_error < 0.35 * rms_trajectory, (
        math.degrees(rms_error),
        math.degrees(rms_trajectory),
    )
    for muscle in ("biceps", "triceps"):  # both muscles take part
        assert np.ptp(np.asarray(record[f"stim/{muscle}/delivered"])) > 0, muscle


def test_bind_rejects_the_muscle_that_does_not_raise_the_angle():
    """arm_orthosis reads q positive towards extension (the paper's convention): the triceps raises
    q."""
    Simulation, stim, participant = _arm_or_skip()
    ctl = PDDC(
        Sinusoid(0.0, 1.0, 4.0),
        **ARM_GAINS,
        **estimates_from_table_i(participant),
        raises_q="biceps",
    )
    with pytest.raises(ParameterError) as exc:
        Simulation(ARM, participant, stim, ctl)
    assert exc.value.name == "raises_q"
