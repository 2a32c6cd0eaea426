"""Paper 003's controllers against their equations (8, 10, 11-16), the regressor against the rig's
dynamics, and the stimulation windows against the closed chain's transfer ratios."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fesmj import Rig
from fesmj.controllers.adaptive_admittance import (
    PAPER_GAMMA,
    AdaptiveAdmittance,
    adaptive_admittance,
    nominal_theta,
    regressor,
)
from fesmj.controllers.admittance import AdmittanceFilter
from fesmj.controllers.cadence import RPM, Cadence, CadenceRamp, cadence_law
from fesmj.errors import ParameterError
from fesmj.rig.closed_chain import ClosedChain, find_legs
from fesmj.scenarios.tricycle.crank_windows import CrankWindows, intervals, transfer_ratios

from .conftest import assert_kernel_is_pure

RIG = "split_crank_tricycle"
CADENCE = dict(alpha=2.75, k1=4.25, k2=0.1, k3=0.1, k4=0.1, B_m=0.05, rho=65.0)


@pytest.fixture(scope="module")
def rig() -> Rig:
    return Rig(RIG)


@pytest.fixture(scope="module")
def ratios(rig):
    return transfer_ratios(rig.model)


# ---------------------------------------------------------------- windows (eq 4)


def test_quadriceps_window_is_where_knee_extension_drives_the_crank_forward(ratios):
    left = ratios["crank_left"]
    pattern = CrankWindows()
    pattern.bind(
        Rig(RIG), ["quadriceps_left", "hamstrings_left", "gluteals_left", "quadriceps_right"]
    )
    table = np.array(pattern.tables[0]) > 0.5
    assert table.any() and np.all(
        left["T_knee_left"][table] > 0.0
    )  # knee extends as the crank advances
    assert np.all(
        left["T_quadriceps_left_tendon"][table] >= 0.5 * left["T_quadriceps_left_tendon"].max()
    )
    # hamstrings (biarticular): where their hip and knee actions together drive the crank, the peak
    # in the knee-flexion half of the cycle (the pedal pulled back); gluteals: where the hip extends
    ham, T_ham = np.array(pattern.tables[1]) > 0.5, left["T_hamstrings_left_tendon"]
    assert np.all(T_ham[ham] > 0.0) and left["T_knee_left"][np.argmax(T_ham)] < 0.0
    glut = np.array(pattern.tables[2]) > 0.5
    assert glut.any() and np.all(left["T_hip_left"][glut] > 0.0)


def test_right_windows_are_the_left_ones_shifted_by_pi(rig):
    """Each leg's window in its own crank angle is the same (symmetric rig); in the left crank's
    angle (the right crank is pi ahead) the right leg's is the left's shifted by pi."""
    channels = [
        f"{m}_{x}" for x in ("left", "right") for m in ("quadriceps", "hamstrings", "gluteals")
    ]
    pattern = CrankWindows()
    pattern.bind(rig, channels)
    tables = np.array(pattern.tables)
    for m in range(3):
        left, right = tables[m], tables[3 + m]
        np.testing.assert_array_equal(left, right)
        in_left_angle = np.roll(right, len(right) // 2)  # sigma_R as a function of q_L = q_R - pi
        assert intervals(in_left_angle) == [
            ((a + 180.0) % 360.0, (b + 180.0) % 360.0) for a, b in intervals(left)
        ]


def test_pattern_gates_each_side_at_its_advanced_crank_angle(rig):
    """Each channel's command is sigma_m(q + 0.1 q') u_h of its side; sigma, q_stim and u_h are
    recorded."""
    pattern = CrankWindows(advance=0.1)
    pattern.bind(rig, ["quadriceps_left", "quadriceps_right"])
    ((start, end),) = pattern.intervals()["quadriceps_left"]
    readings = [0.0] * len(rig.sensor_names)
    iq, iv = rig.sensor_index("crank_left_angle"), rig.sensor_index("crank_left_velocity")
    jq = rig.sensor_index("crank_right_angle")
    inside = math.radians(start + 5.0)
    readings[iq], readings[iv] = (
        inside - 0.1 * 5.0 + 4 * math.pi,
        5.0,
    )  # q_stim = inside (two turns on)
    readings[jq] = math.radians(start - 20.0)  # right: before its window
    commands = [0.0, 0.0]
    pattern.apply(0.0, readings, [40.0, 50.0], commands)
    assert commands == [40.0, 0.0]
    assert pattern.signals[:2] == [1.0, 0.0] and pattern.signals[2] == pytest.approx(inside)
    assert pattern.signal_names[4:] == ("u_h_left", "u_h_right")
    assert pattern.signals[4:] == [40.0, 50.0]  # the inputs it gated, recorded as sent


def test_windows_can_be_given_explicitly(rig):
    pattern = CrankWindows(windows={"quadriceps_left": [[300.0, 40.0]]})
    pattern.bind(rig, ["quadriceps_left"])
    assert pattern.intervals()["quadriceps_left"] == [(300.0, 40.0)]
    with pytest.raises(ParameterError):
        CrankWindows(threshold=1.5)


def test_the_kernels_parameters_are_built_once_and_again_when_advance_or_the_windows_change(rig):
    """A compiled call gathers them every time (about 1450 values): the same list while nothing
    changed, a new one when ``advance`` changes or a bind gives other windows."""
    pattern = CrankWindows(advance=0.1)
    pattern.bind(rig, ["quadriceps_left", "quadriceps_right"])
    first = pattern.kernel_params()
    assert pattern.kernel_params() is first and first[0] == 0.1
    pattern.advance = 0.05
    assert pattern.kernel_params()[0] == 0.05 and pattern.kernel_params()[4:] == first[4:]
    tables = len(first) - len(pattern.tables[0])
    pattern.explicit = {"quadriceps_left": [[300.0, 40.0]], "quadriceps_right": [[120.0, 220.0]]}
    pattern.bind(rig, ["quadriceps_left", "quadriceps_right"])
    rebuilt = pattern.kernel_params()
    assert rebuilt[tables:] == [float(v) for v in pattern.tables[1]]
    assert rebuilt[tables:] != first[tables:]


# ---------------------------------------------------------------- cadence controller (eqs 5, 6, 8)


def test_cadence_law_is_eq_8_with_saturation_and_no_negative_pulses():
    e, e_dot = 0.2, 0.5
    r = e_dot + CADENCE["alpha"] * e
    z = math.hypot(e, r)
    u = (CADENCE["k1"] * r + (0.1 + 0.1 * z + 0.1 * z * z)) / CADENCE["B_m"]
    args = [CADENCE[k] for k in ("alpha", "k1", "k2", "k3", "k4")] + [
        1.0 / CADENCE["B_m"],
        CADENCE["rho"],
    ]
    assert cadence_law(*args, e, e_dot) == pytest.approx((r, u, min(u, 65.0)))
    assert u > 65.0  # saturated at rho
    assert cadence_law(*args, 0.001, 0.0)[2] == pytest.approx(
        cadence_law(*args, 0.001, 0.0)[1]
    )  # below rho: u
    r_neg, u_neg, u_h = cadence_law(*args, -0.05, -0.2)
    assert r_neg < 0.0 and u_neg < 0.0 and u_h == 0.0  # ahead of q_d: no stimulation


def test_cadence_ramp_is_smooth_and_reaches_the_cadence():
    ramp = CadenceRamp(50.0, 20.0, start=1.0)
    t = np.linspace(0.0, 30.0, 3001)
    q, qd, qdd = ramp.evaluate(t)
    assert q[0] == 1.0 and qd[0] == 0.0 and qd[-1] == pytest.approx(50.0 * RPM)
    np.testing.assert_allclose(np.gradient(q, t), qd, atol=2e-3)
    np.testing.assert_allclose(np.gradient(qd, t), qdd, atol=2e-3)
    np.testing.assert_allclose(
        [ramp.kernel(ramp.p, float(x)) for x in t[::50]],
        np.column_stack([q, qd, qdd])[::50],
        atol=1e-12,
    )


def test_cadence_controller_is_off_before_t_on_and_its_kernel_is_pure(rig):
    ctl = Cadence(CadenceRamp(50.0, 20.0), **CADENCE, t_on=1.0)
    ctl.bind(rig, 0.002)
    readings = [[0.0] * len(rig.sensor_names) for _ in range(1000)]
    assert ctl.compute(0.5, readings[250])[0] == 0.0
    assert ctl.compute(25.0, readings[0])[0] == 65.0  # far behind q_d: saturated
    assert_kernel_is_pure(ctl, readings, start=990, dt=0.002)


def test_aligned_cadence_controller_starts_its_error_at_0_when_it_switches_on(rig):
    """``align``: at t_on q_d is shifted by the crank's lag (2 rad here), e = 0 then, and from then
    on e = q_ref(t) + offset - q; without it e is the lag (and eq 8 saturates)."""
    ramp = CadenceRamp(50.0, 20.0)
    y = [0.0] * len(rig.sensor_names)
    iq = rig.sensor_index("crank_left_angle")
    names = Cadence.signal_names
    for align in (False, True):
        ctl = Cadence(ramp, **CADENCE, t_on=20.0, align=align)
        ctl.bind(rig, 0.002)
        ctl.reset()
        lag = 2.0
        y[iq] = ramp(20.0)[0] - lag
        ctl.compute(20.0, y)
        e_on = ctl.signals[names.index("e")]
        y[iq] = ramp(21.0)[0] - lag - 0.1  # 0.1 rad more behind a second later
        ctl.compute(21.0, y)
        e_later = ctl.signals[names.index("e")]
        if align:
            assert e_on == pytest.approx(0.0, abs=1e-12) and e_later == pytest.approx(0.1)
        else:
            assert e_on == pytest.approx(lag) and e_later == pytest.approx(lag + 0.1)
    ctl.reset()  # a new trial re-anchors
    assert ctl.s == [0.0, 0.0]


def test_aligned_motor_controller_starts_xi_at_0_on_each_side(rig):
    """``align`` on the motor controller: before t_on xi is the ramp's lag, at t_on each side's
    q_d takes up its own crank's lag (1.5 and 2.5 rad here), so xi = 0 on both."""
    ctl = motor_controller(rig, t_on=1.0, align=True)
    ctl.reset()
    y = [0.0] * len(rig.sensor_names)
    left, right = rig.sensor_index("crank_left_angle"), rig.sensor_index("crank_right_angle")
    qd = ctl.reference_at(1.0)[0]
    y[left], y[right] = qd - 1.5, qd + math.pi - 2.5
    ctl.compute(0.5, y)
    xi = ctl.signal_names.index("xi_left")
    assert ctl.signals[xi] == pytest.approx(ctl.reference_at(0.5)[0] - y[left])
    ctl.compute(1.0, y)
    for x in ("left", "right"):
        assert ctl.signals[ctl.signal_names.index(f"xi_{x}")] == pytest.approx(0.0, abs=1e-12), x


# ---------------------------------------------------------------- admittance filter (eq 10)


def test_admittance_filter_follows_the_closed_form_step_response():
    f = AdmittanceFilter(M_d=2.0, B_d=1.0, tau_d=0.3)
    f.bind(0.002)
    for k in range(1, 5001):
        qdd = f.step(1.3)
        q_a, v_a = f.step_response(1.3, k * 0.002)
        assert f.s == pytest.approx([q_a, v_a], rel=1e-9, abs=1e-12)
    assert f.s[1] == pytest.approx(
        1.0 * (1.0 - math.exp(-5.0))
    )  # (tau - tau_d) / B_d (1 - e^{-t B_d / M_d})
    assert qdd == pytest.approx((1.0 - f.step_response(1.3, 9.998)[1]) / 2.0, rel=1e-6)


# ---------------------------------------------------------------- motor controller (eqs 11-16)


def test_regressor_is_eq_14_of_the_eight_parameter_model():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, q_dot, a, v, w = rng.normal(size=5)
        th = rng.normal(size=8)
        M = th[0] + th[1] * math.cos(2 * q) + th[2] * math.sin(2 * q)
        V = (-th[1] * math.sin(2 * q) + th[2] * math.cos(2 * q)) * q_dot  # = M'(q) q' / 2
        G = (
            th[3] * math.cos(q)
            + th[4] * math.sin(q)
            + th[5] * math.cos(2 * q)
            + th[6] * math.sin(2 * q)
        )
        assert float(np.dot(regressor(q, q_dot, a, v, w), th)) == pytest.approx(
            M * a + V * v + G + th[7] * w
        )


def test_nominal_theta_fits_the_rigs_closed_chain_dynamics(rig):
    theta, fit = nominal_theta(rig.model)
    assert fit["M_residual_sd"] < 0.5 * fit["M_sd"] and fit["G_residual_sd"] < 0.12 * fit["G_sd"]
    assert theta == pytest.approx(
        nominal_theta(rig.model, "crank_right")[0], abs=1e-9
    )  # symmetric sides
    chain = ClosedChain(rig.model, find_legs(rig.model)[0])
    q = np.array([0.3, 2.0])
    sweep = chain.sweep(q)
    G = [
        theta[3] * math.cos(x)
        + theta[4] * math.sin(x)
        + theta[5] * math.cos(2 * x)
        + theta[6] * math.sin(2 * x)
        for x in q
    ]
    np.testing.assert_allclose(G, sweep["G"], atol=2.5)


def motor_controller(rig, **kw) -> AdaptiveAdmittance:
    ctl = AdaptiveAdmittance(
        CadenceRamp(50.0, 0.0), tau_d=0.2, beta=0.15, k5=7.5, cadence=CADENCE, **kw
    )
    ctl.bind(rig, 0.002)
    return ctl


def test_motor_command_is_eq_15_with_the_mirror_mounted_left_motor(rig):
    theta = [0.2, 0.03, 0.09, -8.0, -9.0, 0.6, -1.9, 0.4]
    ctl = motor_controller(rig, theta0=theta, gamma=[0.0] * 8)
    y = [0.0] * len(rig.sensor_names)
    y[rig.sensor_index("crank_left_angle")], y[rig.sensor_index("crank_left_velocity")] = 0.4, 5.0
    y[rig.sensor_index("crank_right_angle")], y[rig.sensor_index("crank_right_velocity")] = (
        0.5 + math.pi,
        5.5,
    )
    out = ctl.compute(1.0, y)
    qd, qd_dot, qdd = ctl.reference_at(1.0)
    for x, (q, q_dot, sign) in enumerate(((0.4, 5.0, -1.0), (0.5 + math.pi, 5.5, 1.0))):
        xi = qd + math.pi * x - q  # Xi = Xi' = 0: the filters start at rest,
        psi = (qd_dot - q_dot) + 0.15 * xi  # Xi'' = (0 - tau_d) / M_d with tau = 0
        a = -0.2 / 2.0 + qdd + 0.15 * psi - 0.15**2 * xi
        Y = regressor(q, q_dot, a, qd_dot + 0.15 * xi, qd_dot - psi + 0.15 * xi)
        u_h = cadence_law(
            2.75, 4.25, 0.1, 0.1, 0.1, 20.0, 65.0, qd + math.pi * x - q, qd_dot - q_dot
        )[2]
        torque = (
            float(np.dot(Y, theta))
            + 7.5 * psi
            + (0.001 + 0.001 * math.sqrt(xi * xi + psi * psi) + 0.001 * u_h)
            * math.copysign(1.0, psi)
        )
        assert out[x] == pytest.approx(
            np.clip(sign * torque / 2.0, -12.5, 12.5)
        )  # left: forward torque, negative current


def test_adaptation_is_eq_16_with_the_projection(rig):
    """One step: theta_hat += dt Gamma Y^T psi; a component at a bound that the update would push
    out stays at the bound; Gamma = 0 (Protocol B) leaves theta_hat unchanged."""
    lo, hi = [-1.0] * 8, [1.0] * 8
    theta0 = [0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0]
    ctl = motor_controller(rig, theta0=theta0, theta_min=lo, theta_max=hi)
    y = [0.0] * len(rig.sensor_names)
    y[rig.sensor_index("crank_left_angle")] = 0.3
    y[rig.sensor_index("crank_right_angle")] = 0.3 + math.pi
    ctl.compute(1.0, y)
    qd, qd_dot, qdd = ctl.reference_at(1.0)
    xi = qd - 0.3
    psi = qd_dot + 0.15 * xi
    Y = regressor(
        0.3,
        0.0,
        -0.1 + qdd + 0.15 * psi - 0.15**2 * xi,
        qd_dot + 0.15 * xi,
        qd_dot - psi + 0.15 * xi,
    )
    step = [0.002 * g * yi * psi for g, yi in zip(PAPER_GAMMA, Y, strict=True)]
    expected = [min(max(t + d, -1.0), 1.0) for t, d in zip(theta0, step, strict=True)]
    for i in (3, 4):  # at the bound: stays there if pushed outward
        if (theta0[i] >= 1.0 and step[i] > 0) or (theta0[i] <= -1.0 and step[i] < 0):
            expected[i] = theta0[i]
    assert ctl.s[4:12] == pytest.approx(expected, abs=1e-15)
    assert sum(1 for i in (3, 4) if expected[i] == theta0[i]) >= 1  # the projection acted
    frozen = motor_controller(rig, theta0=theta0, theta_min=lo, theta_max=hi, gamma=[0.0] * 8)
    frozen.compute(1.0, y)
    assert frozen.s[4:12] == theta0


def test_motor_controller_kernel_is_pure_and_averages_torque_per_revolution(rig):
    ctl = motor_controller(rig, torque_cells=36)
    readings = []
    for k in range(900):
        y = [0.0] * len(rig.sensor_names)
        q = 5.0 * k * 0.002
        y[rig.sensor_index("crank_left_angle")], y[rig.sensor_index("crank_left_velocity")] = q, 5.0
        y[rig.sensor_index("crank_right_angle")], y[rig.sensor_index("crank_right_velocity")] = (
            q + math.pi,
            5.0,
        )
        y[rig.sensor_index("power_meter_left/z")] = 1.0 + 3.0 * math.sin(
            q
        )  # mean 1 over a revolution
        y[rig.sensor_index("power_meter_right/z")] = 1.0 - 3.0 * math.sin(q)
        readings.append(y)
    for k in range(890):
        ctl.compute(k * 0.002, readings[k])
    names = ctl.signal_names
    assert ctl.signals[names.index("tau_left")] == pytest.approx(1.0, abs=0.05)
    assert ctl.signals[names.index("tau_right")] == pytest.approx(1.0, abs=0.05)
    assert_kernel_is_pure(ctl, readings, start=890, dt=0.002)
    assert adaptive_admittance is type(ctl).kernel


def test_bad_gains_are_typed_errors(rig):
    with pytest.raises(ParameterError, match="theta0"):
        AdaptiveAdmittance(
            CadenceRamp(), 0.2, 0.15, 7.5, CADENCE, theta0=[5.0] * 8, theta_max=[1.0] * 8
        )
    with pytest.raises(ParameterError, match="cadence"):
        AdaptiveAdmittance(CadenceRamp(), 0.2, 0.15, 7.5, {"alpha": 1.0})
    with pytest.raises(ParameterError, match="gamma"):
        AdaptiveAdmittance(CadenceRamp(), 0.2, 0.15, 7.5, CADENCE, gamma=[0.1] * 7)
    with pytest.raises(ParameterError, match="k1"):
        Cadence(CadenceRamp(), alpha=2.0, k1=-1.0, B_m=0.1, rho=50.0)


def test_rider_tremor_and_volition(rig):
    """Tremor: A sin(2 pi f t), the right side in anti-phase; volition: no push before t_on, a push
    along the transfer ratios when the displayed side is slow."""
    from fesmj.controllers.rider import Rider

    ctl = Rider(
        CadenceRamp(50.0, 0.0),
        tremor={"knee_right": 2.0, "hip_left": 1.0},
        frequency=5.0,
        volition={"k_p": 2.0, "k_i": 0.0, "tau_h": 0.1, "max": 5.0},
        t_on=1.0,
    )
    ctl.bind(rig, 0.002)
    y = [0.0] * len(rig.sensor_names)
    out = ctl.compute(0.05, y)  # quarter period of 5 Hz: sin = 1
    assert out == pytest.approx([1.0, 0.0, 0.0, -2.0])
    for k in range(500):
        out = ctl.compute(1.0 + k * 0.002, y)  # crank standing still: 50 RPM too slow
    assert ctl.signals[0] == pytest.approx(5.0)  # effort at its maximum
    mujoco_model = rig.model
    T = ClosedChain(mujoco_model, find_legs(mujoco_model)[0]).sweep(np.array([0.0]))["T"][0]
    assert np.sign(out[0] - math.sin(2 * math.pi * 5.0 * (1.0 + 499 * 0.002))) == np.sign(T[0])
