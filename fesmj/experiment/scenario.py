"""Scenarios: a paper's protocol as a plan of trials plus a report.

A :class:`Scenario` has two functions: ``plan(options) -> list of jobs`` (each a
:class:`~fesmj.experiment.trial.TrialSpec`, a :class:`~fesmj.experiment.trial.Chain`, or a
:class:`Task` for protocols whose later trials depend on fits of earlier ones) and
``report(results, options) -> Report`` (the printed tables and the ``summary`` rows;
:mod:`fesmj.experiment.report`). :meth:`Scenario.run` runs the jobs through an executor (each worker
saves its records), prints the tables and writes, in the run's own folder
``OUT/<scenario>/<run-id>/`` (:mod:`fesmj.experiment.runs`; ``OUT/<scenario>/latest`` names the
newest), ``metrics.json`` (strict JSON: the ``run`` (id, controllers, participants, duration,
seed), ``summary`` row -> metric -> number, and every trial's metrics) and ``tables.txt``. What
a run is asked to do is a :class:`~fesmj.experiment.options.RunOptions`.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from fesmj.engine.output_files import folder_lock, point_latest
from fesmj.errors import ParameterError, TrialsFailedError, UnknownNameError
from fesmj.experiment.estimate import remaining_text
from fesmj.experiment.evaluate_protocols import Protocol
from fesmj.experiment.executors import loop_environment, make_executor
from fesmj.experiment.failures import FailFast, Failures, remove_leftovers
from fesmj.experiment.notices import quiet_repeats
from fesmj.experiment.options import RunOptions, controller_list
from fesmj.experiment.report import Report, ScenarioResult, writable_folder, write_outputs
from fesmj.experiment.runner import Runner, execute, remove_unfinished, resolve_rerun
from fesmj.experiment.runs import new_run_folder, run_id
from fesmj.experiment.trial import Chain, TrialResult, TrialSpec, seed_matters
from fesmj.interrupts import check as check_signals
from fesmj.interrupts import interrupt_of

log = logging.getLogger("fesmj")


@dataclass(frozen=True)
class Task:
    """A job that is not one spec: ``fn(item, runner)`` (module-level, picklable) runs ``n_trials``
    trials with ``runner(spec) -> TrialResult`` (which saves each record) and returns its
    results."""

    fn: Callable[[Any, Callable[[TrialSpec], TrialResult]], list[TrialResult]]
    item: Any
    n_trials: int = 1


Job = TrialSpec | Chain | Task


@dataclass
class Scenario:
    """A paper protocol. ``controllers``: the controllers its table compares (``compare=True``: all
    of them run unless ``--controller`` picks one); ``participants``: who can run it (empty: a
    single fixed participant), ``default_participants`` who runs by default; ``regression``: the
    option sets pinned by ``tests/golden/scenarios.json`` (default: each controller);
    ``evaluation``: how ``fesmj evaluate`` scores a user's controller on it (None: it does not)."""

    name: str
    summary: str
    paper: str
    controllers: tuple[str, ...]
    default_controller: str
    plan: Callable[[RunOptions], list[Job]]
    report: Callable[[dict[str, dict[str, Any]], RunOptions], Report]
    participants: tuple[str, ...] = ()
    default_participants: tuple[str, ...] | None = None
    compare: bool = False
    default_duration: float | None = None
    regression: tuple[dict[str, Any], ...] | None = None
    open_to_registered: bool = False
    #: ``(seconds, what needs them)``: a ``--duration`` no longer than ``seconds`` is said to
    #: leave ``what`` out (a metric's window, the protocol's shortest run) before anything runs.
    duration_needs: tuple[tuple[float, str], ...] = ()
    evaluation: Protocol | None = None

    def trial_count(self, options: RunOptions) -> int:
        """How many trials a run with ``options`` has (a task counts the trials it runs)."""
        return sum(_count(job) for job in self.jobs(options))

    def duration_notices(self, options: RunOptions) -> list[str]:
        """What a ``--duration`` shorter than the protocol needs leaves out, one line each."""
        if options.duration is None:
            return []
        return [
            f"{self.name}: --duration {options.duration:g} s is no longer than the {seconds:g} s "
            f"{what}"
            for seconds, what in self.duration_needs
            if options.duration <= seconds
        ]

    def controller_names(self, options: RunOptions) -> tuple[str, ...]:
        """The controllers a run with ``options`` runs, each on the same participants and
        protocol: ``--controller`` if given (one name, or several, ``rise,pd``: each one of
        ``controllers``, or with ``open_to_registered`` any registered controller that follows a
        reference), else the default one, or all of them for a comparison."""
        if options.controller is None:
            return self.controllers if self.compare else (self.default_controller,)
        from fesmj.experiment import registry

        allowed = list(self.controllers) + (
            [
                c
                for c, f in registry.table("controller").items()
                if c not in self.controllers and registry.takes_reference(f)
            ]
            if self.open_to_registered
            else []
        )
        names = controller_list(options.controller)
        for name in names:
            if name not in allowed:
                raise UnknownNameError(
                    f"controller for scenario '{self.name}'",
                    name,
                    self.controllers,
                    note=(
                        "or a controller you registered (fesmj.register) that follows a reference"
                        if self.open_to_registered
                        else ""
                    ),
                )
        return names

    def controller_name(self, options: RunOptions) -> str:
        names = self.controller_names(options)
        return names[0] if len(names) == 1 else self.default_controller

    def participant_names(self, options: RunOptions) -> tuple[str, ...]:
        if options.participants is None:
            return (
                self.default_participants
                if self.default_participants is not None
                else self.participants
            )
        if not self.participants:  # a protocol of one fixed participant
            raise ParameterError(
                "--participant",
                list(options.participants),
                f"none: scenario '{self.name}' runs its own participant ({self.summary})",
            )
        unknown = [p for p in options.participants if p not in self.participants]
        if unknown:
            raise UnknownNameError(
                f"participant for scenario '{self.name}'", unknown[0], self.participants
            )
        if len(set(options.participants)) != len(options.participants):
            raise ParameterError(
                "--participant", list(options.participants), "each participant once"
            )
        return tuple(options.participants)

    def duration(self, options: RunOptions) -> float:
        if options.duration is None:
            if self.default_duration is None:
                raise ParameterError(
                    "duration",
                    None,
                    f"a duration in seconds (scenario '{self.name}' has no default)",
                )
            return self.default_duration
        if self.default_duration is None:
            raise ParameterError(
                "duration",
                options.duration,
                f"not given: scenario '{self.name}' has fixed durations",
            )
        if not options.duration > 0 or math.isinf(options.duration):
            raise ParameterError("duration", options.duration, "> 0 seconds")
        return float(options.duration)

    def run_info(self, options: RunOptions, folder: Path) -> dict[str, Any]:
        """What ``metrics.json`` says of the run (its ``run`` entry): the ``id`` (its folder's
        name), the controllers and participants, the trials' duration (None: fixed by the
        protocol) and the seed."""
        return {
            "id": folder.name,
            "controllers": list(self.controller_names(options)),
            "participants": list(self.participant_names(options)),
            "duration_s": options.duration
            if options.duration is not None
            else self.default_duration,
            "seed": options.seed,
        }

    def regression_cases(self) -> list[tuple[str, dict[str, Any]]]:
        """(case name, RunOptions fields) pinned by ``tests/golden/scenarios.json``."""
        cases = (
            self.regression
            if self.regression is not None
            else tuple({"controller": c} for c in self.controllers)
        )
        return [
            ("+".join([case["controller"], *case.get("participants", ())]), case) for case in cases
        ]

    def jobs(self, options: RunOptions) -> list[Job]:
        """The plan with the options' ``values`` applied to every trial."""
        jobs = self.plan(options)
        if options.values:
            values = dict(options.values)
            if any(isinstance(j, Task) for j in jobs):
                raise ParameterError(
                    "--set",
                    values,
                    f"a scenario whose trials are data (scenario '{self.name}' "
                    "fits later trials from earlier ones)",
                )
            # no Task here (checked above)
            jobs = [cast("TrialSpec | Chain", j).with_values(values) for j in jobs]
        return jobs

    def run(self, options: RunOptions) -> ScenarioResult:
        """Run the plan, print the report, write ``metrics.json`` and ``tables.txt``. Interrupted
        (SIGINT, SIGTERM, Ctrl-C: :mod:`fesmj.interrupts`), it stops the executor, writes what
        finished (:func:`write_interrupted`), says so in one line and re-raises. The scenario's
        folder is held for the run (:func:`~fesmj.engine.output_files.folder_lock`): another run
        into it stops at once with :class:`~fesmj.errors.OutputLockedError`; what trials that did
        not end left there is removed at its end (:func:`.runner.remove_unfinished`)."""
        jobs = self.jobs(options)
        scenario_folder = writable_folder(options.out / self.name)
        default = run_id(self.controller_names(options), self.participant_names(options))
        folder = new_run_folder(scenario_folder, options.name, default)
        with folder_lock(folder), quiet_repeats():  # a trial's notice once, not once per trial
            try:
                result = self._run_jobs(options, jobs, folder)
                result.folder = folder
                return result
            finally:
                remove_unfinished(folder)  # a crashed worker's parts and temporaries
                if (folder / "metrics.json").is_file():  # finished, or what finished written
                    try:
                        point_latest(scenario_folder, folder.name)
                    except OSError as exc:
                        log.warning("%s: 'latest' not updated (%s)", scenario_folder, exc)

    def _run_jobs(self, options: RunOptions, jobs: list[Job], folder: Path) -> ScenarioResult:
        specs = [
            s
            for j in jobs
            for s in (j.specs if isinstance(j, Chain) else [j] if isinstance(j, TrialSpec) else [])
        ]
        if (
            options.seed
            and len(specs) == sum(_count(j) for j in jobs)
            and not any(map(seed_matters, specs))
        ):
            print(
                f"{self.name}: --seed {options.seed} changes nothing here (no measurement noise, "
                "no random initial weights: the trials are deterministic)",
                file=sys.stderr,
                flush=True,
            )
        for notice in self.duration_notices(options):
            print(notice, file=sys.stderr, flush=True)
        mode, path, why = resolve_rerun(options.rerun, options.rerun_path, folder, self.name)
        if why:
            print(
                f"{self.name}: {why}: saving the Rerun recording to {folder}/ instead of "
                "spawning a viewer",
                file=sys.stderr,
                flush=True,
            )
        n_trials = sum(_count(j) for j in jobs)
        runner = Runner(
            folder,
            self.name,
            mode,
            path,
            n_trials,
            options.progress,
            uuid.uuid4().hex,
            options.csv,
            options.figures,
            options.bind,
        )
        kind = options.executor if mode not in ("spawn", "web") else "serial"
        executor = make_executor(kind, options.workers, options.address, len(jobs))

        verbose = options.progress and len(jobs) > 1
        finished: dict[int, list] = {}
        done = _progress_line(self.name, jobs, finished, executor)
        failures = Failures(self.name, options.fail_fast, lambda i: _job_name(jobs[i], i))

        def partial(signal_name: str | None) -> dict[str, Any]:
            outputs = [finished[i] for i in sorted(finished)]
            return write_interrupted(self, options, runner, jobs, outputs, signal_name, failures)

        try:
            with loop_environment(
                options.loop
            ):  # every trial's step loop, also in worker processes
                executor.map(
                    execute,
                    [(job, runner) for job in jobs],
                    done if verbose else None,
                    finished.__setitem__,
                    failures if len(jobs) > 1 else None,
                )
                check_signals()
        except BaseException as exc:
            stop = interrupt_of(exc)
            if stop is None and not isinstance(exc, FailFast):
                raise
            written = partial(stop.name if stop else None)
            if stop is not None:
                raise
        else:
            written = partial(None) if failures else {}
        if failures:
            where = f"{runner.folder}/metrics.json"
            raise TrialsFailedError(self.name, written["failed"], written["not_started"], where)
        result = _collect(finished[i] for i in range(len(jobs)))
        report = self.report(result.metrics, options)
        result.summary, result.tables = report.summary, report.tables
        result.comparisons = report.comparisons
        info = {"run": self.run_info(options, folder)}
        write_outputs(folder, self.name, result.summary, result.metrics, report.tables, info)
        if options.figures and report.comparisons:
            from fesmj.view.figures import comparison_figure

            comparison_figure(
                report.comparisons,
                folder / "comparison.png",
                f"{self.name}: simulated beside {self.paper}",
            )
        return result


def _progress_line(name: str, jobs: Sequence[Job], finished: dict[int, list], executor):
    """The executor's progress callback: a line per finished job counting trials (as ``--help``
    counts them; a session is a job) with the time left at the pace so far."""
    start, n_trials = time.monotonic(), sum(map(_count, jobs))

    def done(i: int, n: int) -> None:
        trials = sum(_count(jobs[k]) for k in finished)
        jobs_done = f"{i}/{n} jobs, " if n != n_trials else ""
        left = remaining_text(time.monotonic() - start, trials, n_trials)
        plural = "s" if executor.workers > 1 else ""
        print(
            f"{name}: {trials}/{n_trials} trials done{left} ({jobs_done}"
            f"{executor.workers} {executor.name} worker{plural})",
            file=sys.stderr,
            flush=True,
        )

    return done


def _collect(outputs) -> ScenarioResult:
    result = ScenarioResult()
    for rows in outputs:
        for trial, metrics, rrds in rows:
            result.metrics[trial] = metrics
            result.rrd_paths += rrds
    return result


def _planned_trials(jobs: Sequence[Job]) -> list[str]:
    names: list[str] = []
    for j in jobs:
        names += (
            [s.name for s in j.specs]
            if isinstance(j, Chain)
            else ([j.name] if isinstance(j, TrialSpec) else [])
        )
    return names


def write_interrupted(
    scenario: Scenario,
    options: RunOptions,
    runner: Runner,
    jobs: Sequence[Job],
    outputs: Sequence[list],
    signal_name: str | None,
    failures: Failures | None = None,
) -> dict[str, Any]:
    """After an interruption (``signal_name``) or failed trials (``failures``): ``metrics.json``
    marked ``partial`` with every trial that finished (those of finished jobs, and the complete
    records this run saved inside unfinished chains and tasks), the trials that stopped half-way
    (their records are marked partial), those that failed (trial -> cause; what a lost worker left
    in their folders removed) and those never started; the report's summary where it can be made
    from what finished; after a signal, one line on stderr. Returns what it marked."""
    result = _collect(outputs)
    unfinished: list[str] = []
    for path in sorted(runner.folder.glob("*/record.json")):
        try:
            info = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        meta = info.get("meta", {})
        if meta.get("run") != runner.run_id:
            continue
        if meta.get("partial"):
            unfinished.append(path.parent.name)
        else:
            result.metrics.setdefault(path.parent.name, info.get("metrics", {}))
    failed = _failed_trials(jobs, failures, result.metrics)
    for name in failed:
        remove_leftovers(runner.folder / name)
    unfinished = [t for t in unfinished if t not in failed]
    try:
        report = scenario.report(result.metrics, options)
    except Exception:  # a report needs trials that did not finish: keep the trials' metrics alone
        report = Report()
    planned = _planned_trials(jobs)
    not_started = [
        t for t in planned if t not in result.metrics and t not in unfinished and t not in failed
    ]
    marks: dict[str, Any] = {"partial": True}
    if signal_name is not None:
        marks["interrupted_by"] = signal_name
    marks |= {"unfinished": unfinished, "not_started": not_started, "failed": failed}
    marks["run"] = scenario.run_info(options, runner.folder)
    write_outputs(
        runner.folder, scenario.name, report.summary, result.metrics, report.tables, marks
    )
    if signal_name is not None:
        total = max(runner.n_trials, len(result.metrics) + len(unfinished) + len(failed))
        stopped = (
            f", {len(unfinished)} stopped part-way (records marked partial)" if unfinished else ""
        )
        print(
            f"{scenario.name}: interrupted by {signal_name}: {len(result.metrics)} of {total} "
            f"trials finished{stopped}; records and metrics.json in {runner.folder}/",
            file=sys.stderr,
            flush=True,
        )
    return marks


def _failed_trials(
    jobs: Sequence[Job], failures: Failures | None, finished: dict[str, Any]
) -> dict[str, str]:
    """Trial -> cause: for each failed job, its first trial that did not finish (the rest of a
    chain's trials are not run)."""
    failed: dict[str, str] = {}
    for i, why in (failures.causes if failures else {}).items():
        names = [t for t in _planned_trials([jobs[i]]) if t not in finished] or [f"job {i}"]
        failed[names[0]] = why
    return failed


def _job_name(job: Job, i: int) -> str:
    names = _planned_trials([job])
    return f"trial {names[0]}" if len(names) == 1 else f"job {i} ({', '.join(names) or 'a task'})"


def _count(job: Job) -> int:
    return (
        len(job.specs) if isinstance(job, Chain) else (job.n_trials if isinstance(job, Task) else 1)
    )
