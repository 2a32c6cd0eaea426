"""The source of a trial's compiled block function, and the flat arrays it works on
(:mod:`fesmj.engine.compiled` compiles and runs it).

:class:`Layout` lays every part's ``p`` into one float64 array ``P`` and every mutable list (the
parts' ``s``, the controllers' signals and outputs, the loop's readings, signals, commands and motor
values) into one array ``S``; each part's kernel is called on its views of them. Offsets, sizes and
MuJoCo indices go into an int64 array ``O`` read at run time, so the generated source depends only
on the trial's *structure* (which kinds of parts, how many, how they connect), not on a
participant's numbers or its delay lengths: one compiled function serves every trial of that
structure. The generated step is :func:`fesmj.engine.python_loop.run_steps`, line for line (see that
module for the order and the reasons); :mod:`fesmj.engine.compiled_parts` says which parts can run
compiled and what the cache key covers.

**Why generated source, not one hand-written block.** ``benchmarks/bench_dispatch.py`` times the
muscle and passive-moment section of the leg-tracking and tricycle-cadence trials (their own
kernels and parameters, 2,000,000 steps, median of 5 interleaved rounds, one process, 2026-12-24)
three ways: calls written out in generated source (this module), one hand-written block that
dispatches each part by an integer kind code, and numba first-class functions (a tuple of jitted
adapters of one signature). Per step: leg 89.4 / 95.7 / 192.1 ns, tricycle 595.8 / 683.5 /
1417.0 ns (1.07-1.15x and 2.15-2.38x the generated calls; the whole compiled step is about
4,700 and 12,800 ns, so kind codes would cost 0.1-0.7 % of it and first-class functions 2-6 %).
All three are kept by numba's disk cache (the second process loads each, first-class functions
included). Kind codes are cheap but call only the kernels the block's branches name, fesmj's own:
a user's kernel would need a new branch in fesmj's source. First-class functions call any kernel
but cost more than 5 % per step on the tricycle and are an experimental numba feature. Generated
source is the one that runs any part's kernel, fesmj's or a user's, at the speed of a direct call,
so it stays.
"""

from __future__ import annotations

import hashlib
import importlib
import weakref
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from fesmj.engine.block_template import BATCH, BLOCK, fill
from fesmj.engine.compiled_parts import kernel_digest, reference_of, source_digest
from fesmj.parts.muscle.force import pool_force
from fesmj.parts.muscle.stages import fitness_source
from fesmj.parts.sensors import GaussianNoise, measurement_kernel_arity
from fesmj.parts.stimulator import stimulator_deliver, stimulator_due

VERSION = 1


def _gather(parts, what: str) -> np.ndarray:
    """The parts' current ``p`` or ``s`` lists (``parts``: (getter, start, end)) as one float64
    array."""
    flat: list[float] = []
    for getter, a, b in parts:
        values = getter()
        if len(values) != b - a:
            raise ValueError(f"a part's {what} changed size during the trial")
        flat += values
    return np.array(flat, dtype=np.float64) if flat else np.zeros(1)


class Layout:
    """The flat arrays of a simulation and the source of its block function (module docstring)."""

    def __init__(self, sim):
        self._sim = weakref.ref(sim)  # no cycle: a simulation is freed when its last user drops it
        self.s_parts: list[tuple] = []  # (getter, start, stop)
        self.p_parts: list[tuple] = []
        self._ids: dict[Any, Any] = {}  # id(list) -> span; (kind, id(part)) -> view names
        self.n_s = self.n_p = 0
        self.O: list[int] = []
        self.kernels: dict = {}
        self.refs: list[tuple] = []
        self.n_noise = 0
        self.lines: list[str] = []
        self.n_columns = len(sim.column_names)
        self._build()
        self.offsets = np.array(self.O, dtype=np.int64)
        body = "\n".join(self.lines)
        kernels = source_digest() + kernel_digest(self.kernels)
        head = [
            f"# fesmj compiled block v{VERSION}; kernels "
            f"{hashlib.sha256(kernels.encode()).hexdigest()[:16]}",
            "import numba",
            "from fesmj.engine.numba_calls import jit, mujoco_calls",
            "mj_step1, mj_step2, _ = mujoco_calls()",
        ]
        head += [
            f"from {f.__module__} import {f.__name__} as _f{i}\n{k} = jit(_f{i})"
            for i, (f, k) in enumerate(self.kernels.items())
        ]
        self.source = "\n".join(head) + "\n\n\n@numba.njit(cache=True)\n" + body + "\n\n\n" + BATCH
        self.digest = hashlib.sha256(self.source.encode()).hexdigest()[:20]

    @property
    def sim(self):
        return self._sim()

    # ------------------------------------------------------------ arrays
    def o(self, value: int) -> str:
        self.O.append(int(value))
        return f"O[{len(self.O) - 1}]"

    def s(self, getter) -> tuple[int, int]:
        key = id(getter())
        if key not in self._ids:
            n = len(getter())
            self._ids[key] = (self.n_s, self.n_s + n)
            self.s_parts.append((getter, self.n_s, self.n_s + n))
            self.n_s += n
        return self._ids[key]

    def p(self, getter) -> tuple[int, int]:
        n = len(getter())
        self.p_parts.append((getter, self.n_p, self.n_p + n))
        self.n_p += n
        return self.n_p - n, self.n_p

    def view(self, array: str, span: tuple[int, int]) -> str:
        name = f"{array.lower()}{len(self.lines)}"
        self.lines.append(f"    {name} = {array}[{self.o(span[0])}:{self.o(span[1])}]")
        return name

    def kernel(self, fn) -> str:
        if fn not in self.kernels:
            mod = importlib.import_module(fn.__module__)
            if getattr(mod, fn.__name__, None) is not fn:
                raise ValueError(f"kernel {fn.__qualname__} is not importable from {fn.__module__}")
            self.kernels[fn] = f"K{len(self.kernels)}"
        return self.kernels[fn]

    def load_params(self) -> np.ndarray:
        return _gather(self.p_parts, "parameters")

    def load_state(self) -> np.ndarray:
        return _gather(self.s_parts, "state")

    def state_span(self, values: list) -> tuple[int, int]:
        """Where the list ``values`` (a part's ``s``) lies in ``S``."""
        return self._ids[id(values)]

    def store_state(self, S: np.ndarray, k: int) -> None:
        values = S.tolist()
        for getter, a, b in self.s_parts:
            getter()[:] = values[a:b]
        self.sim.state.k = k

    def views(self, d) -> tuple:
        return (
            self.offsets,
            d.sensordata,
            d.ctrl,
            d.act,
            d.actuator_length,
            d.actuator_velocity,
            d.qpos,
            d.qvel,
            d.qfrc_applied,
            d.qfrc_actuator,
            np.zeros(self.sim.stimulator.n_channels, dtype=np.int64),
        )

    # ------------------------------------------------------------ source
    def _build(self) -> None:
        """The block function: :data:`fesmj.engine.block_template.BLOCK` filled with this trial's
        sections, in the order of one step (the plan's; :mod:`fesmj.engine.python_loop`)."""
        sim, L = self.sim, self.lines
        ws = cast(Callable[[], Any], self._sim)  # the getters run while the simulation lives
        L.append(BLOCK.splitlines()[0])  # the def line; the views follow it (their names count it)
        # the recorded lists first, in record order: readings, controller signals, pattern signals,
        # commands
        R = self.view("S", self.s(lambda: ws().state.readings))
        controllers = [slot.controller for slot in sim.plan.controllers]
        sig = [self.view("S", self.s(lambda c=c: c.signals)) for c in controllers]
        psig = self.view("S", self.s(lambda: ws().pattern.signals))
        C = self.view("S", self.s(lambda: ws().plan.commands))
        stim = sim.stimulator
        stim_p, stim_s = (
            self.view("P", self.p(lambda: stim.p)),
            self.view("S", self.s(lambda: stim.s)),
        )
        M = self.view("S", self.s(lambda: ws().plan.motor_values))
        V = self.view("S", self.s(lambda: ws().plan.values))
        outs = [self.view("S", self.s(lambda c=c: c._out)) for c in controllers]
        sections = {
            "measurements": self._measures(R) + self._conditions(R, sig, psig),
            "controllers": self._controllers(R, V, M, sig, outs),
            "pattern": self._pattern(R, V, C, psig),
            "pulses": self._stimulator(stim_p, stim_s, C),
            "muscles": self._muscles(),
            "passive": self._passive(),
        }
        span, n, nq, nv = sim.plan.span, stim.n_channels, sim.model.nq, sim.model.nv
        # S begins with the readings, signals, pattern signals and commands, in record order
        sizes = [
            ("n_sensors", len(sim.rig.sensor_names)),
            ("n_recorded", span("commands")[1] - 1),
            ("n_channels", n),
            ("delivered_column", span("delivered")[0]),
            ("delivered_state", 1 + 2 * n),
            ("n_motors", len(sim.plan.motor_values)),
            ("motors_column", span("motors")[0]),
            ("nq", nq),
            ("positions_column", span("positions")[0]),
            ("nv", nv),
            ("velocities_column", span("velocities")[0]),
            ("nv_after", nv),
            ("torques_column", span("actuator_torques")[0]),
        ]
        values = {name: self.o(v) for name, v in sizes}  # O entries, in the template's order
        assert self.s(lambda: ws().state.readings)[0] == 0
        values["sample_every"] = self.o(sim.plan.sample_every)
        values.update(readings=R, stimulator_state=stim_s, motor_values=M)
        self.lines = fill(BLOCK, {"views": L[1:], **sections}, values)

    def _measures(self, R: str) -> list[str]:
        out, ind = [], " " * 16
        for i, fn, src in self.sim.plan.measurements:
            dst, srcv = f"{R}[{self.o(i)}]", f"{R}[{self.o(src)}]"
            if isinstance(fn, GaussianNoise):  # its noise is drawn before the block, in order
                out += [
                    f"{ind}{dst} = {srcv} + "
                    f"{self.view('P', self.p(lambda fn=fn: [fn.std]))}[0] * NOISE[ni]",
                    f"{ind}ni += 1",
                ]
                self.n_noise += 1
            elif measurement_kernel_arity(fn) == 2:  # stateless: kernel(p, value)
                out.append(
                    f"{ind}{dst} = {self.kernel(fn.kernel)}("
                    f"{self.view('P', self.p(lambda fn=fn: fn.p))}, {srcv})"
                )
            else:
                pv, sv = (
                    self.view("P", self.p(lambda fn=fn: fn.p)),
                    self.view("S", self.s(lambda fn=fn: fn.s)),
                )
                # kernel(p, s, value)
                out.append(f"{ind}{dst} = {self.kernel(fn.kernel)}({pv}, {sv}, {srcv})")
        self.lines.append("    ni = 0")
        return out

    def _conditions(self, R, sig, psig) -> list[str]:
        """Each event whose condition is a ``Settled`` kernel on a recorded signal is checked here
        at every sample from its ``at`` to its ``until`` (``EV``: those steps, filled by Python
        while it is pending); the block returns when one holds, and Python fires the events."""
        from fesmj.parts.events import Settled

        sim, out, ind = self.sim, [], " " * 16
        self.conditions: list[int] = []
        for i, ev in enumerate(sim.events):
            value = (
                self._signal(getattr(ev.when, "signal", ""), R, sig, psig)
                if type(ev.when) is Settled
                else None
            )
            if value is None:
                continue
            j = len(self.conditions)
            self.conditions.append(i)
            pv, sv = (
                self.view("P", self.p(lambda w=ev.when: w.p)),
                self.view("S", self.s(lambda w=ev.when: w.s)),
            )
            out += [
                f"{ind}if EV[{2 * j}] <= k <= EV[{2 * j + 1}]:",
                f"{ind}    if {self.kernel(Settled.kernel)}({pv}, {sv}, t, {value}):",
                f"{ind}        EXIT[0] = k",
                f"{ind}        EXIT[2] = 1",
                f"{ind}        return r",
            ]
        return out

    def _signal(self, name: str, R, sig, psig) -> str | None:
        """The source expression of ``Simulation.value(name)`` in the block, or None."""
        sim = self.sim
        kind, _, key = name.partition("/")
        if kind == "sensor" and key in sim.rig.sensor_names:
            return f"{R}[{self.o(sim.rig.sensor_index(key))}]"
        if kind == "pattern" and key in sim.pattern.signal_names:
            return f"{psig}[{self.o(sim.pattern.signal_names.index(key))}]"
        ctl, _, signal = key.partition("/")
        for j, (n, c) in enumerate(sim.stack.entries):
            if kind == "controller" and n == ctl and signal in c.signal_names:
                return f"{sig[j]}[{self.o(c.signal_names.index(signal))}]"
        return None

    def _controllers(self, R, V, M, sig, outs) -> list[str]:
        sim, out, ind = self.sim, [], " " * 12
        for j, slot in enumerate(sim.plan.controllers):
            c, every = slot.controller, slot.every
            pv, sv = (
                self.view("P", self.p(lambda c=c: c.p)),
                self.view("S", self.s(lambda c=c: c.s)),
            )
            traj, e = reference_of(c), self.o(every)
            out.append(f"{ind}if k % {e} == 0:")
            if traj is not None:
                i = len(self.refs)
                self.refs.append((c, every, traj))
                out += [
                    f"{ind}    jr = k // {e} - RB[{i}]",
                    f"{ind}    ref = (REF[{3 * i}, jr], REF[{3 * i + 1}, jr], "
                    f"REF[{3 * i + 2}, jr])",
                ]
            else:
                out.append(f"{ind}    ref = (0.0, 0.0, 0.0)")
            o_ = outs[j]
            out += [
                f"{ind}    {self.kernel(type(c).kernel)}({pv}, {sv}, t, ref, {R}, {o_}, {sig[j]})",
                f"{ind}    for i in range({self.o(len(c.outputs))}):",
                f"{ind}        if not ({o_}[i] - {o_}[i] == 0.0):",
                f"{ind}            EXIT[0] = k",
                f"{ind}            EXIT[2] = 2",
                f"{ind}            EXIT[3] = {self.o(j)}",
                f"{ind}            return r",
            ]
            for i, (kind, index) in enumerate(slot.outputs):
                target = V if kind == "signal" else M
                out.append(f"{ind}    {target}[{self.o(index)}] = {o_}[{i}]")
        for aid, i in sim.plan.motors:
            out.append(f"{ind}ctrl[{self.o(aid)}] = {M}[{self.o(i)}]")
        return out

    def _pattern(self, R, V, C, psig) -> list[str]:
        pattern = self.sim.plan.pattern
        if pattern.direct:
            return []
        pv = self.view("P", self.p(lambda: pattern.kernel_params()))
        return [f"            {self.kernel(type(pattern).kernel)}({pv}, t, {R}, {V}, {C}, {psig})"]

    def _stimulator(self, stim_p, stim_s, C) -> list[str]:
        sim, ind = self.sim, " " * 16
        n = self.o(sim.stimulator.n_channels)
        out = [
            f"            cnt = {self.kernel(stimulator_due)}({stim_p}, {stim_s}, k, {n}, DUE)",
            "            for ii in range(cnt):",
            f"{ind}c = DUE[ii]",
            f"{ind}cmd = {C}[c]",
            f"{ind}if not (cmd - cmd == 0.0):",
            f"{ind}    EXIT[0] = k",
            f"{ind}    EXIT[2] = 3",
            f"{ind}    EXIT[3] = c",
            f"{ind}    return r",
            f"{ind}v = {self.kernel(stimulator_deliver)}({stim_p}, {stim_s}, c, {n}, cmd)",
        ]
        for c, targets in enumerate(sim.plan.targets):
            out.append(f"{ind}{'if' if c == 0 else 'elif'} c == {self.o(c)}:")
            for mu, i, slot in targets:
                out += self._pulse(mu, i, slot, ind + "    ")
            if not targets:
                out.append(f"{ind}    pass")
        return out

    def _pulse(self, mu, i, slot, ind) -> list[str]:
        pool = mu.pools[i]
        ps, rp = self._pool_views(mu, i)
        n = len(pool.s) - 1
        out = [
            f"{ind}{ps}[{self.o(slot + 1)}] = {self.kernel(type(pool.recruitment).kernel)}({rp}, v)"
        ]
        if n > 1:
            out += [
                f"{ind}u = {ps}[1]",
                f"{ind}for jj in range(2, {self.o(n + 1)}):",
                f"{ind}    if {ps}[jj] > u:",
                f"{ind}        u = {ps}[jj]",
            ]
        else:
            out.append(f"{ind}u = {ps}[1]")
        out.append(f"{ind}{ps}[0] = u")
        for stage in (pool.activation, pool.fatigue):
            if getattr(stage, "pulse_driven", False):
                pv, sv = self._stage_views(stage)
                out.append(
                    f"{ind}{self.kernel(type(stage).pulse_kernel)}("
                    f"{pv}, {sv}, {ps}[{self.o(slot + 1)}], u)"
                )
        if pool.native:
            out.append(
                f"{ind}ctrl[{self.o(self.sim.model.actuator(mu.native_actuator(i)).id)}] = u"
            )
        return out

    def _pool_views(self, mu, i) -> tuple[str, str]:
        key = ("pool", id(mu.pools[i]))
        if key not in self._ids:
            pool = mu.pools[i]
            self._ids[key] = (
                self.view("S", self.s(lambda pool=pool: pool.s)),
                self.view("P", self.p(lambda pool=pool: pool.recruitment.p)),
            )
        return self._ids[key]

    def _stage_views(self, stage) -> tuple[str, str]:
        key = ("stage", id(stage))
        if key not in self._ids:
            self._ids[key] = (
                self.view("P", self.p(lambda st=stage: st.p)),
                self.view("S", self.s(lambda st=stage: st.s)),
            )
        return self._ids[key]

    def _muscles(self) -> list[str]:
        sim, out, ind = self.sim, [], " " * 8
        col = sim.plan.span("muscles")[0]
        for mu in sim.plan.muscles:
            aid = self.o(sim.model.actuator(mu.name).id)
            adr = {
                i: int(sim.model.actuator_actadr[sim.model.actuator(mu.native_actuator(i)).id])
                for i, p in enumerate(mu.pools)
                if p.native
            }
            lp, vp = self._stage_views(mu.force_length)[0], self._stage_views(mu.force_velocity)[0]
            fl = [
                f"{ind}fl = {self.kernel(type(mu.force_length).kernel)}({lp}, alen[{aid}])",
                f"{ind}fv = {self.kernel(type(mu.force_velocity).kernel)}({vp}, avel[{aid}])",
            ]
            single = len(mu.pools) == 1 and not mu.pools[0].name
            force = self.kernel(pool_force)
            out += fl + [f"{ind}total = 0.0"]
            for i, pool in enumerate(mu.pools):
                ps, _ = self._pool_views(mu, i)
                fm = self.view("P", self.p(lambda pool=pool: pool.p))
                out.append(f"{ind}u = {ps}[0]")
                if i in adr:
                    out.append(f"{ind}x = act[{self.o(adr[i])}]")
                else:
                    (dp, ds), (ap, as_) = (
                        self._stage_views(pool.delay),
                        self._stage_views(pool.activation),
                    )
                    fitness = ""  # as fesmj.parts.muscle.pool._updater: the step's phi
                    if getattr(pool.activation, "fatigue_coupled", False):
                        fitness = (
                            ", 1.0"
                            if fitness_source(pool) == "one"
                            else f", {self._stage_views(pool.fatigue)[1]}[0]"
                        )
                    out.append(
                        f"{ind}x = {self.kernel(type(pool.activation).kernel)}({ap}, {as_}, "
                        f"{self.kernel(type(pool.delay).kernel)}({dp}, {ds}, u){fitness})"
                    )
                fp, fs = self._stage_views(pool.fatigue)
                out.append(f"{ind}phi = {self.kernel(type(pool.fatigue).kernel)}({fp}, {fs}, x)")
                out += [f"{ind}force = {force}({fm}[0], phi, fl, fv, x)", f"{ind}total += force"]
                if not single:
                    out += [
                        f"{ind}ROW[r, {self.o(col + j)}] = {v}"
                        for j, v in enumerate(("u", "x", "phi", "force"))
                    ]
                    col += 4
            # as fesmj.parts.muscle.pool._updater: a single unnamed pool
            # records u, x, phi, fl, fv, F
            names = ("u", "x", "phi", "fl", "fv", "force") if single else ("fl", "fv", "total")
            out.append(f"{ind}ctrl[{aid}] = {'force' if single else 'total'}")
            out += [f"{ind}ROW[r, {self.o(col + j)}] = {v}" for j, v in enumerate(names)]
            col += len(names)
        return out

    def _passive(self) -> list[str]:
        sim, out, ind = self.sim, [], " " * 8
        col = sim.plan.span("passive_torques")[0]
        for j, (dof, qa, fn) in enumerate(sim.plan.passive):
            pv = self.view("P", self.p(lambda fn=fn: fn.p))
            out += [
                f"{ind}tau = {self.kernel(type(fn).kernel)}("
                f"{pv}, qpos[{self.o(qa)}], qvel[{self.o(dof)}])",
                f"{ind}qfrc_applied[{self.o(dof)}] = tau",
                f"{ind}ROW[r, {self.o(col + j)}] = tau",
            ]
        return out
