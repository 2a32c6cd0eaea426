"""A fit's progress while it runs (:func:`fesmj.fit.calibrate.calibrate`): one line after every
batch of evaluations (points run in one executor call) with the evaluation count, the best cost so
far, the time elapsed and an estimate of what is left, and the best point handed to ``on_best`` as
soon as it improves (``fesmj calibrate`` writes it as a partial result, so an interrupted or killed
fit keeps what it found). The best point is the best of every point run, the finite-difference ones
included, so a fit stopped by its limit can end at a point of higher cost than one it ran.

**The estimate** is an upper bound: the points the optimisers may still run at most, times the mean
wall time per point so far. At most, least squares (``max_evaluations`` = scipy's ``max_nfev``
residual calls) runs ``max_evaluations x (1 + n)`` points for ``n`` parameters (each step: one new
point and a forward-difference Jacobian of ``n`` points), plus ``n`` for the Jacobian of the
uncertainty at the end; differential evolution runs ``popsize x n x (generations + 1)`` more first.
A fit that converges stops earlier; the line says "at most".
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import IO, Any

import numpy as np

from fesmj.fit.result import CalibrationResult, FitParameter

PENALTY = 1e3  #: residual put in place of a non-finite simulated value during a fit


def point_budget(n: int, method: str, max_evaluations: int, popsize: int, generations: int) -> int:
    """The most points a fit of ``n`` parameters runs (module docstring), the start included."""
    lsq = max_evaluations * (1 + n) + n + 1
    return lsq + (popsize * n * (generations + 1) if method == "global" else 0)


class FitProgress:
    """Tracks the best point of a fit and reports it. ``budget``: :func:`point_budget`;
    ``on_best(z, simulated, cost)`` is called whenever the best cost improves;
    ``stream``: where the progress lines go (None: no lines); ``clock``: seconds
    (``time.monotonic``)."""

    def __init__(
        self,
        budget: int,
        on_best: Callable[[np.ndarray, np.ndarray, float], None] | None = None,
        stream: IO[str] | None = sys.stderr,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.budget, self.on_best, self.stream, self.clock = budget, on_best, stream, clock
        self.started = clock()
        self.best_cost = float("inf")
        self.best: tuple[np.ndarray, np.ndarray] | None = None
        self.evaluations = 0
        self.start_cost = float("nan")  # the first point's: the fit's start

    def points(self, results: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """New points ``(z, simulated, residuals)`` just evaluated (one executor call)."""
        improved = False
        for z, sim, r in results:
            self.evaluations += 1
            cost = 0.5 * float(np.sum(np.where(np.isfinite(r), r, PENALTY) ** 2))
            if self.evaluations == 1:
                self.start_cost = cost
            if cost < self.best_cost:
                self.best_cost, self.best, improved = cost, (z.copy(), sim.copy()), True
        if improved and self.on_best is not None and self.best is not None:
            self.on_best(self.best[0], self.best[1], self.best_cost)
        if self.stream is not None:
            print(self.line(), file=self.stream, flush=True)

    def line(self) -> str:
        """``calibrate: 12 evaluations, best cost 0.0123, 34 s elapsed, at most about 1 min 40 s
        left (up to 88 more evaluations)``."""
        elapsed = self.clock() - self.started
        left = max(self.budget - self.evaluations, 0)
        per_point = elapsed / self.evaluations if self.evaluations else 0.0
        return (
            f"calibrate: {self.evaluations} evaluations, best cost {self.best_cost:.6g}, "
            f"{duration(elapsed)} elapsed, at most about {duration(per_point * left)} left "
            f"(up to {left} more evaluations)"
        )


def duration(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"1 h 02 min"``."""
    s = round(max(seconds, 0.0))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def partial_result(
    parameters: list[FitParameter],
    start: Sequence[float],
    values: Sequence[float],
    problem: Any,
    simulated: np.ndarray,
    progress: FitProgress,
    trials: int,
    method: str,
) -> CalibrationResult:
    """The best point so far (its ``values`` and ``simulated`` values of ``problem``, a
    :class:`~fesmj.fit.problems.MetricProblem` or :class:`~fesmj.fit.problems.RecordProblem`) as a
    :class:`CalibrationResult` marked ``partial`` (no standard errors: the Jacobian at the end of a
    fit gives them)."""
    return CalibrationResult(
        parameters=parameters,
        start=[float(v) for v in start],
        values=[float(v) for v in values],
        se=[None] * len(parameters),
        covariance=None,
        correlation=None,
        uncertainty="not computed: the fit has not finished (partial result)",
        cost=progress.best_cost,
        start_cost=progress.start_cost,
        residuals=problem.rows(simulated),
        m=len(problem.residuals(simulated)),
        evaluations=progress.evaluations,
        trials=trials,
        method=method,
        message=f"partial: the best of {progress.evaluations} evaluations so far",
        success=False,
        bound_hit=[""] * len(parameters),
        partial=True,
    )
