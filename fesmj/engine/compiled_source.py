"""The source of a trial's compiled block function, and the flat arrays it works on
(:mod:`fesmj.engine.compiled` compiles and runs it).

:class:`Layout` lays every part's ``p`` into one float64 array ``P`` and every mutable list (the
parts' ``s``, the controllers' signals and outputs, the loop's readings, signals, commands and motor
values) into one array ``S``; each part's kernel is called on its views of them. Offsets, sizes and
MuJoCo indices go into an int64 array ``O`` read at run time, so the generated source depends only
on the trial's *structure* (which kinds of parts, how many, how they connect), not on a
participant's numbers or its delay lengths: one compiled function serves every trial of that
structure. The generated step is :func:`fesmj.engine.python_loop.run_steps`, line for line (see that module for
the order and the reasons); :func:`blocker` names the first part that has no kernel.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import weakref
from pathlib import Path

import numpy as np

from fesmj.parts.controller import KernelController
from fesmj.parts.muscle.pool import _KERNEL_STAGES, Muscle, Pool
from fesmj.parts.sensors import Encoder, EncoderVelocity, GaussianNoise
from fesmj.parts.stimulator import Stimulator, stimulator_deliver, stimulator_due
from fesmj.parts.trajectories import Trajectory
from fesmj.rig.passive import PassiveJointMoment

VERSION = 1
MEASURES = (Encoder, EncoderVelocity, GaussianNoise)


@functools.cache
def source_digest() -> str:
    """A hash of every source file of the fesmj package itself (its layers, not the controllers or
    scenarios, whose kernels :func:`kernel_digest` covers), once per process: the generated block
    calls the engine's helpers, so any change to them compiles new blocks."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent
    for path in sorted(root.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _called_functions(fn) -> list:
    """The plain Python functions ``fn`` may call: every global name (or ``module.attr``) its code
    and its nested code objects load that resolves to a function (a numba dispatcher counts as its
    Python function)."""
    code_objects, names = [fn.__code__], []
    while code_objects:
        code = code_objects.pop()
        names += code.co_names
        code_objects += [c for c in code.co_consts if hasattr(c, "co_names")]
    found = []
    for name in dict.fromkeys(names):
        value = fn.__globals__.get(name)
        if inspect.ismodule(value):
            found += [
                getattr(value, attr)
                for attr in names
                if inspect.isfunction(getattr(value, attr, None))
            ]
            continue
        value = getattr(value, "py_func", value)
        if inspect.isfunction(value):
            found.append(value)
    return found


def kernel_digest(kernels) -> str:
    """A hash of the source of every kernel and of every function it calls, transitively (numba's
    disk cache checks only a compiled function's own file, so a changed helper in another module
    would otherwise load stale machine code). Functions whose source cannot be read (builtins,
    compiled extensions) are skipped; fesmj's own files are in :func:`source_digest`."""
    seen: dict = {}
    todo = list(kernels)
    while todo:
        fn = todo.pop()
        if fn in seen:
            continue
        try:
            seen[fn] = f"{fn.__module__}.{fn.__qualname__}\n{inspect.getsource(fn)}"
        except (OSError, TypeError):
            seen[fn] = f"{fn.__module__}.{fn.__qualname__}"
            continue
        todo += _called_functions(fn)
    text = "".join(sorted(seen.values()))
    return hashlib.sha256(text.encode()).hexdigest()


def _defined_at(part, attr: str) -> int:
    """The position in ``part``'s MRO of the class that defines ``attr`` (lower: more specific)."""
    mro = type(part).__mro__
    return next((i for i, c in enumerate(mro) if attr in vars(c)), len(mro))


def has_own_kernel(part, method: str = "apply") -> bool:
    """Whether ``part``'s class gives a ``kernel`` (and ``kernel_params``) at least as specific as
    its ``method``: a subclass that overrides ``method`` without a kernel of its own runs in Python.
    Any class may provide one (a user's pattern as well as fesmj's)."""
    if not callable(getattr(type(part), "kernel", None)) or not callable(
        getattr(part, "kernel_params", None)
    ):
        return False
    return _defined_at(part, "kernel") <= _defined_at(part, method)


def reference_of(c) -> Trajectory | None | bool:
    """A controller's reference trajectory, None if it has none, False if it is something else."""
    ra = c.reference_at
    owner = getattr(ra, "__self__", None)
    if isinstance(owner, Trajectory):
        return owner if type(owner).__call__ is Trajectory.__call__ and owner._grid else False
    return None if owner is c and ra(0.0) is None else False


def blocker(sim) -> str | None:
    """What keeps ``sim`` from the compiled loop (a part without a kernel), or None."""
    if type(sim.stimulator) is not Stimulator:
        return f"the stimulator ({type(sim.stimulator).__name__}) is not the built-in one"
    pattern = sim.pattern
    direct = pattern.direct and _defined_at(pattern, "direct") <= _defined_at(pattern, "apply")
    if not (direct or has_own_kernel(pattern)):
        return f"the pattern {type(sim.pattern).__name__} has no kernel"
    for name, c in sim.stack.entries:
        kind = type(c)
        if (
            not isinstance(c, KernelController)
            or kind.compute is not KernelController.compute
            or kind.law is not KernelController.law
        ):
            return f"controller '{name}' ({kind.__name__}) has no kernel"
        if reference_of(c) is False:
            return (
                f"controller '{name}' ({kind.__name__}) has a reference without a trajectory kernel"
            )
    for i, fn, _ in sim._measures:
        if type(fn) not in MEASURES:
            return f"the measurement model of sensor '{sim.rig.sensor_names[i]}' ({type(fn).__name__}) has no kernel"
    for mu in sim.muscles:
        if type(mu) is not Muscle:
            return f"muscle '{mu.name}' ({type(mu).__name__}) is not a built-in Muscle"
        for stage in ("force_length", "force_velocity"):
            if type(getattr(mu, stage)) not in _KERNEL_STAGES:
                return f"muscle '{mu.name}' {stage} ({type(getattr(mu, stage)).__name__}) has no kernel"
        for i, pool in enumerate(mu.pools):
            if type(pool) is not Pool:
                return f"muscle '{mu.name}' pool {i} ({type(pool).__name__}) is not a built-in Pool"
            for stage, part in pool.parts().items():
                if type(part) not in _KERNEL_STAGES:
                    return (
                        f"muscle '{mu.name}' pool {i} {stage} ({type(part).__name__}) has no kernel"
                    )
    for (_, _, fn), name in zip(sim._passive, sim._passive_names):
        if type(fn) is not PassiveJointMoment:
            return f"the passive moment of joint '{name}' ({type(fn).__name__}) has no kernel"
    return None


def _gather(parts, what: str) -> np.ndarray:
    """The parts' current ``p`` or ``s`` lists (``parts``: (getter, start, end)) as one float64 array."""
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
        self._ids: dict[int, tuple[int, int]] = {}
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
            f"# fesmj compiled block v{VERSION}; kernels {hashlib.sha256(kernels.encode()).hexdigest()[:16]}",
            "import numba",
            "from fesmj.engine.compiled import jit, mujoco_calls",
            "mj_step1, mj_step2, _ = mujoco_calls()",
        ]
        head += [
            f"from {f.__module__} import {f.__name__} as _f{i}\n{k} = jit(_f{i})"
            for i, (f, k) in enumerate(self.kernels.items())
        ]
        self.source = "\n".join(head) + "\n\n\n@numba.njit(cache=True)\n" + body + "\n"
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

    def store_state(self, S: np.ndarray, k: int) -> None:
        values = S.tolist()
        for getter, a, b in self.s_parts:
            getter()[:] = values[a:b]
        self.sim._k = k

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
        """The block function, section by section in the order of one step (fesmj/engine/python_loop.py)."""
        sim, L, ws = self.sim, self.lines, self._sim
        L.append(
            "def block(m, d, k, stop, ev, resume, P, S, I, REF, RB, NOISE, ROW, r, dt, O, EV, sensordata, ctrl, "
            "act, alen, avel, qpos, qvel, qfrc_applied, qfrc_actuator, DUE):"
        )
        # the recorded lists first, in record order: readings, controller signals, pattern signals, commands
        R = self.view("S", self.s(lambda: ws()._readings))
        sig = [self.view("S", self.s(lambda c=c: c.signals)) for c in sim.stack.controllers]
        psig = self.view("S", self.s(lambda: ws().pattern.signals))
        C = self.view("S", self.s(lambda: ws()._commands))
        stim = sim.stimulator
        stim_p, stim_s = (
            self.view("P", self.p(lambda: stim.p)),
            self.view("S", self.s(lambda: stim.s)),
        )
        M = self.view("S", self.s(lambda: ws()._motor_values))
        V = self.view("S", self.s(lambda: ws()._values))
        outs = [self.view("S", self.s(lambda c=c: c._out)) for c in sim.stack.controllers]
        body: list[str] = []
        measures = self._measures(R) + self._conditions(R, sig, psig)
        controls = self._controllers(R, V, M, sig, outs)
        pattern = self._pattern(R, V, C, psig)
        pulses = self._stimulator(stim_p, stim_s, C)
        muscles = self._muscles()
        passive = self._passive()
        ncols = [
            len(sim.rig.sensor_names),
            len(sim.stack.column_names()),
            len(sim.pattern.signal_names),
        ]
        n_rec = sum(ncols) + len(sim._commands)
        n = stim.n_channels
        q0 = self.n_columns - len(sim._passive) - 2 * sim.model.nv - sim.model.nq
        body += [
            "        if resume == 0:",
            "            mj_step1(m, d)",
            "            if smp:",
            f"                for i in range({self.o(len(sim.rig.sensor_names))}):",
            f"                    {R}[i] = sensordata[i]",
            *measures,
            "                if k == ev:",
            "                    I[0] = k",
            "                    I[2] = 1",
            "                    return r",
            "        resume = 0",
            "        if smp:",
            *controls,
            *pattern,
            f"        if k >= {stim_s}[0]:",
            *pulses,
            *muscles,
            *passive,
            "        ROW[r, 0] = t",
            f"        for i in range({self.o(n_rec)}):",
            "            ROW[r, 1 + i] = S[i]",
            f"        for i in range({self.o(n)}):",
            f"            ROW[r, {self.o(1 + n_rec)} + i] = {stim_s}[{self.o(1 + 2 * n)} + i]",
            f"        for i in range({self.o(len(sim._motor_values))}):",
            f"            ROW[r, {self.o(1 + n_rec + n)} + i] = {M}[i]",
            f"        for i in range({self.o(sim.model.nq)}):",
            f"            ROW[r, {self.o(q0)} + i] = qpos[i]",
            f"        for i in range({self.o(sim.model.nv)}):",
            f"            ROW[r, {self.o(q0 + sim.model.nq)} + i] = qvel[i]",
            "        mj_step2(m, d)",
            f"        for i in range({self.o(sim.model.nv)}):",
            f"            ROW[r, {self.o(q0 + sim.model.nq + sim.model.nv)} + i] = qfrc_actuator[i]",
            "        r += 1",
            "        k += 1",
        ]
        assert self.s(lambda: ws()._readings)[0] == 0
        L += [
            "    while k < stop:",
            "        t = k * dt",
            f"        smp = k % {self.o(sim.stack.sample_every)} == 0",
            *body,
            "    I[0] = k",
            "    I[2] = 0",
            "    return r",
        ]

    def _measures(self, R: str) -> list[str]:
        out, ind = [], " " * 16
        for i, fn, src in self.sim._measures:
            dst, srcv = f"{R}[{self.o(i)}]", f"{R}[{self.o(src)}]"
            if type(fn) is GaussianNoise:
                out += [
                    f"{ind}{dst} = {srcv} + {self.view('P', self.p(lambda fn=fn: [fn.std]))}[0] * NOISE[ni]",
                    f"{ind}ni += 1",
                ]
                self.n_noise += 1
            elif type(fn) is Encoder:
                out.append(
                    f"{ind}{dst} = {self.kernel(fn.kernel)}({self.view('P', self.p(lambda fn=fn: fn.p))}, {srcv})"
                )
            else:
                pv, sv = (
                    self.view("P", self.p(lambda fn=fn: fn.p)),
                    self.view("S", self.s(lambda fn=fn: fn.s)),
                )
                out.append(f"{ind}{dst} = {self.kernel(fn.kernel)}({pv}, {sv}, {srcv})")
        self.lines.append("    ni = 0")
        return out

    def _conditions(self, R, sig, psig) -> list[str]:
        """Each event whose condition is a ``Settled`` kernel on a recorded signal is checked here at
        every sample from its ``at`` to its ``until`` (``EV``: those steps, filled by Python while it
        is pending); the block returns when one holds, and Python fires the events."""
        from fesmj.parts.events import Settled

        sim, out, ind = self.sim, [], " " * 16
        self.conditions = []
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
                f"{ind}        I[0] = k",
                f"{ind}        I[2] = 1",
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
        inputs, motors = list(sim.pattern.inputs), sim.motor_names
        for j, (c, every) in enumerate(zip(sim.stack.controllers, sim.stack.every)):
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
                f"{ind}            I[0] = k",
                f"{ind}            I[2] = 2",
                f"{ind}            I[3] = {self.o(j)}",
                f"{ind}            return r",
            ]
            for i, name in enumerate(c.outputs):
                target = (
                    f"{V}[{self.o(inputs.index(name))}]"
                    if name in inputs
                    else f"{M}[{self.o(motors.index(name))}]"
                )
                out.append(f"{ind}    {target} = {o_}[{i}]")
        for i, a in enumerate(motors):
            out.append(f"{ind}ctrl[{self.o(sim.model.actuator(a).id)}] = {M}[{self.o(i)}]")
        return out

    def _pattern(self, R, V, C, psig) -> list[str]:
        pattern = self.sim.pattern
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
            f"{ind}    I[0] = k",
            f"{ind}    I[2] = 3",
            f"{ind}    I[3] = c",
            f"{ind}    return r",
            f"{ind}v = {self.kernel(stimulator_deliver)}({stim_p}, {stim_s}, c, {n}, cmd)",
        ]
        for c, targets in enumerate(sim._targets):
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
                    f"{ind}{self.kernel(type(stage).pulse_kernel)}({pv}, {sv}, {ps}[{self.o(slot + 1)}], u)"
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
        col = (
            1
            + len(sim.rig.sensor_names)
            + len(sim.stack.column_names())
            + len(sim.pattern.signal_names)
            + 2 * sim.stimulator.n_channels
            + len(sim.motor_names)
        )
        for mu in sim.muscles:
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
            if not single:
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
                    out.append(
                        f"{ind}x = {self.kernel(type(pool.activation).kernel)}({ap}, {as_}, "
                        f"{self.kernel(type(pool.delay).kernel)}({dp}, {ds}, u))"
                    )
                fp, fs = self._stage_views(pool.fatigue)
                out.append(f"{ind}phi = {self.kernel(type(pool.fatigue).kernel)}({fp}, {fs}, x)")
                if single:
                    out += fl + [
                        f"{ind}force = {fm}[0] * phi * fl * fv * x",
                        f"{ind}ctrl[{aid}] = force",
                    ]
                    out += [
                        f"{ind}ROW[r, {self.o(col + j)}] = {v}"
                        for j, v in enumerate(("u", "x", "phi", "fl", "fv", "force"))
                    ]
                    col += 6
                else:
                    out += [f"{ind}force = {fm}[0] * phi * fl * fv * x", f"{ind}total += force"]
                    out += [
                        f"{ind}ROW[r, {self.o(col + j)}] = {v}"
                        for j, v in enumerate(("u", "x", "phi", "force"))
                    ]
                    col += 4
            if not single:
                out.append(f"{ind}ctrl[{aid}] = total")
                out += [
                    f"{ind}ROW[r, {self.o(col + j)}] = {v}"
                    for j, v in enumerate(("fl", "fv", "total"))
                ]
                col += 3
        return out

    def _passive(self) -> list[str]:
        sim, out, ind = self.sim, [], " " * 8
        col = self.n_columns - len(sim._passive)
        for j, (dof, qa, fn) in enumerate(sim._passive):
            pv = self.view("P", self.p(lambda fn=fn: fn.p))
            out += [
                f"{ind}tau = {self.kernel(type(fn).kernel)}({pv}, qpos[{self.o(qa)}], qvel[{self.o(dof)}])",
                f"{ind}qfrc_applied[{self.o(dof)}] = tau",
                f"{ind}ROW[r, {self.o(col + j)}] = tau",
            ]
        return out
