"""``fesmj calibrate`` from its parsed arguments: the checks that need more than one argument, the
fit (:func:`fesmj.fit.calibrate.calibrate_scenario`) and the files it writes."""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import replace
from pathlib import Path

from fesmj.errors import ParameterError
from fesmj.experiment.executors import make_executor
from fesmj.experiment.report import writable_folder
from fesmj.experiment.scenario import RunOptions, Scenario
from fesmj.fit.calibrate import calibrate_scenario, scenario_jobs
from fesmj.fit.files import participant_file, print_result, write_calibration, write_participant
from fesmj.fit.problems import MetricTarget
from fesmj.fit.result import CalibrationResult, FitParameter
from fesmj.interrupts import Interrupted, deferred


def calibrate_command(scenario: Scenario, options: RunOptions, args: argparse.Namespace) -> int:
    """Calibrate ``scenario``'s participant as ``args`` (``fesmj calibrate``'s arguments) say, with
    the run ``options`` they give; print a progress line to stderr after every batch of points
    (:mod:`fesmj.fit.progress`) and the fit and residual tables at the end; write
    ``OUT/calibration.json`` (first: the fit is kept if the next write fails) and
    ``OUT/<participant>.toml`` whenever the best point improves (marked partial: ``"partial": true``
    and a header line) and at the end. Exit status 0; on SIGINT / SIGTERM the best point so far
    stays written and :class:`~fesmj.interrupts.Interrupted` goes on (exit 130 / 143)."""
    if not args.fit:
        raise ParameterError(
            "--fit",
            None,
            "one or more ADDRESS=LOWER:UPPER, e.g. participant.muscles.biceps.emd=0.05:0.15",
        )
    if args.participant and len(args.participant) > 1:
        raise ParameterError(
            "--participant", args.participant, "one participant (the one calibrated)"
        )
    if args.signal and not args.record:
        raise ParameterError("--signal", args.signal, "given with --record FILE")
    options = replace(options, rerun="none", figures=False, progress=False)
    scenario.participant_names(options)
    parameters = [FitParameter.parse(f) for f in args.fit]
    targets = [MetricTarget.parse(t) for t in args.target or ()]
    out = writable_folder(options.out)
    executor = make_executor(options.executor, options.workers, options.address)
    command = "fesmj " + shlex.join(args.argv)
    _, template = scenario_jobs(scenario, options)
    base = participant_file(template.rig, template.participant)
    written: list[CalibrationResult] = []

    def write(result: CalibrationResult) -> tuple[Path, Path]:
        """Both files, atomically each; a signal waits for them (they stay a matching pair)."""
        result.command, result.scenario = command, scenario.name
        result.rig, result.participant = template.rig, template.participant
        with deferred():
            path = write_calibration(result, out / "calibration.json")
            written.append(result)
            return path, write_participant(result, base, out / base.name, template.rig)

    try:
        result, _ = calibrate_scenario(
            scenario,
            options,
            parameters,
            targets,
            args.record,
            args.signal or (),
            args.record_sd,
            executor,
            method=args.method,
            diff_step=args.diff_step,
            max_evaluations=args.max_evaluations,
            seed=args.seed,
            on_best=write,
            progress=sys.stderr,
        )
    except Interrupted:
        if written:
            best = written[-1]
            print(
                f"calibrate: interrupted after {best.evaluations} evaluations; the best so far "
                f"(cost {best.cost:.6g}, partial) is in {out / 'calibration.json'} and "
                f"{out / base.name}",
                file=sys.stderr,
            )
        raise
    print_result(result)
    path, participant = write(result)
    print(f"calibration: {path}")
    print(f"participant file: {participant}")
    return 0
