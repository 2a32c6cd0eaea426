"""The Python step loop of :class:`~fesmj.engine.simulation.Simulation`.

One physics step k (t = k dt):

1. ``mj_step1``: positions, velocities, sensors of the current state;
2. every ``sample_every`` steps: read the sensors through their measurement models, fire due
   events, run each controller whose period has come (its outputs go to the stimulation signals or
   the motors' ``ctrl``), then the stimulation pattern turns the signals into channel commands;
3. at the stimulator's pulse times: latch each pulsing channel's command, apply the device limits
   and hand the delivered value to the pools the channel drives (recruitment);
4. every muscle advances its pools and writes its tension into ``ctrl``; the passive joint moments
   go into ``qfrc_applied``;
5. ``mj_step2``: actuation and integration; the step's row is recorded.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco

from fesmj.rig.passive import PassiveJointMoment, passive_moment

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation


def run_steps(sim: Simulation, n: int) -> None:
    """Advance ``sim`` by ``n`` physics steps.

    One function of about 90 lines on purpose: it is the hot loop, and every attribute it needs is
    bound to a local before the loop (a local read costs a fraction of an attribute lookup, and a
    function call per stage would cost more than the stage's arithmetic)."""
    m, d = sim.rig.model, sim.rig.data
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    dt, rng = sim.timestep, sim.rng
    stim = sim.stimulator
    stim_s = stim.s
    due, deliver, targets = stim.due, stim.deliver, sim._targets
    delivered = stim.delivered  # kept here, updated at pulses (a slice per step costs more)
    stack, pattern = sim.stack, sim.pattern
    ctls = [(c, every, _writer(sim, c)) for c, every in zip(stack.controllers, stack.every)]
    single = ctls[0][0] if len(ctls) == 1 else None
    sample_every = stack.sample_every
    # the common case: one controller every physics step, its outputs the pattern's inputs in order
    every_step = (
        single.compute if single is not None and stack.every == [1] and ctls[0][2] is None else None
    )
    values, commands, motor_values = sim._values, sim._commands, sim._motor_values
    motors = [(m.actuator(a).id, i) for i, a in enumerate(sim.motor_names)]
    direct = pattern.direct
    measures = sim._measures
    updates = [mu.update for mu in sim.muscles]
    one_muscle = updates[0] if len(updates) == 1 else None
    native = any(p.native for mu in sim.muscles for p in mu.pools)
    passive = [
        (dof, qa, fn.p if type(fn) is PassiveJointMoment else None, fn)
        for dof, qa, fn in sim._passive
    ]
    sensordata, qpos, qvel, act = d.sensordata, d.qpos, d.qvel, d.act
    length, velocity = d.actuator_length, d.actuator_velocity
    qfrc_applied, qfrc_actuator, ctrl = d.qfrc_applied, d.qfrc_actuator, d.ctrl
    record, chunk = sim.recorder.rows.append, sim._chunk
    readings, pending = sim._readings, sim._pending
    signals = (
        single.signals if single is not None else [x for c in stack.controllers for x in c.signals]
    )
    psignals = pattern.signals
    k, stop = sim._k, sim._k + n
    try:
        while k < stop:
            t = k * dt
            step1(m, d)
            if sample_every == 1 or k % sample_every == 0:
                readings = sensordata.tolist()
                if measures:
                    for i, fn, src in measures:
                        readings[i] = fn(readings[src], rng)
                if pending:
                    sim._k, sim._readings = k, readings
                    sim.fire_events(t)
                if every_step is not None:
                    values[:] = every_step(t, readings)
                else:
                    for ctl, every, write in ctls:
                        if k % every == 0:
                            if write is None:
                                values[:] = ctl.compute(t, readings)
                            else:
                                write(ctl.compute(t, readings))
                if single is not None:
                    signals = single.signals
                elif ctls:
                    signals = [x for c in stack.controllers for x in c.signals]
                if motors:
                    for aid, i in motors:
                        ctrl[aid] = motor_values[i]
                if not direct:
                    pattern.apply(t, readings, values, commands)
                    psignals = pattern.signals
            if k >= stim_s[0]:
                for c in due(k):
                    delivered[c] = v = deliver(c, commands[c])
                    for mu, pool, slot in targets[c]:
                        mu.stimulate(pool, slot, v)
            a = act.tolist() if native else None
            lengths, velocities = length.tolist(), velocity.tolist()
            if one_muscle is not None:
                mvals = one_muscle(a, lengths, velocities)
            else:
                mvals = ()
                for update in updates:
                    mvals += update(a, lengths, velocities)
            q, qd = qpos.tolist(), qvel.tolist()
            ptau = []
            for dof, qa, p, fn in passive:
                tau = passive_moment(p, q[qa], qd[dof]) if p is not None else fn(q[qa], qd[dof])
                qfrc_applied[dof] = tau
                ptau.append(tau)
            step2(m, d)
            record(
                (
                    t,
                    *readings,
                    *signals,
                    *psignals,
                    *commands,
                    *delivered,
                    *motor_values,
                    *mvals,
                    *q,
                    *qd,
                    *qfrc_actuator.tolist(),
                    *ptau,
                )
            )
            k += 1
            if k % chunk == 0:
                sim._k, sim._readings = k, readings
                sim._flush()
    finally:  # also when a part raises: the time is that of the step it raised in
        sim._k, sim._readings = k, readings


def _writer(sim: Simulation, controller):
    """``write(outputs)``: put a controller's outputs where they go (stimulation signals or motors);
    None when they are the stimulation signals in order."""
    values, motor_values = sim._values, sim._motor_values
    inputs, motors = list(sim.pattern.inputs), sim.motor_names
    slots = [
        (values, inputs.index(o)) if o in inputs else (motor_values, motors.index(o))
        for o in controller.outputs
    ]
    if len(slots) == len(values) and all(
        target is values and i == j for j, (target, i) in enumerate(slots)
    ):
        return None  # the outputs are the signals, in order: the loop copies them in one slice

    def write(out) -> None:
        for (target, i), v in zip(slots, out):
            target[i] = v

    return write
