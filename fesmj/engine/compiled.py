"""The compiled step loop: a whole trial's steps in machine code, at the physics limit.

For a :class:`~fesmj.engine.simulation.Simulation` whose every part is built in (each has a kernel,
:mod:`fesmj.kernel`), :class:`CompiledLoop` generates the Python source of one *block function* for
the trial's structure (:mod:`fesmj.engine.compiled_source`: a few lines per part, each calling its
kernel on float64 views of its ``p`` and ``s``), writes it to ``FESMJ_COMPILED_CACHE`` (default
``~/.cache/fesmj/compiled``; named by a hash of the source and of fesmj's code) and compiles it with
``numba.njit(cache=True)``: a later run of the structure, in any process, loads the machine code
(``benchmarks/bench_loop.py --compile-cost``: about 4 s to compile the leg's, 0.4 s to load it). It
calls MuJoCo's ``mj_step1`` / ``mj_step2`` directly (an LLVM declaration of the C symbol, resolved
against ``libmujoco`` at load time, so the machine code caches too) and runs the step of
:func:`fesmj.engine.python_loop.run_steps` with the same floating-point operations: bit-identical
records.

The block returns to Python only at the recorder's chunk boundaries (divergence checks, sinks,
progress), at the end of a ``step``/``run`` call and at protocol events: it stops after the sensors
of the step an event may fire in, Python fires the events (:meth:`Simulation.fire_events`), and the
block resumes mid-step. A ``Settled`` condition on a recorded signal runs its kernel in the block
where the Python loop evaluates it (any other condition: blocks of one step while pending). The
parts' ``p``/``s`` lists stay the source of truth between calls (snapshots, the Python loop): each
call copies them into two float64 arrays and writes the state back (an owner that changes no part
between its calls keeps the arrays instead: :meth:`CompiledLoop.keep`; a vector environment's
batch holds them across calls: :mod:`fesmj.engine.batch`); a part swapped between calls gets a new
layout. A call with ``sense`` ends at the next step's sensor sample, and the next call resumes
that step, as at an event. References come from each trajectory's numpy ``evaluate`` on the
controller's grid (what :meth:`Trajectory.__call__` serves; the scalar kernels differ by an ulp),
and Gaussian measurement noise is drawn before each block from the trial's generator in the Python
loop's order (``rng.standard_normal(n)`` equals ``n`` scalar draws).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from fesmj.engine.checkpoint import flush
from fesmj.engine.numba_calls import load_block
from fesmj.errors import ControllerOutputError, ParameterError

LOOPS = ("auto", "python", "compiled")
REF_CACHE = 4096  #: reference samples cached per controller
#: fewest reference samples evaluated at once (a run of short calls evaluates one stretch per
#: this many control steps)
REF_MIN = 1024
#: steps: shorter auto calls run the Python loop (compiled set-up per call:
#: bench_loop.py --short-calls)
SHORT_RUN = 4


def check_loop(loop: str | None) -> str:
    """``loop`` checked; None: ``$FESMJ_LOOP`` (how ``fesmj run --loop`` reaches every trial, also
    in worker processes) or ``"auto"``."""
    import os

    name = "loop"
    if loop is None:
        loop, name = os.environ.get("FESMJ_LOOP") or "auto", "FESMJ_LOOP"
    if loop not in LOOPS:
        raise ParameterError(name, loop, " or ".join(repr(x) for x in LOOPS))
    return loop


def choose(sim, loop: str) -> CompiledLoop | None:
    """The compiled loop for ``sim`` or None (the Python loop): ``"auto"`` compiles when every part
    is built in and numba is installed, else warns once naming the part that blocks it."""
    if check_loop(loop) == "python":
        return None
    from fesmj.engine.compiled_parts import blocker, notice_python_loop

    why = blocker(sim) or (None if importlib.util.find_spec("numba") else "numba is not installed")
    if why is None:
        try:
            return CompiledLoop(sim)
        except ValueError as exc:  # e.g. a kernel that is not a module-level function
            why = str(exc)
    if loop == "compiled":
        raise ParameterError("loop", loop, f"'auto' or 'python' for this trial ({why})")
    notice_python_loop(sim, why)  # once per run, not per trial
    return None


def set_loop(sim, loop: str | None) -> None:
    """Switch ``sim`` to another step loop (between steps; the state stays in the parts' lists,
    brought up to date first if a vector environment's batch held it)."""
    sim.loop = check_loop(loop)
    sim._sync()
    sim._compiled = choose(sim, sim.loop)


def part_ids(sim) -> tuple[int, ...]:
    """The identities of a simulation's parts (a swapped part changes them): the objects of
    :meth:`Simulation.parts` (the stimulator, the pattern, the controllers, each muscle's parts and
    each event's condition; the measurements and passive moments are the plan's, fixed), walked
    without building their names (checked before every call: ``tests/test_compiled.py``)."""
    ids = [id(sim.stimulator), id(sim.pattern)]
    ids += [id(c) for _, c in sim.stack.entries]
    for mu in sim.muscles:  # Muscle.parts without its names: a quarter of the time
        ids += (id(mu.force_length), id(mu.force_velocity))
        for pool in mu.pools:
            ids.append(id(pool))
            ids += map(id, pool.parts().values())
    ids += [id(ev.when) for ev in sim.events]
    return tuple(ids)


def advance(sim, n: int, progress=None, sense: bool = False) -> None:
    """Advance ``sim`` by ``n`` physics steps with its loop (an ``auto`` call of fewer than
    :data:`SHORT_RUN` steps with the Python loop, unless the compiled loop keeps its arrays:
    :meth:`CompiledLoop.keep`); ``progress(fraction)`` after each chunk; with
    ``sense``, then take the next step's sensor sample (:class:`~fesmj.engine.plan.LoopState`)."""
    compiled = sim._compiled
    if n < SHORT_RUN and sim.loop == "auto" and not (compiled and compiled.keep_arrays):
        compiled = None  # a short call: the Python loop costs less than the compiled set-up
    if compiled is not None and compiled.parts != part_ids(sim):  # a part was swapped since:
        compiled = sim._compiled = choose(sim, sim.loop)  # lay out (or fall back) anew
    if compiled is not None:
        try:
            compiled.compile()
        except Exception as exc:  # a kernel numba cannot compile: the Python loop runs
            if sim.loop == "compiled":
                raise
            from fesmj.engine.compiled_parts import notice_python_loop

            notice_python_loop(
                sim,
                "the compiled loop failed to build "
                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})",
            )
            compiled = sim._compiled = None
    if compiled is not None:
        k0 = sim.state.k
        compiled.run(n, None if progress is None else lambda k: progress((k - k0) / n), sense)
        return
    from fesmj.engine.python_loop import run_steps

    if sim._compiled is not None:
        sim._compiled.forget()  # the Python loop changes the lists
    if n == 0 and sense:
        run_steps(sim, 0, sense)  # the sensor sample alone
    done = 0
    while done < n:
        chunk = sim.plan.chunk
        step = min(chunk - (sim.state.k % chunk), n - done)
        run_steps(sim, step, sense and done + step == n)
        done += step
        if progress is not None:
            progress(done / n)


# ---------------------------------------------------------------- the loop
class CompiledLoop:
    """Runs a :class:`Simulation` with its compiled block function (module docstring). Built when
    the simulation is; compiles (or loads from the cache) on its first step."""

    def __init__(self, sim):
        import weakref

        from fesmj.engine.compiled_source import Layout

        self._sim = weakref.ref(sim)
        self.parts = part_ids(sim)
        self.layout = Layout(sim)
        self.block: Any = None  # the compiled block function, once compile() has run
        n_refs = max(len(self.layout.refs), 1)
        self._ref_base = np.full(n_refs, -(1 << 40), dtype=np.int64)
        self._ref_span = [(-(1 << 40), 0)] * n_refs  # per reference: (first index, samples) cached
        self._refs = np.zeros((3 * n_refs, REF_CACHE))
        self._buffer, self._fill = None, 0
        # what every call passes the block, made once: its exit ([0] the step it stopped at, [2]
        # why: 0 stop reached, 1 an event may fire, 2 a non-finite controller output, 3 a
        # non-finite command; [3] which one), the empty noise and condition arrays, the
        # stimulator's scratch list of due channels and the MuJoCo arrays (of ``_views_of``)
        self._exit = np.zeros(4, dtype=np.int64)
        # ``keep_arrays``: the arrays of the last call are kept for the next (:meth:`keep`)
        self.keep_arrays, self._kept = False, None
        # ``dirty``: batch calls (fesmj.engine.batch) left the lists behind the kept arrays;
        # ``release``: the batch's hand-back of this simulation (its step index and rows)
        self.dirty = False
        self.release: Callable[[], None] | None = None
        self._no_noise, self._no_conditions = np.zeros(1), np.zeros(2, dtype=np.int64)
        self._views: tuple = ()
        self._views_of: Any = None

    @property
    def sim(self):
        return self._sim()

    # ------------------------------------------------------------ arrays kept between calls
    def keep(self) -> None:
        """Keep the parts' arrays from one call to the next instead of gathering them from the
        ``p``/``s`` lists each time (about 4.5 us of a leg call's 10-15 us of set-up, thread CPU
        time):
        for an owner that changes no part between calls except through :meth:`refresh` and says
        when someone else may have (:meth:`forget`), as :class:`fesmj.envs.FesEnv` does. The lists
        stay up to date after every call (the state is written back as always); what the kept
        arrays would miss is an edit of a list between calls, which :meth:`forget` covers. The
        simulation forgets them itself at a reset, a restore, a Python-loop step and events fired
        outside a block."""
        self.keep_arrays = True

    def forget(self) -> None:
        """The parts' lists may have changed: the next call gathers them again."""
        self.sync()
        self._kept = None

    def sync(self) -> None:
        """After :class:`fesmj.engine.batch.Batch` calls (which leave the kept arrays the truth):
        the simulation handed back by the batch, its state written back to the parts' lists and
        its rows handed to the recorder."""
        if self.release is not None:
            self.release()
        if self.dirty:
            self.dirty = False
            assert self._kept is not None
            self.layout.store_state(self._kept[1], self.sim.state.k)
            self._hand_rows()

    def refresh(self, values: list) -> None:
        """``values`` (a part's ``s`` list, changed since the last call) copied into the kept
        state array."""
        if self._kept is not None:
            a, b = self.layout.state_span(values)
            self._kept[1][a:b] = values

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if self._kept is not None:
            return self._kept
        return self.layout.load_params(), self.layout.load_state()

    def compile(self) -> None:
        if self.block is None:
            self.block = load_block(self.layout.source, self.layout.digest)

    # ------------------------------------------------------------ Python side of a block
    def _references(self, k0: int, k1: int, end: int) -> int:
        """Make the reference cache cover the control steps in ``[k0, k1)``; return how many steps
        from k0 it covers (at least one control period). A new stretch is evaluated up to the
        call's ``end`` (at least :data:`REF_MIN`, at most :data:`REF_CACHE` samples): a run's
        last stretch evaluates no samples it will not use."""
        room = k1 - k0
        for j, (_ctl, every, traj) in enumerate(self.layout.refs):
            first, last = -(-k0 // every), (k1 - 1) // every
            if last < first:
                continue
            base, count = self._ref_span[j]
            if first < base or last >= base + count:
                if first < base or first >= base + count:
                    base = first
                    count = min(REF_CACHE, max(REF_MIN, (end - 1) // every - base + 1))
                    q, qd, qdd = traj.evaluate((base + np.arange(count)) * traj._grid)
                    rows = self._refs[3 * j : 3 * j + 3, :count]
                    rows[0], rows[1], rows[2] = q, qd, qdd
                    self._ref_base[j], self._ref_span[j] = base, (base, count)
                room = min(room, (base + count) * every - k0)
        return room

    def _noise(self, k: int, stop: int, resume: bool) -> np.ndarray:
        n = self.layout.n_noise
        if not n:
            return self._no_noise
        se = self.sim.plan.sample_every
        first = k + 1 if resume else k
        count = (stop - 1) // se - (-(-first // se)) + 1 if stop > first else 0
        return self.sim.rng.standard_normal(max(count, 0) * n)

    def _rows(self, k: int) -> np.ndarray:
        """The chunk buffer the block writes rows into: a new one when it is full or when a chunk
        starts at step ``k`` (rows stay aligned with the chunks: one block call per chunk)."""
        buffer, chunk = self._buffer, self.sim.plan.chunk
        if buffer is None or self._fill >= len(buffer) or (k % chunk == 0 and self._fill):
            buffer = self._buffer = np.empty((chunk, self.layout.n_columns))
            self._fill = self._fill_start = 0
        return buffer

    def _hand_rows(self) -> None:
        if self._buffer is not None and self._fill:
            self.sim.recorder.add_rows(self._buffer[self._fill_start : self._fill])
        self._fill_start = self._fill

    def _mujoco_views(self, sim) -> tuple:
        """The block's MuJoCo arrays of ``sim.data`` (made again only for another ``MjData``)."""
        if self._views_of is not sim.data:
            self._views, self._views_of = self.layout.views(sim.data), sim.data
        return self._views

    def run(self, n: int, progress=None, sense: bool = False) -> None:
        """Advance the simulation ``n`` physics steps (flushing at chunk boundaries, firing
        events); with ``sense``, then take the next step's sensor sample (a step that is no sample:
        nothing). The block stops there as at an event (after the sensors, the measurement models
        and the in-block conditions), Python fires the events due, and the next call resumes the
        step (``resume``): the Python loop's order, so records stay bit-identical."""
        sim = self.sim
        state = sim.state
        if n == 0 and (state.sensed or not sense):
            return
        self.compile()
        self.sync()
        lay, EXIT = self.layout, self._exit
        sim.recorder.convert_rows()  # rows the Python loop left in this chunk come first
        self._fill_start = self._fill  # the chunk buffer carries on (a short call takes none)
        P, S = self._arrays()
        self._kept = None  # until this call has written its state back
        m, d = sim.model._address, sim.data._address
        views = self._mujoco_views(sim)
        chunk, k, end, resume = sim.plan.chunk, state.k, state.k + n, int(state.sensed)
        if not self.block.signatures:  # this process's first call loads (or compiles) the code
            self._load(P, S, views, k)
        sense = sense and end % sim.plan.sample_every == 0
        state.sensed, fired, stored = False, False, False
        try:
            while k < end or sense:
                stop = min(end, (k // chunk + 1) * chunk)
                ev = self._next_event(k, stop, resume)
                if ev >= 0:
                    stop = ev + 1
                stop = k + min(stop - k, self._references(k, stop, end))
                rows = self._rows(k)
                stop = min(stop, k + len(rows) - self._fill)
                if sense and stop == end and ev < 0:  # the last call: it senses step `end` too
                    ev, stop = end, end + 1
                drawn = sim.rng.bit_generator.state if lay.n_noise and lay.conditions else None
                noise = self._noise(k, stop, bool(resume))
                start, started = k, resume
                self._fill = self.block(
                    m,
                    d,
                    k,
                    stop,
                    ev,
                    resume,
                    P,
                    S,
                    EXIT,
                    self._refs,
                    self._ref_base,
                    noise,
                    rows,
                    self._fill,
                    sim.timestep,
                    views[0],
                    self._conditions(),
                    *views[1:],
                )
                k, status = int(EXIT[0]), int(EXIT[2])
                if (
                    status == 1 and k != ev and drawn is not None
                ):  # a condition held early: give back the
                    sim.rng.bit_generator.state = drawn  # draws of the steps not run
                    self._noise(start, k + 1, bool(started))
                if status:
                    lay.store_state(S, k)
                    self._hand_rows()
                    if status == 1 and sense and k == end:  # stored: the events may change
                        stored, fired = True, self._sensed(k, progress, handed=start < k)
                        break
                    if status == 1:
                        sim.fire_events(k * sim.timestep)
                        P, S, resume = lay.load_params(), lay.load_state(), 1
                        continue
                    self._raise(status, int(EXIT[3]), k, S)
                resume = 0
                if k % chunk == 0 or self._fill >= len(rows):
                    self._hand_rows()
                    if k % chunk == 0:
                        if sim.sinks or progress is not None:  # they see the trial as it
                            lay.store_state(S, k)  # is now (nobody else looks until the end)
                        flush(sim)
                        if progress is not None:
                            progress(k)
            if progress is not None and end % chunk:
                progress(end)
        finally:
            if not stored:  # the lists (after a sensing call's events: as they left them)
                lay.store_state(S, k)
            self._hand_rows()
        if self.keep_arrays and not fired:  # events fired after the last store change the lists
            self._kept = (P, S)

    def _load(self, P, S, views, k: int) -> None:
        """Have numba load (or compile) the block's machine code with a call of no steps (``stop``
        = ``k``: it returns at once, the arguments of the real calls' types) while signals wait
        (:func:`fesmj.interrupts.deferred`): a SIGINT whose exception lands inside numba's lazy
        loading left the interpreter to abort at exit ("PyThreadState_Get ... finalizing", seen
        once in ``tests/test_signals.py``), as one inside its imports did (:func:`load_block`)."""
        from fesmj import interrupts

        sim = self.sim
        with interrupts.deferred():
            self.block(
                sim.model._address,
                sim.data._address,
                k,
                k,
                -1,
                0,
                P,
                S,
                self._exit,
                self._refs,
                self._ref_base,
                self._no_noise,
                self._rows(k),
                self._fill,
                sim.timestep,
                views[0],
                self._conditions(),
                *views[1:],
            )

    def _sensed(self, k: int, progress, handed: bool) -> bool:
        """The end of a sensing call at step ``k``, in the Python loop's order: the chunk ending
        here handed over (when this block call wrote its last rows: ``handed``), then the events
        due at ``k`` fired, the step marked sensed."""
        sim = self.sim
        if handed and k % sim.plan.chunk == 0:
            flush(sim)
            if progress is not None:
                progress(k)
        fired = bool(sim.state.pending)
        if fired:
            sim.fire_events(k * sim.timestep)
        sim.state.sensed = True
        return fired

    def _conditions(self) -> np.ndarray:
        """``EV``: per in-block condition (``Layout.conditions``) the first and last sample step at
        which the Python loop would evaluate it (its ``at`` reached, its ``until`` not passed);
        an event no longer pending gets an empty range."""
        sim, lay = self.sim, self.layout
        if not lay.conditions:
            return self._no_conditions
        out = np.empty(2 * len(lay.conditions), dtype=np.int64)
        for j, i in enumerate(lay.conditions):
            if i not in sim.state.pending:
                out[2 * j : 2 * j + 2] = (1 << 62, -1)
                continue
            ev = sim.events[i]
            first = self._first_sample(0, ev.due, ev.at)
            after = (
                self._first_sample(0, ev.expired, ev.until) if math.isfinite(ev.until) else 1 << 62
            )
            out[2 * j : 2 * j + 2] = (first, after - 1)
        return out

    def _first_sample(self, k: int, holds, near: float, stop: int = 1 << 62) -> int:
        """The first sensor-sample step >= k whose time t makes ``holds(t)`` true (searched from
        a little before ``near`` s), or ``stop``."""
        se, dt = self.sim.plan.sample_every, self.sim.timestep
        lo = max(k, -(-max(int(near / dt) - 2 * se, 0) // se) * se) if math.isfinite(near) else k
        lo = -(-lo // se) * se
        while lo < stop and not holds(lo * dt):
            lo += se
        return lo

    def _next_event(self, k: int, stop: int, resume: int) -> int:
        """The first sensor-sample step in ``[k, stop)`` where a pending event may fire (its ``at``
        has come or its ``until`` has passed), or -1; ``resume``: step k's events already fired."""
        sim = self.sim
        if not sim.state.pending:
            return -1
        se = sim.plan.sample_every
        k = k + 1 if resume else k
        k = -(-k // se) * se
        best = -1
        for i in sim.state.pending:
            ev = sim.events[i]
            if (
                i in self.layout.conditions
            ):  # checked in the block; Python only drops it after until
                lo = self._first_sample(k, ev.expired, ev.until, stop)
            else:
                lo = self._first_sample(
                    k, lambda t, ev=ev: ev.due(t) or ev.expired(t), min(ev.at, ev.until), stop
                )
            if lo < stop and (best < 0 or lo < best):
                best = lo
        return best

    def _raise(self, status: int, which: int, k: int, S: np.ndarray) -> None:
        sim, t = self.sim, k * self.sim.timestep
        if status == 2:
            ctl = sim.stack.controllers[which]
            raise ctl._output_error(t, list(ctl._out))
        command = sim.plan.commands[which]
        raise ControllerOutputError(
            f"the command for stimulator channel '{sim.stimulator.channels[which]}' is {command}"
        )
