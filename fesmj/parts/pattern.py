"""The stimulation pattern: the stage between the controllers and the stimulator.

Controllers command *stimulation signals*; the pattern turns them into one command per stimulator
channel, once per control period, from the signals and the sensor readings. This is where
state-dependent gating (e.g. a muscle stimulated only inside its crank-angle window) and channel
routing (e.g. one signal sent to four interleaved channels) live. The default, :class:`Direct`,
passes each channel the signal of the same name and costs nothing per step.

A pattern declares ``inputs`` (the signal names controllers may drive), ``signal_names`` (recorded
as ``pattern/<signal>``) and implements ``apply(t, readings, values, commands)``: ``values`` holds
the signals in ``inputs`` order, ``commands`` (one per channel, in the stimulator's order) is
written in place. ``bind(rig, channels)`` is called once when the simulation is built.

A built-in pattern also has a kernel ``kernel(p, t, readings, values, commands, signals)`` on float
lists or arrays, with ``p = kernel_params()`` after ``bind`` (the compiled loop,
:mod:`fesmj.engine.compiled`, calls it; ``apply`` does the same arithmetic).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from fesmj.errors import ParameterError, UnknownNameError


class Pattern:
    """Base class (see the module docstring)."""

    inputs: tuple[str, ...] = ()
    signal_names: tuple[str, ...] = ()
    signal_units: Mapping[
        str, str
    ] = {}  # SI units of recorded signals (e.g. {"q_stim_left": "rad"})
    direct = False

    def bind(self, rig, channels: Sequence[str]) -> None:
        self.channels = tuple(channels)
        self.signals = [0.0] * len(self.signal_names)

    def reset(self) -> None:
        self.signals = [0.0] * len(self.signal_names)

    def apply(
        self, t: float, readings: Sequence[float], values: Sequence[float], commands: list[float]
    ) -> None:
        raise NotImplementedError

    def get_state(self):
        return None


class Direct(Pattern):
    """Each channel takes the signal of the same name (unconnected channels get 0)."""

    direct = True

    def bind(self, rig, channels: Sequence[str]) -> None:
        super().bind(rig, channels)
        self.inputs = tuple(channels)

    def apply(self, t, readings, values, commands) -> None:
        commands[:] = values


def routing(p, t, readings, values, commands, signals) -> None:
    """Kernel of :class:`Routing`: ``p = [input index of channel 0, ...]``."""
    for c in range(len(commands)):
        commands[c] = values[int(p[c])]


class Routing(Pattern):
    """Fan signals out to channels: ``routes`` maps each channel to the signal it takes (several
    channels may take one signal, e.g. one pulse-width command on four interleaved channels).
    Channels not listed take the signal of their own name."""

    def __init__(self, routes: Mapping[str, str]):
        self.routes = dict(routes)

    def bind(self, rig, channels: Sequence[str]) -> None:
        super().bind(rig, channels)
        unknown = [c for c in self.routes if c not in channels]
        if unknown:
            raise UnknownNameError("stimulator channel (routing)", unknown[0], channels)
        sources = [self.routes.get(c, c) for c in channels]
        self.inputs = tuple(dict.fromkeys(sources))
        self._index = [self.inputs.index(s) for s in sources]

    kernel = staticmethod(routing)

    def kernel_params(self) -> list[float]:
        return [float(i) for i in self._index]

    def apply(self, t, readings, values, commands) -> None:
        for c, i in enumerate(self._index):
            commands[c] = values[i]


def check_pattern(pattern: Pattern) -> Pattern:
    if not isinstance(pattern, Pattern):
        raise ParameterError("pattern", type(pattern).__name__, "a fesmj.parts.pattern.Pattern")
    return pattern
