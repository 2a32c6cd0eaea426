"""Calibration: fit chosen parameters of a virtual participant, within bounds, so that a protocol
reproduces target metrics (a published table) or a recorded signal (a lab's trial), and write a
participant file in which every value says where it comes from.

    fesmj calibrate arm-emd-identification --participant S1 \\
        --fit participant.muscles.biceps.emd=0.03:0.15 \\
        --target S1/biceps/single/measured_emd_ms=118 --out out/cal
    fesmj calibrate leg-tracking --participant subject1-rl --duration 5 \\
        --fit participant.muscles.quadriceps.max_force=600:1600 --record lab.csv \\
        --signal joint/knee_joint/angle

**Parameters** (:class:`FitParameter`) are addressed as ``fesmj sweep --set`` addresses them,
``participant.<dotted path>`` (:meth:`fesmj.experiment.trial.TrialSpec.with_values`, an override of
the participant file), each with bounds ``lower < upper`` and a start (default: the participant's
value, which must lie inside the bounds).

**Targets.** Either metrics (:class:`MetricTarget`, ``ROW/METRIC=VALUE[+-SD]``): ``ROW`` is a row of
the scenario's ``summary`` (``metrics.json``, row -> metric -> number) or the name of one of its
trials (the trial's own metrics); when every target names a trial, only those trials run. Or a
record (:class:`RecordTarget`): a CSV or Parquet file with a ``time`` column (s), one stimulation
column per stimulator channel (``stim/<channel>/command``, else ``stim/<channel>``, else
``<channel>``, in the stimulator's units) and the compared signal columns, named as fesmj's records
name them (``joint/knee_joint/angle``, rad; ``joint/knee_joint/actuator_torque``, N m). The protocol
is the scenario's first trial for the participant (rig, stimulator, spec edits, measurements,
events, initial state) with its controllers replaced by an open-loop replay of the recorded
stimulation (zero-order hold between samples, :class:`fesmj.parts.schedules.Trains`) for the
record's duration; the simulated signal is interpolated at the record's times.

**Residuals and cost.** ``r_i = (simulated_i - target_i) / sd_i`` (``sd`` in the target's units,
default 1), cost ``C = 1/2 sum r_i^2``. The optimiser works on the normalised parameters
``z = (x - lower) / (upper - lower)`` in [0, 1].

**Optimisers.**

* ``lsq`` (default): ``scipy.optimize.least_squares``, trust-region reflective (bounded), with a
  forward-difference Jacobian whose ``n`` columns (step ``diff_step`` of each bound width, mirrored
  at an upper bound) are evaluated in one executor call, i.e. in parallel. Use it when the residuals
  are smooth functions of the parameters: a recorded signal, RMS errors, strengths, rates.
* ``global``: ``scipy.optimize.differential_evolution`` (``updating="deferred"``; each generation's
  population is one executor call) and then ``lsq`` from its best point. Use it when the cost is
  rough or has several minima: metrics that are quantised (an EMD read from the first encoder count
  moves in steps of the physics step and of the pulse period), thresholds, events that appear or
  vanish, or when the start may be far from the solution. It costs ``popsize x n`` trials per
  generation.

**Uncertainty** (:func:`uncertainty`): at the solution, with the Jacobian ``J`` of the residuals
with respect to the parameters (in their units), ``m`` residuals and ``n`` parameters,
``s^2 = RSS / (m - n)`` and ``cov = s^2 (J^T J)^-1``, standard errors ``sqrt(diag(cov))`` and
correlations ``cov_ij / (se_i se_j)``. It is undefined when ``m <= n`` (as many targets as
parameters fit them exactly: no residual degrees of freedom) or when ``J`` is rank-deficient (a
parameter that does not change any residual at the solution, e.g. a quantised metric inside one
step), and unreliable when ``J`` (normalised) is ill-conditioned (condition number above
:data:`ILL_CONDITIONED`: strongly correlated parameters); the result says which. A parameter at a
bound has no meaningful SE (flagged). The SEs assume independent residuals of equal variance: a
recorded signal sampled faster than its noise decorrelates understates them.

**Output** (:func:`write_participant`, :func:`write_calibration`): the participant file with the
fitted values written in place (comments kept) and a ``[provenance]`` table giving every muscle and
joint value its provenance (:data:`fesmj.participant.PROVENANCE_KINDS`): ``calibrated`` for the
fitted ones (targets, residual, SE, command), else the input file's own entry or, failing that, one
read from its comment on the value (:func:`~fesmj.fit.files.derived_provenance`); and
``calibration.json`` (strict JSON: values, start, bounds, SEs, covariance, correlations, residuals,
cost, evaluations, method, command). Modules: this one (the fit, the uncertainty, a scenario's
calibration), :mod:`fesmj.fit.result` (what is fitted and what a fit gives),
:mod:`fesmj.fit.problems` (targets, records, replay, residuals computed in the executor's workers),
:mod:`fesmj.fit.files` (tables and files); the public names are importable from :mod:`fesmj.fit`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from fesmj.errors import CalibrationError, ParameterError
from fesmj.experiment.executors import loop_environment
from fesmj.experiment.notices import quiet_repeats
from fesmj.experiment.trial import Chain, TrialSpec
from fesmj.fit.problems import (
    MetricProblem,
    MetricTarget,
    RecordProblem,
    is_number,
    load_record,
    stimulator_channels,
)
from fesmj.fit.progress import PENALTY, FitProgress, partial_result, point_budget
from fesmj.fit.result import CalibrationResult, FitParameter
from fesmj.participant import load_participant

METHODS = ("lsq", "global")
#: Condition number of the normalised Jacobian above which the SEs are called unreliable.
ILL_CONDITIONED = 1e6
#: Relative singular value below which the Jacobian counts as rank-deficient.
RANK_TOL = 1e-10
DIFF_STEP = 0.01  #: default finite-difference step, a fraction of each parameter's bound width
MAX_EVALUATIONS = (
    40  #: default limit of least-squares steps: each is 1 + n protocol runs (n fitted values)
)


# ---------------------------------------------------------------- what is fitted, to what

# ---------------------------------------------------------------- the fit


class _Evaluator:
    """Residual vectors at normalised points ``z``, many points in one executor call, cached."""

    def __init__(self, problem, parameters: Sequence[FitParameter], executor, progress=None):
        self.problem, self.parameters, self.executor = problem, list(parameters), executor
        self.progress: FitProgress | None = progress
        self.lower = np.array([p.lower for p in parameters])
        self.width = np.array([p.upper - p.lower for p in parameters])
        self.cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.evaluations = self.trials = 0
        self.penalised = 0

    def x(self, z: np.ndarray) -> np.ndarray:
        return self.lower + np.clip(z, 0.0, 1.0) * self.width

    def values(self, z: np.ndarray) -> dict[str, float]:
        return {p.address: float(v) for p, v in zip(self.parameters, self.x(z), strict=True)}

    def batch(self, zs: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(simulated, residuals) at each point; new points are run in one executor call."""
        zs = [np.asarray(z, float) for z in zs]
        todo = [
            z for z in dict((z.tobytes(), z) for z in zs).values() if z.tobytes() not in self.cache
        ]
        if todo:
            items, owner = [], []
            for k, z in enumerate(todo):
                for item in self.problem.items(self.values(z)):
                    items.append(item)
                    owner.append(k)
            outputs = self.executor.map(self.problem.worker, items)
            self.trials += len(items)
            self.evaluations += len(todo)
            for k, z in enumerate(todo):
                sim = self.problem.simulated(
                    [o for o, w in zip(outputs, owner, strict=True) if w == k]
                )
                self.cache[z.tobytes()] = (sim, self.problem.residuals(sim))
            if self.progress is not None:
                self.progress.points([(z, *self.cache[z.tobytes()]) for z in todo])
        return [self.cache[z.tobytes()] for z in zs]

    def residuals(self, z: np.ndarray) -> np.ndarray:
        r = self.batch([z])[0][1]
        if not np.all(np.isfinite(r)):
            self.penalised += 1
            r = np.where(np.isfinite(r), r, PENALTY)
        return r

    def jacobian(self, z: np.ndarray, step: float) -> np.ndarray:
        """Forward differences in z (step mirrored where z + step > 1), all columns in one call."""
        z = np.asarray(z, float)
        points, steps = [], []
        for j in range(len(z)):
            h = step if z[j] + step <= 1.0 else -step
            zj = z.copy()
            zj[j] += h
            points.append(zj)
            steps.append(h)
        out = self.batch([z, *points])
        f0 = self._finite(out[0][1])
        return np.column_stack(
            [(self._finite(o[1]) - f0) / h for o, h in zip(out[1:], steps, strict=True)]
        )

    @staticmethod
    def _finite(r: np.ndarray) -> np.ndarray:
        return np.where(np.isfinite(r), r, PENALTY)


def uncertainty(
    jacobian: np.ndarray, residuals: np.ndarray, width: np.ndarray | None = None
) -> tuple[np.ndarray | None, str]:
    """``(cov, status)`` of the parameters from the Jacobian of the residuals with respect to them
    (their units) at the solution: ``cov = s^2 (J^T J)^-1``, ``s^2 = RSS / (m - n)``. ``cov`` is
    None when undefined (``m <= n``, or ``J`` rank-deficient); ``status`` says why, or that ``J`` is
    ill-conditioned (condition number of ``J`` scaled by the bound widths ``width`` above
    :data:`ILL_CONDITIONED`), or ``"ok"``."""
    J = np.asarray(jacobian, float)
    m, n = J.shape
    if m <= n:
        return (
            None,
            f"undefined: m = {m} residuals <= n = {n} parameters (no residual degrees of freedom)",
        )
    scaled = J * (np.asarray(width, float) if width is not None else 1.0)
    sv = np.linalg.svd(scaled, compute_uv=False)
    if sv[0] == 0.0 or sv[-1] <= RANK_TOL * sv[0]:
        flat = [j for j in range(n) if not np.any(scaled[:, j])]
        which = (
            f" (no residual changes with parameter {', '.join(str(j) for j in flat)})"
            if flat
            else ""
        )
        return None, (
            "undefined: the Jacobian is rank-deficient at the solution"
            + which
            + ": a flat or quantised cost there; try a larger --diff-step or --method global"
        )
    rss = float(np.sum(np.asarray(residuals, float) ** 2))
    s2 = rss / (m - n)
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    cov = s2 * (Vt.T / S**2) @ Vt
    cond = float(sv[0] / sv[-1])
    if cond > ILL_CONDITIONED:
        return (
            cov,
            f"ill-conditioned: cond(J) = {cond:.3g} > {ILL_CONDITIONED:g}; SEs unreliable "
            "(strongly correlated parameters)",
        )
    return cov, "ok"


def calibrate(
    problem,
    parameters: Sequence[FitParameter],
    start: Sequence[float],
    executor=None,
    method: str = "lsq",
    diff_step: float = DIFF_STEP,
    max_evaluations: int = MAX_EVALUATIONS,
    seed: int = 0,
    popsize: int = 6,
    generations: int = 10,
    on_best: Callable[[CalibrationResult], None] | None = None,
    progress: IO[str] | None = None,
) -> CalibrationResult:
    """Fit ``parameters`` (starting at ``start``, their units) so that ``problem``'s residuals
    (:class:`MetricProblem`, :class:`RecordProblem`) are least squares; see the module docstring for
    the methods and the uncertainty. ``executor``: :func:`fesmj.experiment.executors.make_executor`
    (default serial). ``global``: ``popsize`` and ``generations`` of differential evolution
    first. ``progress``: where a line goes after every batch of points (:mod:`fesmj.fit.progress`);
    ``on_best``: called with the best point so far as a partial result whenever it improves."""
    from fesmj.experiment.executors import SerialExecutor

    parameters = _checked(parameters, start, method, diff_step, max_evaluations)

    def best(z: np.ndarray, sim: np.ndarray, cost: float) -> None:
        x = list(ev.x(z))
        if on_best is not None:
            on_best(partial_result(parameters, start, x, problem, sim, tracker, ev.trials, method))

    budget = point_budget(len(parameters), method, max_evaluations, popsize, generations)
    tracker = FitProgress(budget, best, progress)
    ev = _Evaluator(problem, parameters, executor or SerialExecutor(), tracker)
    z0 = (np.array(start, float) - ev.lower) / ev.width
    sim0, r0 = ev.batch([z0])[0]
    rows0 = problem.rows(sim0)
    bad = [
        row["target"]
        for row, v in zip(rows0, np.array_split(sim0, len(rows0)), strict=True)
        if not np.all(np.isfinite(v))
    ]
    if bad:
        raise CalibrationError(
            f"the simulated value of {', '.join(bad)} is not a number at the start "
            f"{ev.values(z0)}: the protocol did not produce it (choose another start or target)"
        )
    z, message, success = _search(
        ev, z0, method, diff_step, max_evaluations, seed, popsize, generations
    )
    sim, r = ev.batch([z])[0]
    cov, status = uncertainty(ev.jacobian(z, diff_step) / ev.width, r, ev.width)
    se: list[float | None] = [None] * len(parameters)
    corr = None
    if cov is not None:
        d = np.sqrt(np.maximum(np.diag(cov), 0.0))
        se = [float(v) for v in d]
        with np.errstate(divide="ignore", invalid="ignore"):
            corr = [
                [float(v) if np.isfinite(v) else None for v in row] for row in cov / np.outer(d, d)
            ]
    bound_hit = ["lower" if zi <= 1e-6 else "upper" if zi >= 1.0 - 1e-6 else "" for zi in z]
    warnings = [
        f"{p.address} ended at its {b} bound: the target may need a value outside "
        f"[{p.lower:g}, {p.upper:g}]; its SE is not meaningful"
        for p, b in zip(parameters, bound_hit, strict=True)
        if b
    ]
    if ev.penalised:
        warnings.append(
            f"{ev.penalised} residual evaluations had non-finite values (replaced by {PENALTY:g})"
        )
    if status != "ok":
        warnings.append(f"uncertainty {status}")
    return CalibrationResult(
        parameters=parameters,
        start=[float(v) for v in start],
        values=[float(v) for v in ev.x(z)],
        se=se,
        covariance=cov.tolist() if cov is not None else None,
        correlation=corr,
        uncertainty=status,
        cost=0.5 * float(np.sum(r**2)),
        start_cost=0.5 * float(np.sum(r0**2)),
        residuals=problem.rows(sim),
        m=len(r),
        evaluations=ev.evaluations,
        trials=ev.trials,
        method=method,
        message=message,
        success=success,
        bound_hit=bound_hit,
        warnings=warnings,
    )


def _checked(parameters, start, method, diff_step, max_evaluations) -> list[FitParameter]:
    if method not in METHODS:
        raise ParameterError("--method", method, " | ".join(METHODS))
    if not 0.0 < diff_step <= 0.5:
        raise ParameterError("--diff-step", diff_step, "a fraction of each bound width in (0, 0.5]")
    if (
        isinstance(max_evaluations, bool)
        or not isinstance(max_evaluations, int)
        or max_evaluations < 1
    ):
        raise ParameterError("--max-evaluations", max_evaluations, "an integer >= 1")
    parameters = list(parameters)
    if not parameters:
        raise ParameterError("--fit", [], "one or more ADDRESS=LOWER:UPPER parameters")
    if len({p.address for p in parameters}) != len(parameters):
        raise ParameterError("--fit", [p.address for p in parameters], "each parameter once")
    if len(start) != len(parameters):
        raise ParameterError("start", list(start), f"{len(parameters)} values, one per parameter")
    for p, v in zip(parameters, start, strict=True):
        if not p.lower <= v <= p.upper:
            raise ParameterError(
                f"--fit {p.address} start", v, f"inside its bounds [{p.lower:g}, {p.upper:g}]"
            )
    return parameters


def _search(
    ev: _Evaluator,
    z0: np.ndarray,
    method: str,
    diff_step: float,
    max_evaluations: int,
    seed: int,
    popsize: int,
    generations: int,
) -> tuple[np.ndarray, str, bool]:
    """The optimisers on the normalised parameters: ``(z, message, success)``."""
    from scipy.optimize import differential_evolution, least_squares

    z, message = z0, ""
    if method == "global":

        def population(_func, points):  # one executor call per generation (scipy's ``workers`` map)
            return [
                0.5 * float(np.sum(np.where(np.isfinite(r), r, PENALTY) ** 2))
                for _, r in ev.batch(list(points))
            ]

        de = differential_evolution(
            _never,
            [(0.0, 1.0)] * len(z0),
            x0=z0,
            workers=population,
            updating="deferred",
            polish=False,
            maxiter=generations,
            popsize=popsize,
            seed=seed,
            tol=1e-6,
        )
        z = np.clip(de.x, 0.0, 1.0)
        message = f"differential evolution: {de.message} ({de.nfev} points); then "
    before = ev.evaluations
    res = least_squares(
        ev.residuals,
        z,
        jac=lambda zz: ev.jacobian(zz, diff_step),
        bounds=(0.0, 1.0),
        method="trf",
        x_scale=1.0,
        max_nfev=max_evaluations,
        xtol=1e-8,
        ftol=1e-10,
        gtol=1e-10,
    )
    message += (
        f"least squares (trust-region reflective): {res.message} ({ev.evaluations - before} points)"
    )
    return np.clip(res.x, 0.0, 1.0), message, bool(res.success)


def _never(z: np.ndarray) -> float:
    """The cost differential evolution is given; never called: its ``workers`` map computes the
    costs."""
    raise AssertionError("the population is evaluated by the executor map")


# ---------------------------------------------------------------- from a scenario


def start_values(template: TrialSpec, parameters: Sequence[FitParameter]) -> list[float]:
    """Each parameter's start: its own ``start``, else the participant's value (with the trial's
    overrides). An address that names no number of the participant fails with its name."""
    participant = load_participant(template.rig, template.participant)
    if template.overrides:
        participant = participant.with_overrides(template.overrides)
    out = []
    for p in parameters:
        if p.path.split(".")[0] not in ("muscles", "joints"):
            raise ParameterError(
                "--fit",
                p.address,
                "participant.muscles.<...> or participant.joints.<...> (the participant's "
                "physical values; papers' tables, gains and estimates are not fitted)",
            )
        value = participant.value(p.path)
        if not is_number(value):
            raise ParameterError(
                f"--fit {p.address}", value, "the path of a number in the participant file"
            )
        participant.with_overrides({p.path: float(value)})  # the path is one an override can set
        out.append(float(p.start if p.start is not None else value))
        if not p.lower <= out[-1] <= p.upper:
            raise ParameterError(
                f"--fit {p.address} start",
                out[-1],
                f"inside its bounds [{p.lower:g}, {p.upper:g}] "
                "(the participant's value unless @START is given)",
            )
    return out


def scenario_jobs(scenario, options) -> tuple[list[Any], TrialSpec]:
    """The scenario's jobs for ``options`` and the first trial spec among them (the template)."""
    jobs = scenario.jobs(options)
    for j in jobs:
        if isinstance(j, TrialSpec):
            return jobs, j
        if isinstance(j, Chain):
            return jobs, j.specs[0]
    raise ParameterError(
        "scenario", scenario.name, "a scenario whose plan has trial specs (this one only has tasks)"
    )


def calibrate_scenario(
    scenario,
    options,
    parameters: Sequence[FitParameter],
    targets: Sequence[MetricTarget] = (),
    record: str | Path | None = None,
    signals: Sequence[str] = (),
    record_sd: float = 1.0,
    executor=None,
    **fit,
) -> tuple[CalibrationResult, TrialSpec]:
    """Calibrate ``parameters`` of the participant of ``scenario`` run with ``options`` (one
    participant) to metric ``targets`` or to a ``record`` file's ``signals`` (see the module
    docstring); returns the result and the template trial (its rig and participant)."""
    if bool(targets) == bool(record):
        raise ParameterError(
            "--target / --record",
            "both" if targets else "neither",
            "either metric targets (--target) or a record file (--record with --signal)",
        )
    who = scenario.participant_names(options)
    if len(who) > 1:
        raise ParameterError(
            "--participant", None, f"one of {', '.join(who)} (the participant calibrated)"
        )
    jobs, template = scenario_jobs(scenario, options)
    start = start_values(template, parameters)
    if record:
        if not signals:
            raise ParameterError(
                "--signal", [], "one or more record columns to compare, e.g. joint/knee_joint/angle"
            )
        problem: RecordProblem | MetricProblem = RecordProblem(
            template, load_record(record, stimulator_channels(template), signals, record_sd)
        )
    else:
        problem = MetricProblem(jobs, targets, scenario.report, options)
    with (
        loop_environment(options.loop),
        quiet_repeats(),
    ):  # --loop reaches every evaluation, warnings once
        result = calibrate(problem, parameters, start, executor, **fit)
    result.scenario, result.rig, result.participant = (
        scenario.name,
        template.rig,
        template.participant,
    )
    return result, template
