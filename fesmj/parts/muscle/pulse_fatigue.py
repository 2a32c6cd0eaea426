"""Pulse-driven fatigue: each motor unit of a pool fatigues with the pulses that fire it and
recovers between them, so that a pool's fatigue follows its own channel's rate and recruited
fraction.

The pool's units are split into ``units`` equal groups by recruitment threshold (group b,
b = 0 .. K-1, holds the units with thresholds in [b / K, (b + 1) / K) of the pool's recruitment
range), each with a fitness phi_b in [phi_min, 1]. A pulse recruiting the fraction u of the pool
fires r_b = clip(K u - b, 0, 1) of group b, and between pulses every group recovers at a rate
slowed by its own activation (the Riener form, paper 001 eq 7: fatigue with the activation,
recovery with 1 - activation; here the fatigue term is impulsive, one step per pulse):

    at a pulse:       phi_b <- phi_min + (phi_b - phi_min) exp(-r_b / N_f)
    between pulses:   phi_b' = (1 - phi_b) (1 - r'_b a) / T_r
                      (exact over the interval, a its mean)

N_f (``pulses``) is the number of pulses that bring a fully fired group 1/e of the way to phi_min;
T_r (``recovery_time``, s) the recovery time constant of a resting unit; r'_b the part of group b
the pool recruits (its input, the largest fraction any of its channels recruits) and a = x / u the
activation of a recruited unit (the pool's normalised force x over its recruited fraction u, e.g.
the twitch's fused fraction at the unit's rate). So a unit's fatigue rate is proportional to the
rate at which it is fired and does not depend on how many other units are recruited (paper 004
section 2.1.5.2 reasons the same way: "the relative drop in force should be consistent across
stimulation intensities"); a group that gets no pulse only recovers; a unit resting between its
channel's pulses recovers, fully between contractions and in part between its own unfused twitches
(blood flow and metabolite clearance are impeded while it contracts). At a constant rate f and
activation a, a fired group tends to ``(1 - a + phi_min b) / (1 - a + b)`` with ``b = f T_r / N_f``.

The stage's ``phi`` (the value the pool multiplies its force by) is the fitness of the units the
pool recruits, ``sum_b r'_b phi_b / sum_b r'_b`` with r'_b for the pool's input (the largest
fraction any of its channels recruits), evaluated at each pulse; with nothing recruited it is the
fitness of the units recruited last. Pulse kernel :func:`pulse_fatigue_pulse`; the per-step kernel
:func:`pulse_fatigue` returns phi and counts steps (the time since the last pulse).
"""

from __future__ import annotations

import math

from fesmj.errors import ParameterError, in_range, positive
from fesmj.kernel import Kernel


def pulse_fatigue(p: list[float], s: list[float], x: float) -> float:
    """Kernel of :class:`PulseFatigue` (per physics step): return phi; count the step and sum the
    pool's activation ``x`` since the last pulse.
    ``p = [K, exp(-1 / N_f), 1 / N_f, phi_min, T_r, dt]``,
    ``s = [phi, steps since the last pulse, u_ref, sum of x since, phi_0, ..., phi_{K-1}]``."""
    s[1] += 1.0
    s[3] += x
    return s[0]


def pulse_fatigue_pulse(p: list[float], s: list[float], u_pulse: float, u_pool: float) -> None:
    """Pulse kernel of :class:`PulseFatigue`: recover every group over the interval since the last
    pulse, fatigue the groups this pulse fires (``u_pulse`` of the pool), update phi for the pool's
    recruited units (``u_pool``; the last nonzero one when it is 0)."""
    n, one_pulse, inv_pulses, floor = int(p[0]), p[1], p[2], p[3]
    if s[1] > 0.0:
        _recover(p, s, n)
    fired = u_pulse * n
    full = min(int(fired), n)
    if full:
        s[4 : 4 + full] = [floor + (v - floor) * one_pulse for v in s[4 : 4 + full]]
    if full < n and fired > full:
        i = 4 + full
        s[i] = floor + (s[i] - floor) * math.exp(-(fired - full) * inv_pulses)
    if u_pool > 0.0:
        s[2] = u_pool
    level = s[2] * n
    if level <= 0.0:
        return
    whole = min(int(level), n)
    total = sum(s[4 : 4 + whole])
    weight = float(whole)
    if whole < n and level > whole:
        part = level - whole
        total += part * s[4 + whole]
        weight += part
    s[0] = total / weight


def _recover(p: list[float], s: list[float], n: int) -> None:
    """Recovery of every group over the interval since the last pulse (``s[1]`` steps), slowed in
    the groups recruited over it (by ``s[2]``) by their mean activation (module docstring)."""
    span = s[1] * p[5]
    level = s[2] * n
    a = s[3] / (s[1] * s[2]) if s[2] > 0.0 else 0.0
    a = 1.0 if a > 1.0 else a
    rest = math.exp(-span / p[4])
    busy = math.exp(-span * (1.0 - a) / p[4]) if level > 0.0 else rest
    whole = min(int(level), n)
    if whole:
        s[4 : 4 + whole] = [1.0 - (1.0 - v) * busy for v in s[4 : 4 + whole]]
    if whole < n:
        part = level - whole
        s[4 + whole] = 1.0 - (1.0 - s[4 + whole]) * (
            math.exp(-span * (1.0 - part * a) / p[4]) if part > 0.0 else rest
        )
        if whole + 1 < n:
            s[5 + whole : 4 + n] = [1.0 - (1.0 - v) * rest for v in s[5 + whole : 4 + n]]
    s[1] = 0.0
    s[3] = 0.0


class PulseFatigue(Kernel):
    """Pulse-driven fatigue with recovery of a pool's units in ``units`` recruitment groups (module
    docstring): ``pulses`` N_f (pulses per 1/e of a fully fired group's way to phi_min),
    ``recovery_time`` T_r (s), ``min_fitness`` phi_min, ``initial`` every group's fitness at t = 0.
    Pulse-driven: :meth:`pulse` at every pulse of the pool's channels (also those delivering
    nothing: the groups recover), :meth:`advance` every step."""

    pulse_driven = True
    param_names = (
        "units",
        "one_pulse_decay",
        "inverse_pulses",
        "min_fitness",
        "recovery_time",
        "dt",
    )
    kernel = staticmethod(pulse_fatigue)
    pulse_kernel = staticmethod(pulse_fatigue_pulse)

    def __init__(
        self,
        pulses: float,
        recovery_time: float,
        min_fitness: float,
        initial: float = 1.0,
        units: int = 10,
    ):
        self.pulses = positive("fatigue.pulses", pulses)
        self.recovery_time = positive("fatigue.recovery_time", recovery_time)
        self.min_fitness = in_range("fatigue.min_fitness", min_fitness, 0.0, 1.0)
        self.initial = in_range("fatigue.initial", initial, 0.0, 1.0)
        if self.initial < self.min_fitness:
            raise ParameterError(
                "fatigue.initial", initial, f"[min_fitness ({self.min_fitness:g}), 1]"
            )
        if isinstance(units, bool) or not isinstance(units, int) or not 1 <= units <= 100:
            raise ParameterError("fatigue.units", units, "an integer in [1, 100]")
        self.units = units
        self.p = [
            float(units),
            math.exp(-1.0 / self.pulses),
            1.0 / self.pulses,
            self.min_fitness,
            self.recovery_time,
            0.0,
        ]
        self.s = [0.0] * (4 + units)
        self.reset()

    @property
    def state_names(self) -> tuple[str, ...]:  # type: ignore[override]  # never assigned
        return (
            "phi",
            "steps_since_pulse",
            "u_ref",
            "activation_sum",
            *(f"phi_{b}" for b in range(self.units)),
        )

    @property
    def phi(self) -> float:
        return self.s[0]

    @property
    def groups(self) -> list[float]:
        """Each recruitment group's fitness phi_b."""
        return self.s[4:]

    def bind(self, dt: float) -> None:
        self.p[5] = positive("timestep", dt)
        self.reset()

    def reset(self) -> None:
        self.s[:] = [self.initial, 0.0, 0.0, 0.0] + [self.initial] * self.units

    def advance(self, x: float) -> None:
        pulse_fatigue(self.p, self.s, x)

    def pulse(self, u_pulse: float, u_pool: float) -> None:
        pulse_fatigue_pulse(self.p, self.s, u_pulse, u_pool)

    def steady_fitness(self, frequency: float, activation: float = 0.0) -> float:
        """A fully fired group's fitness after a long train at ``frequency`` (Hz) with a recruited
        unit's mean ``activation`` a: ``(1 - a + phi_min b) / (1 - a + b)``, ``b = f T_r / N_f``
        (the continuous limit of the module's equations, for f much larger than 1 / T_r)."""
        b = positive("frequency", frequency) * self.recovery_time / self.pulses
        a = activation
        return (1.0 - a + self.min_fitness * b) / (1.0 - a + b)
