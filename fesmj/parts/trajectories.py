"""Desired trajectories q_d(t) with their first two derivatives (rad, rad/s, rad/s^2)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fesmj.errors import ParameterError, finite, positive
from fesmj.kernel import Kernel

_BLOCK = 1024


def sinusoid(p: list[float], t: float) -> tuple[float, float, float]:
    """Kernel of :class:`Sinusoid`: ``p = [centre, amplitude, 2 pi / period]``."""
    c, a, w = p[0], p[1], p[2]
    cos, sin = math.cos(w * t), math.sin(w * t)
    return c - a * cos, a * w * sin, a * w * w * cos


def sum_of_sinusoids(p: list[float], t: float) -> tuple[float, float, float]:
    """Kernel of :class:`SumOfSinusoids`: ``p = [offset, scale, n, w_1, ..., w_n]``."""
    c = s = cw = 0.0
    for i in range(int(p[2])):
        w = p[3 + i]
        cos = math.cos(w * t)
        c += cos
        s += math.sin(w * t) * w
        cw += cos * w * w
    k = p[1]
    return p[0] - k * c, k * s, k * cw


def steps(p: list[float], t: float) -> tuple[float, float, float]:
    """Kernel of :class:`Steps`: ``p = [n, t_1, ..., t_n, v_1, ..., v_n]``."""
    n = int(p[0])
    i = 0
    while i + 1 < n and p[2 + i] <= t:
        i += 1
    return p[1 + n + i], 0.0, 0.0


class Trajectory(Kernel):
    """A desired joint trajectory: ``traj(t) -> (q_d, q_d', q_d'')`` as floats.

    Subclasses write their formula once, vectorised, in :meth:`evaluate`, and as a scalar kernel
    (``kernel(p, t)``, for compiled loops; equal to :meth:`evaluate` to 1e-12). A controller calls
    :meth:`on_grid` with its control period; calls at times on that grid are then served from
    blocks of 1024 samples computed with numpy (a list lookup per control step instead of Python
    trigonometry), other times are evaluated directly. Both give the same numbers. Stateless (the
    block cache is derived data, not state).
    """

    s: list[float] = []

    _grid = 0.0
    _start: int  # first grid index of the cached block (set by on_grid)
    _cache: list[tuple[float, float, float]]  # the cached block's samples (set by on_grid)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def on_grid(self, period: float) -> None:
        self._grid = positive("period", period)
        self._start, self._cache = 0, []

    def __call__(self, t: float) -> tuple[float, float, float]:
        g = self._grid
        if g:
            j = t / g
            i = int(j + 0.5)
            if -1e-6 < j - i < 1e-6:
                b = i - self._start
                if not 0 <= b < _BLOCK or not self._cache:
                    q, qd, qdd = self.evaluate((i + np.arange(_BLOCK)) * g)
                    self._start, self._cache, b = (
                        i,
                        list(zip(q.tolist(), qd.tolist(), qdd.tolist(), strict=True)),
                        0,
                    )
                return self._cache[b]
        q, qd, qdd = self.evaluate(np.array([t], dtype=float))
        return float(q[0]), float(qd[0]), float(qdd[0])


class Sinusoid(Trajectory):
    """``q_d = c - a cos(2 pi t / T)`` between ``low`` and ``high`` (rad) with period ``period``
    (s).

    Starts at rest at ``low`` (t = 0) and reaches ``high`` at T/2, as the papers' trajectories do.
    """

    def __init__(self, low: float, high: float, period: float):
        self.low, self.high = finite("low", low), finite("high", high)
        if self.high <= self.low:
            raise ParameterError("high", high, f"> low ({low})")
        self.period = positive("period", period)
        self.p = [
            0.5 * (self.low + self.high),
            0.5 * (self.high - self.low),
            2.0 * math.pi / self.period,
        ]

    kernel = staticmethod(sinusoid)

    def evaluate(self, t):
        c, a, w = (
            0.5 * (self.low + self.high),
            0.5 * (self.high - self.low),
            2.0 * math.pi / self.period,
        )
        cos, sin = np.cos(w * t), np.sin(w * t)
        return c - a * cos, a * w * sin, a * w * w * cos


class SumOfSinusoids(Trajectory):
    """Sum of equal-amplitude cosines ``-sum_i cos(2 pi t / T_i)``, scaled to span
    [``low``, ``high``].

    Paper 002's multi-period trajectories: ``periods=(4, 6)`` (two-period, Table II) and
    ``(2, 4, 6)`` (triple periodic, Table III). Every term starts at its minimum, so
    q_d(0) = ``low`` with zero velocity; the maximum of the sum is found numerically over one common
    period.
    """

    def __init__(self, low: float, high: float, periods: Sequence[float]):
        self.low, self.high = finite("low", low), finite("high", high)
        if self.high <= self.low:
            raise ParameterError("high", high, f"> low ({low})")
        self.periods = tuple(positive(f"periods[{i}]", p) for i, p in enumerate(periods))
        if not self.periods:
            raise ParameterError("periods", periods, "one or more periods")
        self._w = np.array([2.0 * math.pi / p for p in self.periods])
        t = np.linspace(0.0, _common_period(self.periods), 200_001)
        s = -np.cos(np.outer(t, self._w)).sum(axis=1)
        smin, smax = -float(len(self.periods)), float(s.max())
        self._scale = (self.high - self.low) / (smax - smin)
        self._offset = self.low - self._scale * smin
        self.p = [self._offset, self._scale, float(len(self.periods)), *self._w.tolist()]

    kernel = staticmethod(sum_of_sinusoids)

    def evaluate(self, t):
        wt = np.outer(np.asarray(t, dtype=float), self._w)
        c, s = np.cos(wt), np.sin(wt)
        k = self._scale
        return (
            self._offset - k * c.sum(axis=1),
            k * (s * self._w).sum(axis=1),
            k * (c * self._w**2).sum(axis=1),
        )


class Steps(Trajectory):
    """Piecewise-constant set points: ``values[i]`` (rad) from ``times[i]`` (s) on; derivatives
    0."""

    def __init__(self, times: Sequence[float], values: Sequence[float]):
        if len(times) != len(values) or not times:
            raise ParameterError("times", times, "as many switch times as values, at least one")
        self.times = np.array([finite(f"times[{i}]", t) for i, t in enumerate(times)])
        if np.any(np.diff(self.times) <= 0):
            raise ParameterError("times", times, "strictly increasing")
        self.values = np.array([finite(f"values[{i}]", v) for i, v in enumerate(values)])
        self.p = [float(len(self.times)), *self.times.tolist(), *self.values.tolist()]

    kernel = staticmethod(steps)

    def evaluate(self, t):
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, None)
        zero = np.zeros_like(np.asarray(t, dtype=float))
        return self.values[i], zero, zero


def _common_period(periods: Sequence[float]) -> float:
    """Least common multiple of the periods, given to 1 ms (at most 600 s)."""
    lcm = 1
    for m in (round(p * 1000) for p in periods):
        lcm = lcm * m // math.gcd(lcm, m)
    return min(lcm / 1000.0, 600.0)
