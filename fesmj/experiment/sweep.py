"""Parameter sweeps: a scenario's trials over a grid of participants and parameter values.

``fesmj sweep leg-tracking --participant subject1-rl --set rise.ks=10,16.8 --executor ray`` runs,
for every participant and every combination of the ``--set`` values, the scenario's trials with
those values (:meth:`fesmj.experiment.trial.TrialSpec.with_values`), through one executor, and
writes one row per trial (its labels, parameters and metrics) to ``DIR/sweep.csv`` (and
``sweep.parquet`` when pyarrow is installed). Records are not saved: a sweep is about its table.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from fesmj.engine.record import atomic, write_atomic
from fesmj.errors import ParameterError
from fesmj.experiment.executors import loop_environment, make_executor
from fesmj.experiment.report import print_table
from fesmj.experiment.scenario import Job, RunOptions, Scenario, Task
from fesmj.experiment.trial import Chain, TrialSpec, run_chain, run_trial
from fesmj.interrupts import interrupt_of


def parse_setting(text: str) -> tuple[str, list[Any]]:
    """``"rise.ks=10,16.8"`` -> ``("rise.ks", [10.0, 16.8])`` (numbers where they parse)."""
    address, sep, values = text.partition("=")
    if not sep or not address or not values:
        raise ParameterError("--set", text, "ADDRESS=V1,V2,... (e.g. rise.ks=10,16.8)")
    out: list[Any] = []
    for v in values.split(","):
        try:
            number = float(v)
            out.append(int(number) if v.strip().lstrip("+-").isdigit() else number)
        except ValueError:
            out.append(v)
    return address, out


def grid(settings: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the settings' values (one empty combination without settings)."""
    keys = list(settings)
    return [
        dict(zip(keys, combo, strict=True))
        for combo in itertools.product(*(settings[k] for k in keys))
    ]


def _run_job(job: TrialSpec | Chain) -> list[dict[str, Any]]:
    results = run_chain(job) if isinstance(job, Chain) else [run_trial(job)]
    return [{"trial": r.spec.name, **r.metrics} for r in results]


def sweep_jobs(
    scenario: Scenario, options: RunOptions, settings: Mapping[str, Sequence[Any]]
) -> tuple[list[dict[str, Any]], list[Job]]:
    """The sweep's jobs in grid order (participants outermost, then the ``--set`` combinations, then
    the scenario's trials) and each job's labels (participant and values)."""
    labels: list[dict[str, Any]] = []
    jobs: list[Job] = []
    for who in scenario.participant_names(options) or (None,):
        for values in grid(settings):
            opts = replace(
                options,
                participants=(who,) if who else None,
                values=tuple(values.items()),
                rerun="none",
            )
            for job in scenario.jobs(opts):
                if isinstance(job, Task):
                    raise ParameterError(
                        "scenario",
                        scenario.name,
                        "a scenario whose trials are data (this one fits later trials from "
                        "earlier ones: run it with fesmj run)",
                    )
                labels.append({"participant": who or "", **values})
                jobs.append(job)
    return labels, jobs


def run_sweep(
    scenario: Scenario,
    options: RunOptions,
    settings: Mapping[str, Sequence[Any]],
    out: Path | None = None,
) -> list[dict[str, Any]]:
    """The rows of a sweep (see the module docstring), in grid order. Interrupted (SIGINT, SIGTERM:
    :mod:`fesmj.interrupts`), it writes the rows of the trials that finished to ``out`` (when
    given), says so in one line and re-raises."""
    labels, jobs = sweep_jobs(scenario, options, settings)
    executor = make_executor(options.executor, options.workers, options.address)
    finished: dict[int, list[dict[str, Any]]] = {}

    def rows() -> list[dict[str, Any]]:
        return [
            {"scenario": scenario.name, **labels[i], **trial}
            for i in sorted(finished)
            for trial in finished[i]
        ]

    def done(i: int, n: int) -> None:
        print(f"sweep {scenario.name}: {i}/{n} jobs done", file=sys.stderr, flush=True)

    try:
        with loop_environment(options.loop):  # every trial's step loop, also in worker processes
            executor.map(_run_job, jobs, done if options.progress else None, finished.__setitem__)
    except BaseException as exc:
        stop = interrupt_of(exc)
        if stop is not None and out is not None:
            paths = write_rows(rows(), out)
            print(
                f"sweep {scenario.name}: interrupted by {stop.name}: {len(finished)} of "
                f"{len(jobs)} jobs finished; their rows in {paths[0]}",
                file=sys.stderr,
                flush=True,
            )
        raise
    return rows()


def write_rows(rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``sweep.csv`` (and ``sweep.parquet`` with pyarrow) in ``folder``; returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    columns = list(dict.fromkeys(k for r in rows for k in r))
    paths = [folder / "sweep.csv"]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    for r in rows:
        writer.writerow(
            {
                k: (
                    ""
                    if r.get(k) is None or (isinstance(r.get(k), float) and math.isnan(r[k]))
                    else r.get(k)
                )
                for k in columns
            }
        )
    write_atomic(paths[0], text.getvalue())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    table = pa.table({k: [r.get(k) for r in rows] for k in columns})
    with atomic(folder / "sweep.parquet") as f:
        pq.write_table(table, f)
    return paths + [folder / "sweep.parquet"]


def print_rows(
    rows: list[dict[str, Any]], settings: Mapping[str, Sequence[Any]], metrics: int = 4
) -> str:
    """Print the sweep table: labels, parameters and the first ``metrics`` metrics of each row."""
    fixed = ["participant", "trial", *settings]
    shown = [
        k for k in dict.fromkeys(k for r in rows for k in r) if k not in fixed and k != "scenario"
    ][:metrics]
    return print_table(
        f"\nsweep: {len(rows)} trials",
        fixed + shown,
        [[r.get(k) for k in fixed + shown] for r in rows],
    )
