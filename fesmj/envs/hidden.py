"""The muscles' hidden fatigue state, for an environment that observes it (``observe_fatigue=True``
of :class:`~fesmj.envs.gym_env.FesEnv`; off by default: a real controller cannot read it).

For every muscle of the trial and every pool of it, the fitness variables of its fatigue stage
(:mod:`fesmj.parts.muscle`), named ``muscle/<muscle>/fatigue/<variable>`` (a named pool:
``muscle/<muscle>/<pool>/fatigue/<variable>``), in the order of the trial's muscles and pools:

* :class:`~fesmj.parts.muscle.RienerFatigue` (paper 001 eq 7): ``phi``, the fitness in
  [phi_min, 1] that scales the muscle's force;
* :class:`~fesmj.parts.muscle.PulseFatigue` (paper 004): ``phi``, the pool's fitness, then
  ``phi_0 ... phi_{n-1}``, each recruitment group's (the pulse counters are bookkeeping, left out);
* :class:`~fesmj.parts.muscle.NoFatigue` or a custom stage: ``phi`` (its ``phi`` attribute; 1
  without fatigue).

The values are the stages' state when the agent decides at step ``k``: after ``k`` physics steps,
before step ``k``'s pulses (which the agent's command may still change). The record's
``muscle/<muscle>/fatigue`` column holds each step's ``phi`` after that step's pulses, so a
pulse-level muscle's observed ``phi`` at step ``k`` is the column's row ``k - 1`` (its fitness
changes only at pulses), and a Riener muscle's is row ``k`` (it has no pulses and records ``phi``
before advancing it).
"""

from __future__ import annotations

from operator import attrgetter
from typing import TYPE_CHECKING, Any

from fesmj.kernel import Kernel

if TYPE_CHECKING:
    from fesmj.engine.simulation import Simulation

PHI = "phi"


def _variables(stage: Any) -> list[tuple[str, Any]]:
    """``(name, reader)`` of a fatigue stage's fitness variables: a reader is an index into the
    kernel's state list ``s`` (read in place, as the loops leave it) or an attribute getter."""
    names = tuple(getattr(stage, "state_names", ()))
    if isinstance(stage, Kernel) and names and len(names) == len(stage.s):
        return [(n, i) for i, n in enumerate(names) if n.startswith(PHI)]
    return [(PHI, attrgetter(PHI))]


class HiddenFatigue:
    """The fatigue state of ``sim``'s muscles (module docstring): :attr:`names` and
    :meth:`values`."""

    def __init__(self, sim: Simulation):
        self.names: list[str] = []
        self._readers: list[tuple[Any, Any]] = []
        for muscle in sim.muscles:
            for pool in muscle.pools:
                base = (
                    f"muscle/{muscle.name}/{pool.name}/" if pool.name else f"muscle/{muscle.name}/"
                )
                for name, reader in _variables(pool.fatigue):
                    self.names.append(f"{base}fatigue/{name}")
                    self._readers.append((pool.fatigue, reader))

    def values(self) -> list[float]:
        """The variables' current values (float), in :attr:`names`' order."""
        return [
            float(stage.s[r]) if isinstance(r, int) else float(r(stage))
            for stage, r in self._readers
        ]
