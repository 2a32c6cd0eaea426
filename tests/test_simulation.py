"""The step loop: determinism, save/restore, isolation between simulations, the stimulator's
latching and limits, the controllers' equations, trajectories and load changes."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from fesmj import Event, OpenLoop, ParameterError, Participant, Settled, Simulation, Stimulator
from fesmj.controllers import PD, RISE
from fesmj.parts.sensors import Encoder, GaussianNoise
from fesmj.parts.trajectories import Sinusoid, Steps, SumOfSinusoids

from .conftest import LEG, FakeRig, leg_stimulator

# A second, different rig written inline (MuJoCo-test style): a horizontal pendulum with one muscle.
PENDULUM_XML = """
<mujoco model="pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <worldbody>
    <site name="origin" pos="-0.3 0 0.05"/>
    <body name="arm">
      <joint name="hinge" type="hinge" axis="0 0 1" range="-1.5 1.5" damping="0.2"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
      <site name="insertion" pos="0.05 0.03 0"/>
    </body>
  </worldbody>
  <tendon><spatial name="cable"><site site="origin"/><site site="insertion"/></spatial></tendon>
  <actuator>
    <general name="flexor" tendon="cable" gainprm="-100"/>
    <motor name="motor" joint="hinge" gear="1" ctrlrange="-5 5"/>
  </actuator>
  <sensor><jointpos name="angle" joint="hinge"/><jointvel name="rate" joint="hinge"/></sensor>
  <keyframe><key name="home" qpos="0"/></keyframe>
</mujoco>
"""
PENDULUM_PARTICIPANT = Participant(
    "pendulum",
    muscles={
        "flexor": {
            "threshold": 10.0,
            "saturation": 60.0,
            "emd": 0.03,
            "activation_rate": 10.0,
            "max_force": 200.0,
            "fatigue": {"fatigue_time": 30.0, "recovery_time": 50.0, "min_fitness": 0.2},
            "force_length": {
                "optimal_fiber_length": 0.1,
                "width": 0.5,
                "optimal_pose": {"hinge": 0.0},
            },
            "force_velocity": {"max_velocity": 1.0},
        }
    },
)


def rise_leg(participant, seed=0, noise=True, **kw):
    reference = SumOfSinusoids(math.radians(5), math.radians(50), (4.0, 6.0))
    measurements = {"knee_angle": Encoder(10000)}
    if noise:
        measurements["knee_velocity"] = GaussianNoise(0.01)
    return Simulation(
        LEG,
        participant,
        leg_stimulator(),
        RISE(reference, ks=16.0, alpha1=2.0, alpha2=2.0, beta=10.0),
        measurements=measurements,
        seed=seed,
        **kw,
    )


def pendulum_sim():
    spec = mujoco.MjSpec.from_string(PENDULUM_XML)
    stim = Stimulator("pulse_width", 40.0, ["flexor"], device_range=(20.0, 500.0), resolution=1.0)
    return Simulation(
        spec,
        PENDULUM_PARTICIPANT,
        stim,
        OpenLoop({"flexor": lambda t: 35.0 + 20.0 * math.sin(2 * t)}),
    )


def assert_same(a, b):
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ---------------------------------------------------------------- determinism, snapshots, isolation
def test_same_seed_gives_a_bit_identical_record(leg_participant):
    a = rise_leg(leg_participant, seed=7).run(3.0)
    b = rise_leg(leg_participant, seed=7).run(3.0)
    assert_same(a, b)
    c = rise_leg(leg_participant, seed=8).run(3.0)
    assert not np.array_equal(a["sensor/knee_velocity"], c["sensor/knee_velocity"])


def test_reset_replays_the_trial(leg_participant):
    sim = rise_leg(leg_participant, seed=3)
    a = sim.run(2.0)
    sim.reset()
    assert_same(a, sim.run(2.0))


def test_save_and_restore_mid_trial_reproduces_the_rest(leg_participant):
    events = (Event("load", lambda s: s.set_body_mass("weight_plates", 9.0), at=1.5),)
    sim = rise_leg(leg_participant, seed=1, events=events)
    sim.run(1.234)
    snap = sim.snapshot()
    first = sim.run(1.5)
    sim.restore(snap)
    assert sim.time == pytest.approx(1.234)
    second = sim.run(1.5)
    assert_same(first, second)
    assert second.events == [("load", 1.5)]


def test_two_simulations_stepped_alternately_do_not_interfere(leg_participant):
    alone_leg, alone_pendulum = rise_leg(leg_participant).run(2.0), pendulum_sim().run(2.0)
    leg, pendulum = rise_leg(leg_participant), pendulum_sim()
    for _ in range(20):
        leg.step(100)
        pendulum.step(100)
    assert_same(alone_leg, leg.record())
    assert_same(alone_pendulum, pendulum.record())


def test_parts_cannot_be_shared_between_live_simulations(leg_participant):
    stim = leg_stimulator()
    first = Simulation(LEG, leg_participant, stim)
    with pytest.raises(ParameterError, match="'stimulator'"):
        Simulation(LEG, leg_participant, stim)
    del first  # once its simulation is gone, a part may be reused
    Simulation(LEG, leg_participant, stim)


def test_a_model_compiles_while_another_simulation_exists(leg_participant):
    sim = rise_leg(leg_participant)
    sim.step(500)
    assert mujoco.get_mjcb_control() is None and mujoco.get_mjcb_act_gain() is None
    other = pendulum_sim()  # compiles a new model mid-trial
    mujoco.MjModel.from_xml_string(PENDULUM_XML)
    sim.step(500)
    other.step(100)
    assert np.isfinite(sim.record()["joint/knee_joint/angle"]).all()


class MuscleAndMotor(OpenLoop):
    """Drives the flexor through the stimulator and the motor directly (like a cycle's motor)."""

    def __init__(self):
        super().__init__({"flexor": lambda t: 40.0, "motor": lambda t: -2.0 if t >= 0.5 else 0.0})


def test_controllers_drive_motors_beside_muscles():
    spec = mujoco.MjSpec.from_string(PENDULUM_XML)
    stim = Stimulator("pulse_width", 40.0, ["flexor"], device_range=(20.0, 500.0), resolution=1.0)
    sim = Simulation(spec, PENDULUM_PARTICIPANT, stim, MuscleAndMotor())
    assert sim.motor_names == ["motor"]
    rec = sim.run(1.0)
    command = rec["motor/motor/command"]
    assert np.all(command[rec.time < 0.5] == 0.0) and np.all(command[rec.time >= 0.5] == -2.0)
    assert np.all(rec["stim/flexor/delivered"][1:] == 40.0)
    # the joint torque is the muscle's (tendon moment arm x tension) plus the motor's -2 N m
    d = mujoco.MjData(sim.model)
    for i in (300, 900):
        d.qpos[0] = rec["joint/hinge/angle"][i]
        mujoco.mj_forward(sim.model, d)
        muscle = -float(np.atleast_2d(d.ten_J)[0, 0]) * rec["muscle/flexor/force"][i]
        motor = -2.0 if rec.time[i] >= 0.5 else 0.0
        assert rec["joint/hinge/actuator_torque"][i] == pytest.approx(
            muscle + motor, rel=1e-9, abs=1e-12
        )
    snap = sim.snapshot()
    after = sim.run(0.5)
    sim.restore(snap)
    assert_same(after, sim.run(0.5))


# ---------------------------------------------------------------- stimulator
def test_command_is_latched_once_per_pulse_and_limits_are_counted(leg_participant):
    stim = Stimulator(
        "amplitude",
        25.0,
        ["quadriceps"],
        device_range=(0.0, 100.0),
        resolution=2.0,
        comfort_limit=70.0,
    )
    sim = Simulation(
        LEG, leg_participant, stim, OpenLoop({"quadriceps": lambda t: 10.0 + 100.0 * t})
    )
    rec = sim.run(1.0)
    t, cmd, out = rec.time, rec["stim/quadriceps/command"], rec["stim/quadriceps/delivered"]
    changes = t[1:][np.diff(out) != 0]
    assert np.allclose(np.round(changes / 0.04), changes / 0.04, atol=1e-6), (
        "delivered changes only at 25 Hz pulses"
    )
    pulses = np.arange(0, 25) * 40  # step index of each pulse
    latched = cmd[pulses]
    expected = np.minimum(np.floor(latched / 2.0 + 0.5) * 2.0, 70.0)
    np.testing.assert_allclose(out[pulses], expected)
    assert np.all(out <= 70.0) and np.all(np.mod(out, 2.0) == 0.0)
    counts = stim.counts[0]
    assert counts["pulses"] == 25 and counts["comfort_limited"] == int(np.sum(latched > 70.0)) > 0


def test_pulse_width_below_the_device_minimum_delivers_no_pulse():
    stim = Stimulator("pulse_width", 35.0, ["a"], device_range=(20.0, 500.0), resolution=1.0)
    stim.bind(0.001)
    assert stim.deliver(0, 12.0) == 0.0 and stim.counts[0]["below_minimum"] == 1
    assert stim.deliver(0, 612.4) == 500.0 and stim.counts[0]["device_limited"] == 1
    assert stim.deliver(0, 120.4) == 120.0
    assert stim.units == "us"


def test_interleaved_channels_pulse_at_their_phase():
    stim = Stimulator(
        "amplitude", 20.0, ["a", "b"], device_range=(0, 100), resolution=1, phases=(0.0, 0.5)
    )
    stim.bind(0.001)
    fired = {0: [], 1: []}
    for k in range(200):
        if k >= stim.next_pulse_step:
            for c in stim.due(k):
                fired[c].append(k)
    assert fired[0] == [0, 50, 100, 150] and fired[1] == [25, 75, 125, 175]


# ---------------------------------------------------------------- controllers
def test_rise_implements_paper_002_eq_22():
    ref = Sinusoid(0.1, 0.9, 4.0)
    ks, a1, a2, beta, dt = 20.0, 2.0, 3.0, 5.0, 0.001
    ctl = RISE(ref, ks=ks, alpha1=a1, alpha2=a2, beta=beta)
    ctl.bind(FakeRig(), dt)
    rng = np.random.default_rng(0)
    integral, e2_0 = 0.0, None
    for k in range(300):
        t = k * dt
        q, qdot = rng.uniform(0, 1), rng.uniform(-1, 1)
        v = ctl.compute(t, [q, qdot])[0]
        qd, qd_dot, _ = ref(t)
        e1 = qd - q
        e2 = (qd_dot - qdot) + a1 * e1
        e2_0 = e2 if e2_0 is None else e2_0
        expected = (ks + 1) * e2 - (ks + 1) * e2_0 + integral
        assert v == pytest.approx(expected, abs=1e-12)
        integral += ((ks + 1) * a2 * e2 + beta * np.sign(e2)) * dt
    ctl.reset()
    assert ctl.compute(0.0, [0.5, 0.2])[0] == 0.0  # V(0) = 0 after reset


def test_pd_law():
    ref = Steps([0.0], [0.5])
    ctl = PD(ref, kp=100.0, kd=10.0, offset=30.0)
    ctl.bind(FakeRig(), 0.001)
    assert ctl.compute(0.0, [0.3, 0.2])[0] == pytest.approx(30.0 + 100.0 * 0.2 + 10.0 * (-0.2))


def test_controller_state_round_trips(leg_participant):
    ctl = RISE(Sinusoid(0.1, 0.9, 4.0), ks=20.0, alpha1=2.0, alpha2=3.0, beta=5.0)
    ctl.bind(FakeRig(), 0.001)
    for k in range(100):
        ctl.compute(k * 0.001, [0.2, 0.1])
    state = ctl.get_state()
    a = [ctl.compute(k * 0.001, [0.3, -0.1])[0] for k in range(100, 200)]
    ctl.set_state(state)
    b = [ctl.compute(k * 0.001, [0.3, -0.1])[0] for k in range(100, 200)]
    assert a == b


# ---------------------------------------------------------------- trajectories
@pytest.mark.parametrize(
    "traj",
    [
        Sinusoid(0.1, 0.8, 6.0),
        SumOfSinusoids(0.1, 0.8, (4.0, 6.0)),
        SumOfSinusoids(0.1, 1.2, (2.0, 4.0, 6.0)),
    ],
    ids=["sin", "two", "triple"],
)
def test_trajectory_range_start_and_derivatives(traj):
    t = np.arange(0, 12.0, 0.001)
    q, qd, qdd = traj.evaluate(t)
    assert q.min() == pytest.approx(traj.low, abs=1e-9) and q.max() == pytest.approx(
        traj.high, abs=1e-6
    )
    assert q[0] == pytest.approx(traj.low) and qd[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(np.gradient(q, t)[1:-1], qd[1:-1], atol=2e-5)
    np.testing.assert_allclose(np.gradient(qd, t)[1:-1], qdd[1:-1], atol=2e-4)
    traj.on_grid(0.001)  # cached lookups equal the direct evaluation
    for k in (0, 1, 1023, 1024, 5000):
        assert traj(k * 0.001) == pytest.approx(tuple(float(a[k]) for a in (q, qd, qdd)), abs=1e-12)
    assert traj(0.0005)[0] == pytest.approx(float(traj.evaluate(np.array([0.0005]))[0][0]))


def test_steps():
    s = Steps([0.0, 2.0, 5.0], [0.1, 0.3, 0.2])
    assert [s(t)[0] for t in (0.0, 1.99, 2.0, 4.0, 9.0)] == [0.1, 0.1, 0.3, 0.3, 0.2]


# ---------------------------------------------------------------- protocol events
def test_load_event_fires_when_the_limb_has_settled(leg_participant):
    reference = Steps([0.0], [math.radians(30)])
    fired = []
    events = (
        Event(
            "add load",
            lambda s: (fired.append(s.time), s.set_body_mass("weight_plates", 9.0)),
            at=1.0,
            when=Settled("sensor/knee_angle", math.radians(1.5), 1.0, reference=None),
        ),
    )
    sim = Simulation(
        LEG,
        leg_participant,
        leg_stimulator(),
        RISE(reference, ks=16.0, alpha1=2.0, alpha2=2.0, beta=10.0),
        events=events,
    )
    rec = sim.run(15.0)
    assert len(fired) == 1 and rec.events[0][0] == "add load"
    t_load = fired[0]
    q = rec["sensor/knee_angle"]
    before = (rec.time >= t_load - 1.0) & (rec.time < t_load)
    assert np.ptp(q[before]) <= 2 * math.radians(1.5) + 1e-9 and t_load > 2.0
    assert sim.model.body_mass[sim.model.body("weight_plates").id] == 9.0
