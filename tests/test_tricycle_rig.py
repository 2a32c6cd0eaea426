"""The split-crank tricycle rig (paper 003): closed chains that hold, energy lost only to friction
and damping, motors of torque B_e i with a current limit, power meters that read the rider's
torque."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from fesmj import OpenLoop, Rig, Simulation, Stimulator, load_participant
from fesmj.models import scene_path
from fesmj.rig.closed_chain import ClosedChain, find_legs, home_keyframe

RIG = "split_crank_tricycle"
PAIRS = (("foot_pedal_left", "pedal_left_spindle"), ("foot_pedal_right", "pedal_right_spindle"))


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(scene_path(RIG)))


def residuals(m: mujoco.MjModel, qpos_rows: np.ndarray) -> np.ndarray:
    """Foot-to-pedal distance (m) of both legs for each qpos row."""
    d = mujoco.MjData(m)
    out = []
    for q in qpos_rows:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out.append([np.linalg.norm(d.site(a).xpos - d.site(b).xpos) for a, b in PAIRS])
    return np.array(out)


def test_legs_are_found_from_the_model(model):
    legs = {leg.crank: leg for leg in find_legs(model)}
    assert set(legs) == {"crank_left", "crank_right"}
    assert (
        legs["crank_left"].joints == ("hip_left", "knee_left")
        and legs["crank_right"].side == "right"
    )


def test_home_keyframe_is_the_solved_closed_chain(model):
    """The keyframe was written by ``python -m fesmj.scenarios.tricycle.keyframe --write`` (left
    crank up, right down)."""
    key = model.key("home").qpos
    assert residuals(model, [key]).max() < 1e-8
    np.testing.assert_allclose(
        home_keyframe(model, {"crank_left": 0.0, "crank_right": math.pi}), key, atol=1e-8
    )


def test_closed_chain_holds_under_random_stimulation_and_motor_current():
    """5 s of random pulse widths (0-500 us on the six muscles, P2's strength) and random motor
    currents (+-15 A, beyond the limit): no MuJoCo warning, and every foot stays within 1 mm of its
    pedal."""
    p = load_participant(RIG, "P4")
    rng = np.random.default_rng(1)
    levels = rng.uniform(0.0, 1.0, size=(101, 8))
    muscles = list(p.muscles)
    commands = {
        mu: (lambda t, i=i: float(500.0 * levels[int(t / 0.05), i])) for i, mu in enumerate(muscles)
    }
    commands.update(
        {
            m: (lambda t, i=i: float(30.0 * levels[int(t / 0.05), i] - 15.0))
            for i, m in zip((6, 7), ("motor_left", "motor_right"), strict=True)
        }
    )
    stim = Stimulator("pulse_width", 60.0, muscles, (20.0, 500.0), 1.0)
    sim = Simulation(RIG, p, stim, OpenLoop(commands))
    rec = sim.run(5.0)  # raises SimulationDivergedError on a warning or a non-finite value
    qpos = np.column_stack([rec[f"joint/{n}"] for n in sim.rig.qpos_names])[::20]
    assert residuals(sim.model, qpos).max() < 1e-3
    assert np.ptp(rec["joint/crank_left/angle"]) > 1.0  # the cranks did move


def test_coasting_loses_energy_only_to_friction_and_damping(model):
    """From the home pose with the chain's velocities at 5 rad/s of crank, no actuation and no
    passive tissue, for 2 s: the change of kinetic + potential energy equals the work of the cranks'
    damping and Coulomb friction and of the closed chains' constraint forces (``qfrc_passive``,
    ``qfrc_constraint``) up to the integrator's error (semi-implicit Euler, 1 ms), which stays below
    1.5 % of the peak kinetic energy per second (0.17 W here); without damping and friction the
    chains' constraints do almost no work (their softness, under 0.2 % of the peak kinetic energy
    per second)."""
    for friction in (True, False):
        m = mujoco.MjModel.from_xml_path(str(scene_path(RIG)))
        m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        if not friction:
            m.dof_damping[:] = 0.0
            m.dof_frictionloss[:] = 0.0
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for leg in find_legs(m):
            chain = ClosedChain(m, leg)
            T = chain.sweep(np.array([d.qpos[chain.crank_qadr]]))["T"][0]
            d.qvel[chain.crank_dof], d.qvel[chain.dofs] = 5.0, 5.0 * T
        mujoco.mj_forward(m, d)
        e0, peak, work = float(d.energy.sum()), 0.0, 0.0
        for _ in range(2000):
            v = d.qvel.copy()
            mujoco.mj_step(m, d)
            work += m.opt.timestep * float(
                (d.qfrc_passive + d.qfrc_constraint) @ (0.5 * (v + d.qvel))
            )
            peak = max(peak, float(d.energy[1]))
        mujoco.mj_forward(m, d)
        change = float(d.energy.sum()) - e0
        assert abs(change - work) < 0.015 * peak * 2.0
        if friction:
            assert work < -5.0 and abs(change - work) < 0.1 * abs(work)
        else:
            assert -0.002 * peak * 2.0 < work <= 0.0


def test_motor_torque_is_b_e_times_current_up_to_the_limit():
    """torque = gear x current (gear = B_e = 2 N m/A, negative on the mirror-mounted left motor),
    clipped at the driver's 12.5 A."""
    rig = Rig(RIG)
    m, d = rig.model, rig.data
    for name, sign in (("motor_left", -1.0), ("motor_right", 1.0)):
        a = m.actuator(name)
        dof = int(m.jnt_dofadr[m.joint(name.replace("motor", "crank")).id])
        assert float(m.actuator_gear[a.id, 0]) == sign * 2.0
        for current, expected in ((3.0, 3.0), (-7.5, -7.5), (20.0, 12.5), (-40.0, -12.5)):
            d.ctrl[:] = 0.0
            d.ctrl[a.id] = current
            mujoco.mj_forward(m, d)
            assert d.qfrc_actuator[dof] == pytest.approx(sign * 2.0 * expected, abs=1e-9)


def test_power_meter_reads_the_weight_of_the_leg_on_a_held_crank():
    """With the left crank locked at 0 (up) the leg rests on its pedal: the meter's z reads the
    leg's weight torque on the crank, minus the torque needed to hold the side still (G of the
    closed chain) less the crank arm's own weight (0.4 kg at 8.5 cm)."""
    rig = Rig(RIG, spec_edits=[("lock_joint", {"joint": "crank_left", "name": "hold"})])
    m, d = rig.model, rig.data
    for _ in range(2000):
        mujoco.mj_step(m, d)
    chain = ClosedChain(m, next(x for x in find_legs(m) if x.crank == "crank_left"))
    G = float(chain.sweep(np.array([0.0]))["G"][0])
    arm = -0.4 * 9.81 * 0.085 * math.sin(0.0)
    reading = float(d.sensordata[rig.sensor_index("power_meter_left/z")])
    assert abs(G) > 3.0 and reading == pytest.approx(-(G - arm), rel=0.01)


def test_vector_sensors_are_flattened_into_named_components():
    rig = Rig(RIG)
    names = rig.sensor_names
    assert names[:5] == [
        "crank_left_angle",
        "crank_left_velocity",
        "power_meter_left/x",
        "power_meter_left/y",
        "power_meter_left/z",
    ]
    assert len(names) == rig.model.nsensordata
