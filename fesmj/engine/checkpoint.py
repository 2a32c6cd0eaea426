"""A trial's checkpoints: what :class:`~fesmj.engine.simulation.Simulation` does with its state
outside the step loops.

At every recorded block (every ``chunk`` steps, and at the end of a ``run``) :func:`flush` checks
the block for divergence (non-finite values, new MuJoCo warnings) and hands it to the sinks, each
call through :func:`guard` (a failing sink is dropped, the trial goes on). On demand,
:func:`take` captures the whole trial in a :class:`Snapshot` and :func:`restore` returns to it,
bit for bit. ``Simulation._flush`` and ``Simulation._guard`` are these functions (the loops call
``sim._flush()``); ``Simulation.snapshot`` and ``Simulation.restore`` call the other two.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from fesmj.errors import ParameterError, SimulationDivergedError
from fesmj.interrupts import check as check_signals
from fesmj.kernel import part_state, restore_part
from fesmj.rig.rig import RigSnapshot

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation

log = logging.getLogger("fesmj")


# ---------------------------------------------------------------- divergence checks and sinks
def warning_counts(sim: Simulation) -> list[int]:
    return sim.data.warning.number.tolist()


def flush(sim: Simulation) -> None:
    check_signals()  # a signal whose exception Python dropped stops the trial here
    block = sim.recorder.take_block()
    if block is None:
        return
    names = sim.recorder.names
    if not np.isfinite(block).all():
        raise SimulationDivergedError.non_finite(block, names)
    counts = warning_counts(sim)
    if counts != sim._warnings:
        which = [
            mujoco.mjtWarning(i).name
            for i, (a, b) in enumerate(zip(counts, sim._warnings, strict=True))
            if a != b
        ]
        t0, t1 = float(block[0, 0]), float(block[-1, 0])
        sim._warnings = counts
        raise SimulationDivergedError(
            f"MuJoCo warning {', '.join(which)} between t = {t0:.3f} and {t1:.3f} s",
            t1,
            dict(zip(names, block[-1], strict=True)),
        )
    for sink in list(sim.sinks):
        guard(sim, sink, "write", block)


def guard(sim: Simulation, sink: Any, method: str, *args: Any) -> None:
    """Call a sink; a failing sink is dropped with a warning (its file, if it writes one, released:
    :meth:`fesmj.view.rerun_sink.RerunSink.release`), the trial and its record go on."""
    try:
        getattr(sink, method)(*args)
    except Exception as exc:  # a viewer dying must never lose the trial
        log.warning(
            "sink %s failed in %s (%s: %s); continuing without it",
            type(sink).__name__,
            method,
            type(exc).__name__,
            exc,
        )
        if sink in sim.sinks:
            sim.sinks.remove(sink)
            release = getattr(sink, "release", None)  # a file it writes gets its name, no temporary
            if release is not None and method != "close":
                try:
                    release()
                except Exception as again:
                    log.warning(
                        "sink %s could not release its file (%s)", type(sink).__name__, again
                    )


# ---------------------------------------------------------------- save / restore
@dataclass(frozen=True)
class Snapshot:
    """Everything needed to resume a trial bit for bit (see :meth:`Simulation.snapshot`)."""

    step: int
    rig: RigSnapshot
    parts: dict[str, Any]
    rng_state: dict[str, Any]
    n_rows: int
    loop: dict[str, Any]


def take(sim: Simulation) -> Snapshot:
    """:meth:`Simulation.snapshot`: physics and model edits, every part's state, the loop's lists,
    events, random generator and record length."""
    loop = {
        "readings": list(sim.state.readings),
        "values": list(sim.plan.values),
        "commands": list(sim.plan.commands),
        "motor_values": list(sim.plan.motor_values),
        "signals": [list(c.signals) for c in sim.stack.controllers],
        "pattern_signals": list(sim.pattern.signals),
        "pending": list(sim.state.pending),
        "sensed": sim.state.sensed,
        "fired": list(sim.fired),
        "warnings": list(sim._warnings),
    }
    parts = {name: part_state(part) for name, part in sim.parts().items()}
    return Snapshot(
        sim.state.k,
        sim.rig.snapshot(),
        parts,
        dict(sim.rng.bit_generator.state),
        sim.recorder.n_rows,
        loop,
    )


def restore(sim: Simulation, snap: Snapshot) -> None:
    """:meth:`Simulation.restore`: back to ``snap``, the record truncated to that point."""
    if not isinstance(snap, Snapshot) or set(snap.parts) != set(sim.parts()):
        raise ParameterError(
            "snapshot", type(snap).__name__, "a Snapshot taken from this simulation"
        )
    sim.rig.restore(snap.rig)
    if sim._compiled is not None:
        sim._compiled.forget()  # every part's lists change
    sim.state.sensed = bool(snap.loop.get("sensed", False))
    if sim.state.sensed:  # the sensor half of step k had run: its positions and velocities again
        mujoco.mj_step1(sim.model, sim.data)
    for name, part in sim.parts().items():
        restore_part(part, snap.parts[name])
    sim.rng.bit_generator.state = snap.rng_state
    sim.recorder.truncate(snap.n_rows)
    sim.state.k = snap.step
    loop = snap.loop
    sim.state.readings[:] = loop["readings"]
    sim.plan.values[:] = loop["values"]
    sim.plan.commands[:] = loop["commands"]
    sim.plan.motor_values[:] = loop["motor_values"]
    for c, signals in zip(sim.stack.controllers, loop["signals"], strict=True):
        c.signals = list(signals)
    sim.pattern.signals = list(loop["pattern_signals"])
    sim.state.pending, sim.fired, sim._warnings = (
        list(loop["pending"]),
        list(loop["fired"]),
        list(loop["warnings"]),
    )
