"""Measurement models: what a controller reads instead of MuJoCo's exact sensor values.

A measurement model is attached to a sensor by name (``Simulation(measurements={...})``) and called
``model(value, rng)`` each time the sensors are sampled (every control period), in the order given.
``value`` is the sensor's exact value, or, for a model with a ``source`` attribute, the already
measured reading of the sensor named by ``source`` (a velocity estimated from an encoder angle).
Models with state are kernels (:mod:`fesmj.kernel`) and are bound to the sampling period.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from fesmj.errors import non_negative, positive
from fesmj.kernel import Kernel, provides_kernel


def encoder(p: list[float], value: float) -> float:
    """Kernel of :class:`Encoder`: ``p = [resolution]``."""
    return math.floor(value / p[0]) * p[0]


class Encoder(Kernel):
    """Optical encoder: the angle is quantised to ``2 pi / counts_per_rev`` (rad).

    ``counts_per_rev`` is the number of distinguishable positions per revolution (e.g. 1024 for the
    arm orthosis of paper 000; 4 x the line count for a quadrature encoder). The reading is the
    nearest count below the true angle, as an incremental counter reports it. Stateless.
    """

    kernel = staticmethod(encoder)

    def __init__(self, counts_per_rev: int):
        self.counts_per_rev = int(positive("counts_per_rev", counts_per_rev))
        self.resolution = 2.0 * math.pi / self.counts_per_rev
        self.p, self.s = [self.resolution], []

    def __call__(self, value: float, rng: np.random.Generator) -> float:
        return encoder(self.p, value)


def encoder_velocity(p: list[float], s: list[float], q: float) -> float:
    """Kernel of :class:`EncoderVelocity`: ``p = [dt, a]``,
    ``s = [q_previous, started, stage1, value]``."""
    d = (q - s[0]) / p[0] if s[1] else 0.0
    s[0], s[1] = q, 1.0
    s[2] += (d - s[2]) * p[1]
    s[3] += (s[2] - s[3]) * p[1]
    return s[3]


class EncoderVelocity(Kernel):
    """Angular velocity from a quantised angle, as a rig without a tachometer gets it:

        d_k = (q_k - q_{k-1}) / dt                 backward difference (rad/s)
        y_k = y_{k-1} + a (d_k - y_{k-1}),  v_k = v_{k-1} + a (y_k - v_{k-1}),
        a = 1 - exp(-dt / tau)

    i.e. s / (tau s + 1)^2 applied to q: a critically damped second-order low-pass of the derivative
    (-3 dB at 0.644 / (2 pi tau), 10.2 Hz for tau = 10 ms; group delay 2 tau at low frequency). The
    first sample gives 0 (no previous angle). Attach it to the velocity sensor with the angle
    sensor as ``source``: ``measurements={"elbow_angle": Encoder(1024), "elbow_velocity":
    EncoderVelocity("elbow_angle", 0.01)}`` (paper 000's set-up: it differentiates its encoder).
    ``dt`` is the sampling period, set by :meth:`bind`.
    """

    state_names = ("previous", "started", "stage1", "value")
    kernel = staticmethod(encoder_velocity)

    def __init__(self, source: str, tau: float = 0.010):
        self.source = str(source)
        self.tau = positive("velocity_filter_tau", tau)
        self.p = [0.0, 0.0]
        self.s = [0.0, 0.0, 0.0, 0.0]

    def bind(self, dt: float) -> None:
        self.p[:] = [dt, 1.0 - math.exp(-dt / self.tau)]
        self.reset()

    def reset(self) -> None:
        self.s[:] = [0.0, 0.0, 0.0, 0.0]

    def __call__(self, value: float, rng: np.random.Generator) -> float:
        return encoder_velocity(self.p, self.s, value)


class GaussianNoise:
    """Additive white measurement noise with standard deviation ``std`` (sensor units), drawn from
    the simulation's seeded generator (so a trial is reproducible for its seed)."""

    def __init__(self, std: float):
        self.std = non_negative("std", std)

    def __call__(self, value: float, rng: np.random.Generator) -> float:
        return value + self.std * float(rng.standard_normal())


def measurement_kernel_arity(model) -> int:
    """2 for a stateless kernel ``kernel(p, value) -> reading``, 3 for ``kernel(p, s, value)``."""
    return len(inspect.signature(type(model).kernel).parameters)


def measurement_has_kernel(model) -> bool:
    """Whether a measurement model runs in the compiled loop: :class:`GaussianNoise` (and a
    subclass that keeps its ``__call__``: the loop draws its noise before each block, in the
    Python loop's order), or a model whose class gives ``kernel`` (and ``p``, and ``s`` for a
    kernel of three arguments) at least as specifically as ``__call__``
    (:func:`fesmj.kernel.provides_kernel`); its kernel computes what its ``__call__`` returns,
    without the random generator."""
    if isinstance(model, GaussianNoise):
        return type(model).__call__ is GaussianNoise.__call__
    if not (hasattr(model, "p") and provides_kernel(model, "__call__")):
        return False
    arity = measurement_kernel_arity(model)
    return arity == 2 or (arity == 3 and hasattr(model, "s"))
