"""The Python step loop of :class:`~fesmj.engine.simulation.Simulation`: the reference
implementation of its :class:`~fesmj.engine.plan.StepPlan` (what one physics step runs, in which
order, is written there), and the loop for every trial with a part that has no kernel. The compiled
loop (:mod:`fesmj.engine.compiled`) runs the same plan with the same floating-point operations:
records are bit-identical between them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco

from fesmj.engine.checkpoint import flush
from fesmj.engine.plan import ControllerSlot
from fesmj.rig.passive import passive_has_kernel

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation


def run_steps(sim: Simulation, n: int, sense: bool = False) -> None:
    """Advance ``sim`` by ``n`` physics steps; with ``sense``, then take the next step's sensor
    sample (:attr:`~fesmj.engine.plan.LoopState.sensed`; a step that is no sample: nothing). A
    call that starts ``sensed`` skips the first step's sensor half, already run.

    One function of about 90 lines on purpose: it is the hot loop, and every attribute it needs is
    bound to a local before the loop (a local read costs a fraction of an attribute lookup, and a
    function call per stage would cost more than the stage's arithmetic)."""
    plan, state = sim.plan, sim.state
    m, d = sim.rig.model, sim.rig.data
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    dt, rng = plan.timestep, sim.rng
    stim = plan.stimulator
    stim_s = stim.s
    due, deliver, targets = stim.due, stim.deliver, plan.targets
    delivered = stim.delivered  # kept here, updated at pulses (a slice per step costs more)
    pattern = plan.pattern
    values, commands, motor_values = plan.values, plan.commands, plan.motor_values
    ctls = [
        (s.controller, s.every, None if s.in_order else _writer(s, values, motor_values))
        for s in plan.controllers
    ]
    controllers = [s.controller for s in plan.controllers]
    single = controllers[0] if len(controllers) == 1 else None
    sample_every = plan.sample_every
    # the common case: one controller every physics step, its outputs the pattern's inputs in order
    every_step = (
        single.compute
        if single is not None and plan.controllers[0].every == 1 and plan.controllers[0].in_order
        else None
    )
    motors = plan.motors
    direct = pattern.direct
    measures = plan.measurements
    updates = [mu.update for mu in plan.muscles]
    one_muscle = updates[0] if len(updates) == 1 else None
    native = any(p.native for mu in plan.muscles for p in mu.pools)
    passive: list[tuple[int, int, Any, Any, Any]] = [  # dof, qpos address, kernel or None, p, model
        (dof, qa, type(fn).kernel, fn.p, fn)
        if passive_has_kernel(fn)
        else (dof, qa, None, None, fn)
        for dof, qa, fn in plan.passive
    ]
    sensordata, qpos, qvel, act = d.sensordata, d.qpos, d.qvel, d.act
    length, velocity = d.actuator_length, d.actuator_velocity
    qfrc_applied, qfrc_actuator, ctrl = d.qfrc_applied, d.qfrc_actuator, d.ctrl
    record, chunk = sim.recorder.rows.append, plan.chunk
    readings, pending = state.readings, state.pending
    signals = single.signals if single is not None else [x for c in controllers for x in c.signals]
    psignals = pattern.signals
    k, stop, sensed = state.k, state.k + n, state.sensed
    sense = sense and (sample_every == 1 or stop % sample_every == 0)
    try:
        while k < stop or (sense and k == stop):
            t = k * dt
            sample = sample_every == 1 or k % sample_every == 0
            if sensed:  # this step's sensor half ran at the end of the last call
                sensed = state.sensed = False
            else:
                step1(m, d)
                if sample:
                    readings = sensordata.tolist()
                    if measures:
                        for i, fn, src in measures:
                            readings[i] = fn(readings[src], rng)
                    if pending:
                        state.k, state.readings = k, readings
                        sim.fire_events(t)
            if k == stop:  # a sensing call's last step: its sensor half only
                state.sensed = True
                break
            if sample:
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
                    signals = [x for c in controllers for x in c.signals]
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
            for dof, qa, moment, p, fn in passive:
                tau = moment(p, q[qa], qd[dof]) if moment is not None else fn(q[qa], qd[dof])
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
                state.k, state.readings = k, readings
                flush(sim)
    finally:  # also when a part raises: the time is that of the step it raised in
        state.k, state.readings = k, readings


def _writer(slot: ControllerSlot, values: list[float], motor_values: list[float]):
    """``write(outputs)``: put a controller's outputs where its slot says (the pattern's input
    signals or the motors' values)."""
    slots = [(values if kind == "signal" else motor_values, i) for kind, i in slot.outputs]

    def write(out) -> None:
        # out: what compute returned (Controller.compute checks its length, an override may not)
        for (target, i), v in zip(slots, out, strict=False):
            target[i] = v

    return write
