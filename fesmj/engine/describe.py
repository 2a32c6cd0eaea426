"""What a record says about the simulation that made it: the unit of each column and the metadata
(``TrialRecord.meta``) of :class:`~fesmj.engine.simulation.Simulation`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation


def column_units(sim: Simulation) -> dict[str, str]:
    """The SI unit of every record column whose unit is known (``meta["units"]``): the rig's
    sensors and joints (:meth:`~fesmj.rig.rig.Rig.units`), controller and pattern signals (their
    ``signal_units``), stimulation (the stimulator's units), muscle forces (N; recruitment,
    activation, fatigue and the force factors are fractions, "1"), passive torques (N m)."""
    units = {"time": "s", **sim.rig.units()}
    for n, c in sim.stack.entries:
        units.update(
            {
                f"controller/{n}/{s}": u
                for s, u in (c.signal_units or {}).items()
                if s in c.signal_names
            }
        )
    units.update(
        {
            f"stim/{c}/{k}": sim.stimulator.units
            for c in sim.stimulator.channels
            for k in ("command", "delivered")
        }
    )
    units.update(
        {
            col: "N" if col.endswith("/force") else "1"
            for mu in sim.muscles
            for col in mu.signal_names()
        }
    )
    units.update({f"joint/{j}/passive_torque": "N m" for j in sim.plan.passive_names})
    units.update({f"pattern/{s}": u for s, u in sim.pattern.signal_units.items()})
    return {k: v for k, v in units.items() if k in sim.column_names}


def metadata(sim: Simulation) -> dict[str, Any]:
    """What a record says about its simulation: model, participant, seed, timestep, controllers
    and their periods, pattern, stimulator settings and limit counts, native pools, each pool's
    pulse rate with its strength and fatigue-rate scale at that rate
    (:mod:`fesmj.parts.muscle.frequency`), MuJoCo version, warnings, column units and plot
    groups."""
    return {
        "model": sim.model_name,
        "participant": sim.participant.name,
        "seed": sim.seed,
        "timestep": sim.timestep,
        "controllers": {
            n: {"type": type(c).__name__, "control_period": e * sim.timestep}
            for (n, c), e in zip(sim.stack.entries, sim.stack.every, strict=True)
        },
        "pattern": type(sim.pattern).__name__,
        "stimulator": {**sim.stimulator.settings(), "counts": sim.stimulator.counts},
        "native_pools": [f"{mu.name}/{p.name}" for mu in sim.muscles for p in mu.pools if p.native],
        "pools": {
            f"{mu.name}/{p.name}" if p.name else mu.name: {
                "pulse_rate_hz": p.pulse_rate,
                "strength_N": p.p[0],
                "fatigue_rate_scale": getattr(p.fatigue, "rate_scale", 1.0),
            }
            for mu in sim.muscles
            for p in mu.pools
        },
        "mujoco": mujoco.__version__,
        "warnings": list(sim.warnings),
        "units": sim.column_units(),
        "plot_groups": sim.stack.plot_groups(),
    }
