"""Asynchronous and conventional stimulation of one quadriceps (paper 004, Downey 2015): protocols,
the RehaStim's limits, electrode recruitment in the trial's units, and sequential patterns.

**Protocols** (paper 004 section 2.1.3, Fig. 1-1): ``A<f>`` is asynchronous stimulation, four
channels ``ch1`` .. ``ch4`` at f Hz each, their pulses interleaved at even phases
0, 1/4, 1/2, 3/4 of the period (composite rate 4 f); ``C<f>`` is conventional stimulation, one
channel ``quadriceps`` at f Hz driving every pool of the muscle through one large pair of
electrodes. :func:`protocol` parses the names (A8 ... A16, C20 ... C64 and any other rate).

**Device** (RehaStim, Hasomed; paper 004 Remark 4.3): pulse width 20-500 us in 1 us steps, current
0-126 mA in 2 mA steps (:data:`REHASTIM`); a command below 20 us delivers no pulse.

**Electrodes** (:func:`pool_tables`). A participant of this kind stores its recruitment in mA at the
reference pulse width :data:`REFERENCE_PULSE_WIDTH_US` (350 us, paper 004 Ch. 3): each pool's own
``threshold``/``saturation`` are those of the asynchronous electrode over it (the overlap pools',
of the shared proximal electrode), the muscle's are those of the conventional electrode, which
recruits every pool. Recruitment follows Weiss's law of excitation (threshold charge linear in
pulse width): a unit of rheobase I_rh fires when ``I pw / (pw + c) >= I_rh``, with c the chronaxie
:data:`CHRONAXIE_US` (Mogyoros, Kiernan and Burke 1996, Brain 119:439, strength-duration time
constant of human motor axons, about 0.4 ms). So a pool's range in mA at pulse width pw is the
reference range times ``(pw + c) / pw * pw_ref / (pw_ref + c)``, and in us at current I it runs from
``c s / (I - s)`` at each end s of its rheobase range (linear between, the chord of the concave
curve; paper 004 also treats pulse-width recruitment as linear, section 5.4.5). A pool whose
saturation the current cannot reach saturates on the chord through its recruitment at 500 us.

**Patterns.** Asynchronous and conventional trials both take one stimulation signal,
``stimulation``, fanned out to their channels (:func:`pattern`); :class:`Sequential` instead gives
the signal to one channel at a time in turn for ``on_time`` s (sequential stimulation, paper 004
Fig. 1-1). Registered components: ``trapezoids`` (schedule), ``sequential`` (pattern).
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fesmj.errors import ParameterError, positive
from fesmj.participant import Participant
from fesmj.parts.pattern import Pattern

CHANNELS = ("ch1", "ch2", "ch3", "ch4")  #: the asynchronous channels
CONVENTIONAL = "quadriceps"  #: the conventional channel (named like the muscle)
SIGNAL = "stimulation"  #: the one stimulation signal of :func:`pattern`
PHASES = (0.0, 0.25, 0.5, 0.75)  #: even interleaving of four channels
REFERENCE_PULSE_WIDTH_US = 350.0  #: us: the pulse width participant files give recruitment at
CHRONAXIE_US = 400.0  #: us: Weiss's law chronaxie (module docstring)
REHASTIM = {
    "amplitude": {"device_range": [0.0, 126.0], "resolution": 2.0},
    "pulse_width": {"device_range": [20.0, 500.0], "resolution": 1.0},
}


@dataclass(frozen=True)
class Protocol:
    """A stimulation protocol: ``name`` (``A16``), ``asynchronous``, ``frequency`` per channel
    (Hz)."""

    name: str
    asynchronous: bool
    frequency: float

    @property
    def channels(self) -> tuple[str, ...]:
        return CHANNELS if self.asynchronous else (CONVENTIONAL,)

    @property
    def composite_frequency(self) -> float:
        return self.frequency * len(self.channels)


def protocol(name: str) -> Protocol:
    """``A<f>`` (asynchronous, four interleaved channels at f Hz) or ``C<f>`` (conventional) as a
    :class:`Protocol`."""
    m = re.fullmatch(r"([AC])(\d+(?:\.\d+)?)", str(name))
    if not m or float(m.group(2)) <= 0.0:
        raise ParameterError(
            "protocol", name, "A<f> or C<f> with a rate f > 0 in Hz (e.g. A16, C64)"
        )
    return Protocol(str(name), m.group(1) == "A", float(m.group(2)))


def stimulator(
    p: Protocol, modulation: str, fixed: float, comfort_limit: float | None = None
) -> dict[str, Any]:
    """The RehaStim's :class:`~fesmj.parts.stimulator.Stimulator` keyword arguments for protocol
    ``p``: ``modulation`` ``"amplitude"`` (mA, at the fixed pulse width ``fixed`` us) or
    ``"pulse_width"`` (us, at the fixed current ``fixed`` mA)."""
    if modulation not in REHASTIM:
        raise ParameterError("modulation", modulation, " or ".join(REHASTIM))
    kw: dict[str, Any] = {
        "modulation": modulation,
        "frequency": p.frequency,
        "channels": list(p.channels),
        **copy.deepcopy(REHASTIM[modulation]),
    }
    kw["fixed_pulse_width" if modulation == "amplitude" else "fixed_amplitude"] = positive(
        "fixed", fixed
    )
    if p.asynchronous:
        kw["phases"] = list(PHASES)
    if comfort_limit is not None:
        kw["comfort_limit"] = comfort_limit
    return kw


def pattern(p: Protocol) -> dict[str, Any]:
    """The pattern component fanning the signal ``stimulation`` out to the protocol's channels."""
    return {"type": "routing", "routes": {c: SIGNAL for c in p.channels}}


def routing(p: Protocol) -> dict[str, Any]:
    """Pool routing: conventional stimulation drives every pool of the quadriceps; asynchronous
    channels drive the pools that declare them."""
    return {} if p.asynchronous else {CONVENTIONAL: "quadriceps"}


# ---------------------------------------------------------------- electrodes


def rheobase(current_ma: float, pulse_width_us: float = REFERENCE_PULSE_WIDTH_US) -> float:
    """The rheobase (mA) of a unit that fires at ``current_ma`` with ``pulse_width_us`` (Weiss's
    law)."""
    return current_ma * pulse_width_us / (pulse_width_us + CHRONAXIE_US)


def threshold_pulse_width(rheobase_ma: float, current_ma: float) -> float:
    """The pulse width (us) at which a unit of rheobase ``rheobase_ma`` fires at ``current_ma``
    (inf if it never does)."""
    return (
        CHRONAXIE_US * rheobase_ma / (current_ma - rheobase_ma)
        if current_ma > rheobase_ma
        else math.inf
    )


def recruitment_range(
    reference: tuple[float, float], modulation: str, fixed: float
) -> tuple[float, float]:
    """A pool's (threshold, saturation) in the stimulator's units from its range in mA at
    :data:`REFERENCE_PULSE_WIDTH_US` (module docstring)."""
    lo, hi = (rheobase(v) for v in reference)
    if modulation == "amplitude":
        scale = (fixed + CHRONAXIE_US) / fixed
        return lo * scale, hi * scale
    top = REHASTIM["pulse_width"]["device_range"][1]
    first, last = threshold_pulse_width(lo, fixed), threshold_pulse_width(hi, fixed)
    if math.isfinite(last):
        return first, last
    if not first < top:
        return 1e6, 2e6  # never recruited within the device's range
    u_top = (rheobase(fixed, top) - lo) / (hi - lo)
    return first, first + (top - first) / u_top


def pool_tables(
    participant: Participant, p: Protocol, modulation: str, fixed: float, muscle: str = "quadriceps"
) -> list[dict[str, Any]]:
    """The participant's pool tables with each pool's recruitment in the units of this trial
    (``modulation`` at ``fixed``): the pool's own electrode for asynchronous stimulation, the
    conventional electrode (the muscle's values) for conventional; the override
    ``muscles.<muscle>.pools`` of the trial."""
    table = participant.muscles[muscle]
    if "pools" not in table:
        raise ParameterError(
            f"muscles.{muscle}.pools", None, "motor-unit pools (a participant for paper 004)"
        )
    out = []
    for pool in table["pools"]:
        source = pool if p.asynchronous else table
        lo, hi = recruitment_range(
            (
                source.get("threshold", table["threshold"]),
                source.get("saturation", table["saturation"]),
            ),
            modulation,
            fixed,
        )
        out.append({**copy.deepcopy(pool), "threshold": round(lo, 6), "saturation": round(hi, 6)})
    return out


# ---------------------------------------------------------------- sequential stimulation


def sequential(p, t, readings, values, commands, signals) -> None:
    """Kernel of :class:`Sequential`: ``p = [on_time]``; channel ``int((t + 1e-9) / on_time) mod n``
    takes the signal."""
    n = len(commands)
    active = int((t + 1e-9) / p[0]) % n
    for c in range(n):
        commands[c] = values[0] if c == active else 0.0


class Sequential(Pattern):
    """Sequential stimulation (paper 004 Fig. 1-1): the signal ``stimulation`` goes to one channel
    at a time, each for ``on_time`` s in turn (channel i during ``[i T, (i + 1) T)`` modulo
    ``n T``), the others get 0; with a stimulator at rate f every channel then averages f / n."""

    def __init__(self, on_time: float):
        self.on_time = positive("on_time", on_time)
        self.inputs = (SIGNAL,)

    def bind(self, rig, channels: Sequence[str]) -> None:
        super().bind(rig, channels)
        self.inputs = (SIGNAL,)

    kernel = staticmethod(sequential)

    def kernel_params(self) -> list[float]:
        return [self.on_time]

    def apply(self, t, readings, values, commands) -> None:
        n = len(commands)
        active = int((t + 1e-9) / self.on_time) % n
        for c in range(n):
            commands[c] = values[0] if c == active else 0.0
