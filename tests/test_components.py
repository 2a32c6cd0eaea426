"""Each muscle-pipeline component against its closed form (paper 001 eqs 3-7, paper 002 eqs 2-3)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from fesmj import OpenLoop, Simulation
from fesmj.parts.muscle import (
    FirstOrderActivation,
    HappeeForceVelocity,
    HatzeForceLength,
    LinearRecruitment,
    NoFatigue,
    RienerFatigue,
    optimal_path_length,
)
from fesmj.parts.muscle.fatigue import riener_trajectory
from fesmj.rig.passive import PassiveJointMoment
from fesmj.rig.rig import load_spec

from .conftest import LEG, leg_stimulator, open_loop_leg


# ---------------------------------------------------------------- recruitment (001 eq 6)
def test_recruitment_breakpoints_and_slope():
    rec = LinearRecruitment(threshold=30.0, saturation=80.0)
    assert rec(0.0) == 0.0 and rec(29.99) == 0.0 and rec(30.0) == 0.0
    assert rec(80.0) == 1.0 and rec(126.0) == 1.0
    assert rec(55.0) == pytest.approx(0.5, abs=1e-15)
    slope = (rec(60.0) - rec(40.0)) / 20.0
    assert slope == pytest.approx(1.0 / 50.0, rel=1e-12)
    assert rec.inverse(0.5) == pytest.approx(55.0)


# ---------------------------------------------------------------- activation (001 eq 5)
def test_activation_step_response_is_first_order():
    act = FirstOrderActivation(rate=12.5)
    dt = 0.001
    act.bind(dt)
    xs = []
    for _ in range(1000):
        xs.append(act.x)
        act.advance(1.0)
    t = np.arange(1000) * dt
    np.testing.assert_allclose(xs, 1.0 - np.exp(-12.5 * t / 2.0), rtol=0, atol=1e-12)
    assert act.time_constant == pytest.approx(0.16)


# ---------------------------------------------------------------- fatigue (001 eq 7, section 2.1)
def test_fatigue_exponential_solutions():
    dt, n = 0.001, 60_000
    t = np.arange(1, n + 1) * dt
    fat = RienerFatigue(fatigue_time=43.3, recovery_time=72.0, min_fitness=0.188)
    fat.bind(dt)
    phis = []
    for _ in range(n):
        fat.advance(1.0)
        phis.append(fat.phi)
    np.testing.assert_allclose(phis, 0.188 - (0.188 - 1.0) * np.exp(-t / 43.3), rtol=0, atol=1e-10)
    phi0 = fat.phi
    phis = []
    for _ in range(n):
        fat.advance(0.0)
        phis.append(fat.phi)
    np.testing.assert_allclose(phis, 1.0 + (phi0 - 1.0) * np.exp(-t / 72.0), rtol=0, atol=1e-10)


def test_vectorised_fatigue_is_the_plants_riener_fatigue():
    dt, rng = 0.001, np.random.default_rng(4)
    x = np.clip(
        np.cumsum(rng.normal(0, 0.05, 20000)), 0.0, 1.0
    )  # an arbitrary activation in [0, 1]
    plant = RienerFatigue(19.7, 126.0, 0.138, initial=0.9)
    plant.bind(dt)
    reference = []
    for xk in x:
        reference.append(plant.phi)
        plant.advance(xk)
    np.testing.assert_allclose(
        riener_trajectory(x, dt, 19.7, 126.0, 0.138, 0.9), reference, rtol=1e-10
    )
    t = np.arange(5000) * dt  # closed forms at x = 1 and x = 0
    np.testing.assert_allclose(
        riener_trajectory(np.ones(5000), dt, 20.0, 100.0, 0.2, 1.0),
        0.2 + 0.8 * np.exp(-t / 20.0),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        riener_trajectory(np.zeros(5000), dt, 20.0, 100.0, 0.2, 0.3),
        1.0 - 0.7 * np.exp(-t / 100.0),
        rtol=1e-12,
    )


def test_fatigue_stays_within_bounds_and_can_be_switched_off():
    fat = RienerFatigue(20.0, 100.0, 0.3)
    fat.bind(0.01)
    rng = np.random.default_rng(1)
    for x in rng.uniform(0, 1, 20_000):
        fat.advance(float(x))
        assert 0.3 - 1e-12 <= fat.phi <= 1.0 + 1e-12
    off = NoFatigue()
    off.bind(0.001)
    off.advance(1.0)
    assert off.phi == 1.0


# ------------------------------------------------------ force-length / force-velocity (001 eqs 3-4)
def test_force_length_peaks_at_optimal_length():
    fl = HatzeForceLength(optimal_fiber_length=0.09, width=0.6)
    fl.bind(0.44)
    assert fl(0.44) == 1.0
    assert fl(0.44 + 0.6 * 0.09) == pytest.approx(math.exp(-1.0), rel=1e-12)
    assert fl(0.44 - 0.6 * 0.09) == pytest.approx(math.exp(-1.0), rel=1e-12)
    lengths = np.linspace(0.35, 0.53, 181)
    assert lengths[np.argmax([fl(L) for L in lengths])] == pytest.approx(0.44, abs=1e-9)


def test_force_length_peak_is_at_the_participants_optimal_pose(leg_participant):
    sim = Simulation(LEG, leg_participant, leg_stimulator())
    mu = sim.muscles[0]
    q_opt = leg_participant.muscles["quadriceps"]["force_length"]["optimal_pose"]["knee_joint"]
    aid = sim.model.actuator("quadriceps").id
    values = {}
    for q in np.radians(np.arange(-15, 91, 1.0)):
        length = optimal_path_length(sim.model, aid, {"knee_joint": q})
        values[q] = mu.force_length(length)
    best = max(values, key=values.get)
    assert best == pytest.approx(q_opt, abs=math.radians(0.6))
    assert mu.force_length(
        optimal_path_length(sim.model, aid, {"knee_joint": q_opt})
    ) == pytest.approx(1.0, abs=1e-12)


def test_force_velocity_shape():
    fv = HappeeForceVelocity(max_velocity=0.5)
    assert fv(0.0) == pytest.approx(1.0, abs=1e-3)
    v = np.linspace(-1.0, 1.0, 201)
    f = np.array([fv(x) for x in v])
    assert np.all(np.diff(f) >= 0), "force must rise from shortening to lengthening"
    assert f.min() >= 0.0 and fv(-0.5) < 0.05 and fv(0.5) > 1.3


# ------------------------------------------------------- delay + activation in the loop, both paths
@pytest.mark.parametrize("native", [True, False])
def test_delay_is_an_exact_shift_and_activation_follows_closed_form(leg_participant, native):
    """A step of stimulation latched at t_on reaches the activation exactly tau later, and from then
    on x(t) = u (1 - exp(-w (t - t_on - tau) / 2)) (delay: native MuJoCo history or Python
    buffer)."""
    t_on, command = 0.2, 60.0
    # a pulse every physics step, so the command is latched exactly at t_on
    sim = open_loop_leg(
        leg_participant,
        lambda t: command if t >= t_on - 1e-9 else 0.0,
        frequency=1000.0,
        fatigue=False,
        native=native,
    )
    assert sim.muscles[0].pools[0].native is native
    rec = sim.run(1.0)
    p = leg_participant.muscles["quadriceps"]
    tau, w = p["emd"], p["activation_rate"]
    u = (command - p["threshold"]) / (p["saturation"] - p["threshold"])
    t, x = rec.time, rec["muscle/quadriceps/activation"]
    start = t_on + tau
    assert np.all(x[t <= start + 1e-9] == 0.0)
    assert (
        x[np.searchsorted(t, start + 0.001 - 1e-9)] > 0.0
    )  # moves one physics step after t_on + tau
    after = t > start
    expected = u * (1.0 - np.exp(-w * (t[after] - start) / 2.0))
    np.testing.assert_allclose(x[after], expected, rtol=0, atol=1e-12)


def test_native_and_python_paths_give_the_same_trial(leg_participant):
    def trial(native):
        sim = open_loop_leg(
            leg_participant, lambda t: 40.0 + 30.0 * math.sin(3.0 * t), native=native
        )
        return sim, sim.run(3.0)

    (native, a), (python, b) = trial(True), trial(False)
    assert native.model.nu == 2 and python.model.nu == 1  # the native pool's helper actuator
    for name in (
        "muscle/quadriceps/activation",
        "muscle/quadriceps/force",
        "joint/knee_joint/angle",
    ):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9)


class CountingDelay:
    """A custom delay (the README's swap): the same shift, counting its calls."""

    def __init__(self, tau):
        self.tau, self.calls = tau, 0

    def bind(self, dt):
        self.n, self.buffer = round(self.tau / dt), []

    def step(self, u):
        self.calls += 1
        self.buffer.append(u)
        return self.buffer.pop(0) if len(self.buffer) > self.n else 0.0


@pytest.mark.parametrize("native", [True, False])
def test_swapping_a_stage_changes_what_runs(leg_participant, native):
    """The simulation decides how a pool runs from the stages it holds when it is built: after the
    README's swap the custom delay runs (MuJoCo's native delay does not), with the same result."""
    mu = leg_participant.build_muscles()[0]
    mu.delay = CountingDelay(mu.delay.tau)
    sim = open_loop_leg(leg_participant, lambda t: 50.0, muscles=[mu], native=native)
    reference = open_loop_leg(leg_participant, lambda t: 50.0, native=native)
    a, b = sim.run(1.0), reference.run(1.0)
    assert mu.delay.calls == 1000 and not mu.pools[0].native and sim.model.nu == 1
    assert reference.muscles[0].pools[0].native is native
    np.testing.assert_allclose(
        a["muscle/quadriceps/activation"], b["muscle/quadriceps/activation"], rtol=0, atol=1e-9
    )


# --------------------------------------------------------------- passive moments and torque balance
def test_passive_moment_form():
    pm = PassiveJointMoment(k1=13.6, k2=0.6, k3=0.175, B1=0.2, B2=10.0, B3=1.5)
    assert pm.elastic(0.175) == 0.0
    assert pm.elastic(0.0) > 0.0 > pm.elastic(1.0)  # restoring towards k3
    assert pm.viscous(1.0) < 0.0 < pm.viscous(-1.0)  # dissipative
    assert pm(0.5, 0.3) == pytest.approx(pm.elastic(0.5) + pm.viscous(0.3))
    assert pm.viscous(2.0) == pytest.approx(0.2 * math.tanh(-20.0) - 3.0)


def _frictionless_leg():
    spec = load_spec(LEG)
    spec.joint("knee_joint").frictionloss = 0.0
    return spec


def _gravity_torque(model, q):
    d = mujoco.MjData(model)
    d.qpos[0] = q
    mujoco.mj_forward(model, d)
    return -float(d.qfrc_bias[0])


def test_hanging_leg_rests_where_elastic_and_gravity_moments_balance(leg_participant):
    sim = Simulation(_frictionless_leg(), leg_participant, leg_stimulator())
    rec = sim.run(20.0)
    pm = leg_participant.passive_moments()["knee_joint"]
    q_eq = brentq(lambda q: pm.elastic(q) + _gravity_torque(sim.model, q), -0.5, 1.0)
    assert rec["joint/knee_joint/angle"][-1] == pytest.approx(q_eq, abs=1e-5)
    assert abs(rec["joint/knee_joint/velocity"][-1]) < 1e-5


def test_stimulated_leg_rests_where_muscle_passive_and_gravity_torques_balance(leg_participant):
    """Constant stimulation, fatigue off: at rest F = F_m u f_L(q) (f_V = 1), and the tendon's
    moment arm times F balances the passive and gravity moments (moment arm from MuJoCo's tendon
    Jacobian)."""
    command = 60.0
    sim = Simulation(
        _frictionless_leg(),
        leg_participant,
        leg_stimulator(),
        OpenLoop({"quadriceps": lambda t: command}),
        fatigue=False,
    )
    rec = sim.run(25.0)
    p = leg_participant.muscles["quadriceps"]
    u = (command - p["threshold"]) / (p["saturation"] - p["threshold"])
    pm = leg_participant.passive_moments()["knee_joint"]
    mu, m = sim.muscles[0], sim.model
    d = mujoco.MjData(m)

    def balance(q):
        d.qpos[0] = q
        mujoco.mj_forward(m, d)
        arm = -float(np.atleast_2d(d.ten_J)[0, 0])
        force = p["max_force"] * u * mu.force_length(float(d.ten_length[0]))
        return arm * force + pm.elastic(q) + _gravity_torque(m, q)

    q_eq = brentq(balance, 0.0, 1.5)
    assert rec["joint/knee_joint/angle"][-1] == pytest.approx(q_eq, abs=1e-4)
    torque = rec["joint/knee_joint/actuator_torque"][-1]
    assert torque == pytest.approx(-pm.elastic(q_eq) - _gravity_torque(m, q_eq), rel=1e-3)
