"""Running and saving a scenario's trials: where the Rerun recording goes, the progress bars, and
the worker-side :class:`Runner` that runs one trial, streams its record to its folder, saves it and
draws its figure ``figure.png`` (picklable, so process-pool and Ray workers use it as they are)."""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fesmj.engine.output_files import TEMPORARY, real_folder, remove_leftovers
from fesmj.errors import OutputWriteError
from fesmj.experiment.trial import Chain, TrialResult, TrialSpec, run_chain, run_trial
from fesmj.interrupts import deferred, interrupt_of
from fesmj.view.viewer import display_problem

log = logging.getLogger("fesmj")


def resolve_rerun(
    mode: str, path: Path | None, folder: Path, scenario: str
) -> tuple[str, Path | None, str | None]:
    """``(mode, path, why)``: ``auto`` spawns a viewer when a display is usable, else saves an
    ``.rrd`` into ``folder`` (``why`` says why it did not spawn); ``save`` without a path saves
    to ``folder/<scenario>.rrd``."""
    why = None
    if mode == "auto":
        why = display_problem()
        mode = "save" if why else "spawn"
    if mode == "save" and path is None:
        path = folder / f"{scenario}.rrd"
    return mode, path, why


@dataclass(frozen=True)
class Runner:
    """Runs one trial the way a scenario does: a Rerun sink as asked (a viewer that cannot open
    falls back to saving an ``.rrd``), a progress bar, the record streamed to ``folder/<trial>/``
    and saved there before any viewer is flushed (also what was recorded before a failure, marked
    partial, before it re-raises), then the trial's figure (``spec.tags["plots"]``, else
    :func:`fesmj.view.figures.default_plots`)."""

    folder: Path
    scenario: str
    rerun: str
    rrd: Path | None
    n_trials: int
    progress: bool
    run_id: str = ""
    csv: bool | None = False  # record.csv too (RunOptions.csv)
    figures: bool = True
    bind: str = "127.0.0.1"

    def rrd_path(self, trial: str) -> Path:
        base = self.rrd or self.folder / f"{self.scenario}.rrd"
        return base if self.n_trials == 1 else base.with_name(f"{base.stem}-{trial}{base.suffix}")

    def sinks(self, trial: str, title: str, tags: Mapping[str, Any] | None = None) -> list[Any]:
        """The trial's Rerun sink (none for ``--rerun none``), with the levels its ``tags`` know
        before it runs (:func:`fesmj.view.plot_groups.levels_of`)."""
        if self.rerun == "none":
            return []
        from fesmj.view.plot_groups import levels_of
        from fesmj.view.rerun_sink import RerunSink

        path = self.rrd_path(trial)
        return [
            RerunSink(
                self.rerun,
                path if self.rerun == "save" else None,
                app_id=f"fesmj-{self.scenario}",
                title=title,
                recording_id=f"{self.scenario}-{trial}",
                fallback=path,
                bind=self.bind,
                levels=levels_of(tags or {}),
            )
        ]

    def __call__(self, spec: TrialSpec) -> TrialResult:
        title = spec.tags.get("title", spec.rig.replace("_", " "))
        folder = real_folder(self.folder / spec.name)  # never through a link planted there
        remove_leftovers(folder, TEMPORARY, ".record.*.parquet")  # of a run that died (we hold it)
        sinks = self.sinks(spec.name, title, spec.tags)
        bar = (
            ProgressBar(f"{self.scenario}/{spec.name}", spec.duration)
            if self.progress and spec.duration > 2.0
            else None
        )
        try:
            result = run_trial(
                spec,
                sinks=sinks,
                progress=bar,
                persist=lambda record: self.save(record, folder),
                record_to=folder / ".record",
            )
        finally:
            if bar:
                bar.done()
        result.rrd_paths = [s.saved for s in sinks if s.saved]
        if self.figures:
            self.draw_figure(spec, result.record, folder)
        return result

    def draw_figure(self, spec: TrialSpec, record, folder: Path) -> None:
        """The trial's figure ``folder/figure.png`` (``spec.tags["plots"]``, else
        :func:`fesmj.view.figures.default_plots`), drawn where the trial ran (a worker process
        draws its own trials' figures, as many at once as there are workers). A figure that cannot
        be drawn is a warning, not a failed trial: the record is saved already and its metrics
        stand; an interruption still stops the trial."""
        from fesmj.view.figures import default_plots, trial_figure

        try:
            plots = spec.tags.get("plots") or default_plots(record)
            if plots:
                trial_figure(record, plots, folder / "figure.png", f"{self.scenario}: {spec.name}")
        except Exception as exc:
            if interrupt_of(exc) is not None:
                raise
            log.warning(
                "%s: its figure was not drawn (%s: %s); its record and metrics are saved",
                folder,
                type(exc).__name__,
                exc,
            )

    def save(self, record, folder: Path) -> None:
        """Save ``record`` to ``folder`` (a signal meanwhile takes effect once it is saved). A
        partial record (the trial failed) that cannot be written either (the disk is still full)
        is removed with a warning: the trial's own error is the one raised."""
        record.meta["run"] = self.run_id
        with deferred():
            try:
                record.save(folder, csv=self.csv)
            except OutputWriteError as exc:
                if not record.meta.get("partial"):
                    raise
                log.warning("%s: its partial record could not be saved either (%s)", folder, exc)


def remove_unfinished(folder: Path) -> list[Path]:
    """Remove what trials stopped half-way by a crash (a worker killed, a process ended) left in
    the scenario folder ``folder``: temporary files, streamed parts, and a record's data without
    its ``record.json`` (no record: it was never completed). For the end of a run, which holds the
    folder (:func:`~fesmj.engine.output_files.folder_lock`): nobody else writes there. Returns the
    paths removed (with a warning naming them)."""
    found = remove_leftovers(folder)
    for trial in sorted(folder.iterdir()):
        if trial.is_dir() and not trial.is_symlink():
            found += remove_leftovers(trial, TEMPORARY, ".record.*.parquet")
            if not (trial / "record.json").exists():
                found += remove_leftovers(trial, "record.parquet", "record.csv")
    if found:
        log.warning(
            "%s: removed what trials that did not end left: %s",
            folder,
            ", ".join(str(p.relative_to(folder)) for p in found),
        )
    return found


def execute(job_and_runner: tuple[Any, Runner]) -> list[tuple[str, dict[str, Any], list[Path]]]:
    """Worker side of :meth:`fesmj.experiment.scenario.Scenario.run`: run a job (a spec, a chain or
    a task), save its records, return ``(trial, metrics, rrd paths)`` per trial."""
    job, runner = job_and_runner
    if isinstance(job, TrialSpec):
        results = [runner(job)]
    elif isinstance(job, Chain):
        results = run_chain(job, runner)
    else:
        results = job.fn(job.item, runner)
    return [(r.spec.name, r.metrics, getattr(r, "rrd_paths", [])) for r in results]


class ProgressBar:
    """A one-line progress bar on stderr (redrawn in place on a terminal, every 10 % otherwise)."""

    def __init__(self, label: str, seconds: float, width: int = 30):
        self.label, self.seconds, self.width = label, seconds, width
        self.tty = sys.stderr.isatty()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        pct = int(100 * fraction)
        if pct == self._last or (not self.tty and pct // 10 == self._last // 10):
            return
        self._last = pct
        filled = int(self.width * fraction)
        line = (
            f"{self.label:28s} [{'#' * filled}{'.' * (self.width - filled)}] {pct:3d}% "
            f"of {self.seconds:g} s"
        )
        print(
            ("\r" if self.tty else "") + line,
            end="" if self.tty else "\n",
            file=sys.stderr,
            flush=True,
        )

    def done(self) -> None:
        if self.tty:
            print(file=sys.stderr)
