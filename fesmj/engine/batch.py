"""N simulations of one compiled structure advanced together: one compiled call steps all of them
(the vector environments' agent step, :class:`fesmj.envs.FesVectorEnv`).

Each simulation's compiled loop keeps its arrays (:meth:`CompiledLoop.keep
<fesmj.engine.compiled.CompiledLoop.keep>`), and the block's module has a ``batch`` function
(:data:`fesmj.engine.block_template.BATCH`) that, per simulation, writes a command into its state,
runs its block from step ``k`` to ``k + n``, takes step ``k + n``'s sensor sample there (what
``Simulation.step(n, sense=True)`` does: the block stops as at an event and the next call resumes
the step) and copies the readings out.

A simulation the batch holds (:meth:`Batch.claim`) keeps its step index, row count and whether its
step is sensed in the batch's arrays (``K``, ``FILL``, ``RESUME``), and its parts' state in the
kept arrays: between calls Python does nothing per simulation. It is handed back (:meth:`release`)
when anything else looks at it: its compiled loop's ``sync``, which the simulation's ``record``,
``snapshot``, ``value``, ``parts``, ``close_sinks`` and every other step call, writes the state back
to the parts' lists and hands the rows to the recorder; and at each chunk's end, where the
divergence checks run as in the loops. A simulation the batch cannot hold or step (an event
pending, a sink attached, a failure, a chunk's end or the end of its references inside the step,
a stop that is no sensor sample) is left to its owner, which steps it with
``Simulation.step(n, sense=True)``: the same record either way (``tests/test_batch.py``, bit for
bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fesmj.engine.checkpoint import flush
from fesmj.engine.numba_calls import load_batch
from fesmj.errors import FesmjError, SimulationFailedError

if TYPE_CHECKING:
    from fesmj.engine.compiled import CompiledLoop
    from fesmj.engine.simulation import Simulation


def batch_blocker(sims: Sequence[Simulation]) -> str | None:
    """Why these simulations cannot be stepped by one :class:`Batch`, or None."""
    loops = [sim._compiled for sim in sims]
    if any(loop is None for loop in loops):
        return "a simulation runs the Python step loop"
    if len({loop.layout.digest for loop in loops if loop is not None}) != 1:
        return "the simulations differ in structure (their compiled blocks differ)"
    if len({(sim.plan.chunk, sim.plan.sample_every, sim.timestep) for sim in sims}) != 1:
        return "the simulations differ in their record chunk, sensor sampling or time step"
    first = loops[0]
    assert first is not None
    if first.layout.n_noise or first.layout.conditions:
        return "Gaussian measurement noise or in-block event conditions"
    return None


class Batch:
    """Steps ``sims`` (one structure: :func:`batch_blocker` None) together; ``commands[i]``: the
    ``s`` list of simulation i's part that each call's command goes to (an agent's stand-in)."""

    def __init__(self, sims: Sequence[Simulation], commands: Sequence[list]):
        why = batch_blocker(sims)
        if why is not None:
            raise ValueError(f"no batch: {why}")
        self.sims = list(sims)
        self.loops: list[CompiledLoop] = [sim._compiled for sim in sims]  # type: ignore[misc]
        n = len(self.sims)
        self.EXITS = np.zeros((n, 4), dtype=np.int64)  # each loop's exit is its row
        for i, loop in enumerate(self.loops):
            loop.keep()
            loop.compile()
            loop._exit = self.EXITS[i]
            loop.release = lambda i=i: self.release(i)
        layout = self.loops[0].layout
        self.module = load_batch(layout.source, layout.digest)
        self.fn = self.module.batch
        self.K, self.RESUME, self.FILL, self.LIMIT, self.STATUS = (
            np.zeros(n, dtype=np.int64) for _ in range(5)
        )
        self.AT = np.array(
            [loop.layout.state_span(c)[0] for loop, c in zip(self.loops, commands, strict=True)],
            dtype=np.int64,
        )
        self.READ = np.zeros((n, len(self.sims[0].rig.sensor_names)))
        self.held = np.zeros(n, dtype=bool)  # the batch holds simulation i (module docstring)
        plan = self.sims[0].plan
        self.chunk, self.sample_every, self.dt = plan.chunk, plan.sample_every, plan.timestep
        self._args = None  # numba typed List of each simulation's block arrays
        self._entries: list = [None] * n  # the (P, S, rows) arrays each entry of _args holds

    # ------------------------------------------------------------ holding and handing back
    def claim(self, i: int) -> bool:
        """Hold simulation ``i`` if it can be (module docstring): its rows handed over, a row
        buffer with room, references evaluated ahead, its arrays in the call's list; ``LIMIT[i]``
        the last step it may reach without Python."""
        if self.held[i]:
            self.release(i)
        sim, loop = self.sims[i], self.loops[i]
        if sim._compiled is not loop or sim._failure is not None or sim.sinks or sim.state.pending:
            return False
        loop.sync()  # the rows so far go to the recorder first
        if loop._kept is None:
            loop._kept = loop._arrays()
        k, chunk = sim.state.k, self.chunk
        buffer = loop._buffer
        if buffer is None or loop._fill >= len(buffer) or (k % chunk == 0 and loop._fill):
            buffer = loop._rows(k)
        loop._fill_start = loop._fill
        end = (k // chunk + 1) * chunk
        room = loop._references(k, end, end)
        self.LIMIT[i] = min(end, k + room, k + len(buffer) - loop._fill)
        self.K[i], self.FILL[i], self.RESUME[i] = k, loop._fill, int(sim.state.sensed)
        self._entry(i)
        self.held[i], loop.dirty = True, True
        return True

    def release(self, i: int) -> None:
        """Hand simulation ``i`` back: its step index, rows and sensed step from the batch's
        arrays (its compiled loop's ``sync`` then writes the state back)."""
        if self.held[i]:
            self.held[i] = False
            sim, loop = self.sims[i], self.loops[i]
            sim.state.k, sim.state.sensed = int(self.K[i]), bool(self.RESUME[i])
            loop._fill = int(self.FILL[i])

    # ------------------------------------------------------------ stepping
    def step(self, n: np.ndarray, commands: np.ndarray, want: np.ndarray) -> dict:
        """Advance every held simulation ``i`` with ``want[i]`` by ``n[i]`` steps (int64) with
        ``commands[i]`` in its command list, and take the sensor sample of the step it stops at,
        where it can without Python (within ``LIMIT``, at a sensor sample): ``STATUS[i]`` 1 or 2
        for those (:data:`~fesmj.engine.block_template.BATCH`), ``READ[i]`` their readings,
        ``K[i]`` their step. Returns the failures by index (a non-finite output or command, a
        divergence at a chunk's end: stored as ``Simulation.step`` stores one, the simulation
        handed back)."""
        self.fn(
            self._args,
            want,
            self.held,
            self.LIMIT,
            n,
            self.K,
            self.RESUME,
            self.FILL,
            self.dt,
            commands,
            self.AT,
            self.READ,
            self.chunk,
            self.sample_every,
            self.STATUS,
        )
        failed: dict[int, FesmjError] = {}
        for i in np.flatnonzero(self.STATUS >= 2).tolist():
            exc = self._chunk_end(i) if self.STATUS[i] == 2 else self._hand_back(i)
            if exc is not None:
                failed[i] = exc
                self.STATUS[i] = 3
        return failed

    def _chunk_end(self, i: int) -> FesmjError | None:
        """Simulation ``i`` reached its chunk's end: its rows handed to the recorder and checked
        (:func:`~fesmj.engine.checkpoint.flush`: non-finite values, MuJoCo warnings), a new row
        buffer and its references ahead for the next chunk; it stays held (its state stays in the
        kept arrays). A divergence hands it back, stored as ``Simulation.step`` stores one."""
        sim, loop = self.sims[i], self.loops[i]
        k = int(self.K[i])
        loop._fill, sim.state.k = int(self.FILL[i]), k  # the checks see the time of the rows
        loop._hand_rows()
        try:
            flush(sim)
        except FesmjError as exc:
            self.release(i)
            loop.sync()
            sim._failure = SimulationFailedError(str(exc), sim.time)
            return exc
        buffer = loop._rows(k)
        self.FILL[i] = loop._fill
        end = k + self.chunk
        self.LIMIT[i] = min(end, k + loop._references(k, end, end), k + len(buffer))
        self._entry(i)
        return None

    def _hand_back(self, i: int) -> FesmjError:
        """Simulation ``i`` stopped early (a non-finite controller output or command): handed
        back, the error stored as ``Simulation.step`` stores one."""
        sim, loop = self.sims[i], self.loops[i]
        self.release(i)
        loop.sync()
        try:
            exit_ = loop._exit
            loop._raise(int(exit_[2]), int(exit_[3]), sim.state.k, loop._kept[1])  # type: ignore[index]
        except FesmjError as exc:
            sim._failure = SimulationFailedError(str(exc), sim.time)
            return exc
        raise AssertionError("an early stop without an error")  # _raise always raises

    def _entry(self, i: int) -> None:
        """Simulation ``i``'s arrays in the call's typed list (renewed when they changed: a row
        buffer at a chunk's start, the state gathered again after ``forget``)."""
        sim, loop = self.sims[i], self.loops[i]
        P, S = loop._kept  # type: ignore[misc]
        held = self._entries[i]
        if held is not None and held[0] is P and held[1] is S and held[2] is loop._buffer:
            return
        views = loop._mujoco_views(sim)
        entry = (
            sim.model._address,
            sim.data._address,
            P,
            S,
            loop._exit,
            loop._refs,
            loop._ref_base,
            loop._no_noise,
            loop._buffer,
            views[0],
            loop._no_conditions,
            *views[1:],
        )
        if self._args is None:
            self._args = self.module.batch_args(entry, len(self.sims))
        else:
            self.module.batch_set(self._args, i, entry)
        self._entries[i] = (P, S, loop._buffer)
