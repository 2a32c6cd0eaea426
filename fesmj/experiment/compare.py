"""Runs of one scenario side by side (``fesmj compare RUN [RUN ...]``).

Each run read back (:mod:`fesmj.experiment.runs`) gives one *arm* per controller it ran (a run of
``--controller rise,pd`` gives two). The comparison holds:

* **beside the paper**: the scenario's own charts (its report rebuilt from each run's trials, one
  arm at a time: :class:`~fesmj.experiment.report.Comparison`), matched by quantity and row across
  arms, each arm's value beside the paper's (mean and SD, or median, as the scenario says);
* **every summary metric**: the ``summary`` rows aligned across arms (a row key without its
  controller, e.g. ``subject3-rl/rise`` -> ``subject3-rl``);
* a sweep's folder (``sweep.csv``) gives one arm per combination of its ``--set`` values;
* **paired statistics over participants**, each later arm against the first, per metric, where
  the design allows (the same participants in both, at least two): the paired t-test
  (``scipy.stats.ttest_rel``, as ``arm-tracking``) and the exact Wilcoxon signed-rank test
  (``scipy.stats.wilcoxon(method="exact")``, as the leg fatigue scenarios) on the per-participant
  differences. The virtual participants are deterministic: a p-value says how consistent the
  direction of the difference is across participants, not that a population effect was measured.

Written as ``compare.md``, ``compare.png`` (:mod:`fesmj.view.compare_figure`) and ``compare.json``
(strict JSON). Runs of different scenarios raise :class:`~fesmj.errors.MixedScenariosError`.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fesmj.errors import MixedScenariosError, ParameterError, RunNotFoundError
from fesmj.experiment.options import RunOptions
from fesmj.experiment.report import Comparison
from fesmj.experiment.runs import Run, load_run, runs_in

MIN_PAIRED = 2  #: participants a paired test needs at least
SWEEP_TABLE = "sweep.csv"  #: what ``fesmj sweep`` writes (:mod:`fesmj.experiment.sweep`)


@dataclass
class Arm:
    """One column of a comparison: a run and one controller it ran (``label``: the controller,
    with ``#<run number>`` when another arm has the same controller)."""

    run: Run
    controller: str
    label: str = ""
    charts: list[Comparison] = field(default_factory=list)


@dataclass
class RunComparison:
    """What :func:`compare_runs` finds: the ``scenario``, its ``runs`` and ``arms``, the charts
    beside the paper (``paper_rows``: quantity, row, statistic, one value per arm, the paper's
    value and SD), every aligned summary metric (``metric_rows``: row, metric, one value per arm)
    and the ``paired`` tests."""

    scenario: str
    runs: list[Run]
    arms: list[Arm]
    paper_rows: list[dict[str, Any]] = field(default_factory=list)
    metric_rows: list[dict[str, Any]] = field(default_factory=list)
    paired: list[dict[str, Any]] = field(default_factory=list)


def gather_runs(paths: Sequence[Path]) -> list[Run]:
    """Every run the ``paths`` hold (:func:`~fesmj.experiment.runs.runs_in`: a scenario folder
    gives all its runs), each once, all of one scenario (else a
    :class:`~fesmj.errors.MixedScenariosError` naming both)."""
    if not paths:
        raise ParameterError("RUN", [], "one or more run folders or scenario folders")
    runs: list[Run] = []
    seen: set[Path] = set()
    for path in paths:
        if (Path(path) / SWEEP_TABLE).is_file():
            runs += sweep_runs(Path(path))
            continue
        for folder in runs_in(Path(path)):
            if folder.resolve() not in seen:
                seen.add(folder.resolve())
                runs.append(load_run(folder))
    for run in runs[1:]:
        if run.scenario != runs[0].scenario:
            raise MixedScenariosError(runs[0].scenario, runs[0].folder, run.scenario, run.folder)
    return runs


def _value(text: str) -> Any:
    """A sweep table's cell: a number where it is one, None where empty, else the text."""
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def sweep_runs(folder: Path) -> list[Run]:
    """A sweep's folder (``sweep.csv``: a row per trial, its participant, the ``--set`` values and
    its metrics) as one run per combination of values, labelled ``rise.ks=10``: its trials, a
    summary row per participant (``<participant>/<label>``) and their mean (``<label>``)."""
    with (folder / SWEEP_TABLE).open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise RunNotFoundError(folder, f"{SWEEP_TABLE} has no rows")
    names = list(rows[0])
    settings = [c for c in names if "." in c and c not in ("scenario", "participant", "trial")]
    metrics = names[names.index("trial") + 1 :] if "trial" in names else []
    groups: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        label = ",".join(f"{c}={row[c]}" for c in settings) or "sweep"
        groups.setdefault(label, []).append(row)
    scenarios = sorted({row.get("scenario", "") for row in rows})
    if len(scenarios) != 1:
        raise RunNotFoundError(folder, f"{SWEEP_TABLE} mixes scenarios {scenarios}")
    runs = []
    for label, group in groups.items():
        trials = {r["trial"]: {m: _value(r[m]) for m in metrics} for r in group}
        summary = {f"{r['participant']}/{label}": trials[r["trial"]] for r in group}
        summary[label] = {m: _mean([v[m] for v in summary.values()]) for m in metrics}
        who = list(dict.fromkeys(r["participant"] for r in group))
        info = {"run": {"controllers": [label], "participants": who, "sweep": True}}
        runs.append(Run(folder, scenarios[0], summary, trials, info))
    return runs


def _mean(values: list[Any]) -> float | None:
    numbers = [v for v in values if isinstance(v, float) and math.isfinite(v)]
    return sum(numbers) / len(numbers) if numbers else None


def _scenario(name: str):
    from fesmj.experiment import registry

    return registry.table("scenario").get(name)


def run_controllers(run: Run, scenario) -> list[str]:
    """The controllers ``run`` ran: its ``metrics.json``'s ``run`` entry, or (a run of the layout
    before it was written) every registered controller that names a summary row's part."""
    info = run.info.get("run") or {}
    if info.get("controllers"):
        return list(info["controllers"])
    from fesmj.experiment import registry

    known = set(registry.table("controller")) | set(getattr(scenario, "controllers", ()))
    found = [p for row in run.summary for p in row.split("/") if p in known]
    return list(dict.fromkeys(found)) or ["?"]


def run_participants(run: Run, scenario) -> list[str]:
    """The participants ``run`` ran (its ``run`` entry, else the scenario's participants named in
    its summary rows)."""
    info = run.info.get("run") or {}
    if info.get("participants") is not None:
        return list(info["participants"])
    known = set(getattr(scenario, "participants", ()))
    return list(dict.fromkeys(p for row in run.summary for p in row.split("/") if p in known))


def _arm_options(run: Run, controllers: Sequence[str], participants: Sequence[str]) -> RunOptions:
    info = run.info.get("run") or {}
    return RunOptions(  # a sweep's arm is a setting of the scenario's own controller
        controller=None if info.get("sweep") else ",".join(controllers),
        participants=tuple(participants) or None,
        duration=info.get("duration_s"),
        seed=int(info.get("seed", 0)),
        progress=False,
        figures=False,
    )


def _charts(scenario, run: Run, arms: list[Arm], participants: list[str]) -> None:
    """Each arm's charts beside the paper: the scenario's report rebuilt from the run's trials
    for that controller alone (its printed tables swallowed); if that report needs the run's
    other controllers, the whole run's, each chart given to the arm its title names."""
    if scenario is None:
        return
    quiet = contextlib.redirect_stdout(io.StringIO())
    for arm in arms:
        try:
            with quiet:
                options = _arm_options(run, [arm.controller], participants)
                arm.charts = scenario.report(run.trials, options).comparisons
        except Exception:
            arm.charts = []
    if any(a.charts for a in arms):
        return
    try:
        with quiet:
            options = _arm_options(run, [a.controller for a in arms], participants)
            charts = scenario.report(run.trials, options).comparisons
    except Exception:
        return
    for chart in charts:
        named = [a for a in arms if a.controller.upper() in chart.title.upper()]
        if named:
            max(named, key=lambda a: len(a.controller)).charts.append(chart)


def _chart_key(chart: Comparison, controller: str) -> tuple[str, str]:
    """(quantity, title without the arm's controller leading it, ``RISE, two-period ...`` ->
    ``two-period ...``): what matches one chart across arms (a controller named later, e.g. the
    paper's, stays)."""
    title = re.sub(rf"^\s*{re.escape(controller.upper())}\b[,:]?\s*", "", chart.title)
    return chart.metric, title


def paper_rows(arms: list[Arm]) -> list[dict[str, Any]]:
    """The charts matched across arms: per quantity and row label, each arm's value (None where it
    has none) and the paper's value and SD (the first arm's that gives one)."""
    rows: dict[tuple[str, str, str], dict[str, Any]] = {}
    for i, arm in enumerate(arms):
        for chart in arm.charts:
            quantity, title = _chart_key(chart, arm.controller)
            for r in chart.rows:
                label, value, paper, sd = (*r, None, None)[:4]
                key = (quantity, title, label)
                row = rows.setdefault(
                    key,
                    {
                        "quantity": quantity,
                        "chart": title,
                        "row": label,
                        "statistic": getattr(chart, "statistic", "mean"),
                        "values": [None] * len(arms),
                        "paper": None,
                        "paper_sd": None,
                    },
                )
                row["values"][i] = _number(value)
                if row["paper"] is None and paper is not None:
                    row["paper"], row["paper_sd"] = _number(paper), _number(sd)
    return list(rows.values())


def _number(v: Any) -> float | None:
    """A finite float, or None (strict JSON has no NaN)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def _aligned(run: Run, controller: str, controllers: list[str]) -> dict[str, dict[str, Any]]:
    """``run``'s summary rows of ``controller`` keyed without it (``subject3-rl/rise`` ->
    ``subject3-rl``; the controller's own row -> ``all``); a run of one controller keeps rows
    that name none."""
    out: dict[str, dict[str, Any]] = {}
    for key, values in run.summary.items():
        parts = key.split("/")
        if controller in parts:
            rest = "/".join(p for p in parts if p != controller) or "all"
        elif len(controllers) == 1 and not set(parts) & set(controllers):
            rest = key
        else:
            continue
        out[rest] = values
    return out


def metric_rows(arms: list[Arm], aligned: list[dict[str, dict[str, Any]]]) -> list[dict]:
    """Every (row, metric) any arm has, with one value per arm (None where it has none)."""
    rows: dict[tuple[str, str], list[float | None]] = {}
    for i, table in enumerate(aligned):
        for row, values in table.items():
            for metric, value in values.items():
                rows.setdefault((row, metric), [None] * len(arms))[i] = _number(value)
    return [{"row": r, "metric": m, "values": v} for (r, m), v in rows.items()]


def paired_tests(
    arms: list[Arm], aligned: list[dict[str, dict[str, Any]]], participants: list[list[str]]
) -> list[dict[str, Any]]:
    """Each later arm against the first, per metric of the rows named by one participant alone:
    the paired t-test and the exact Wilcoxon signed-rank test over the participants both ran (at
    least :data:`MIN_PAIRED` with finite values); the difference is later minus first."""
    from scipy.stats import ttest_rel, wilcoxon

    out = []
    for j in range(1, len(arms)):
        common = [p for p in participants[0] if p in participants[j]]
        if len(common) < MIN_PAIRED:
            out.append(
                {
                    "arms": [arms[0].label, arms[j].label],
                    "n": len(common),
                    "note": f"no paired test: {len(common)} participant(s) in common "
                    f"(it needs >= {MIN_PAIRED})",
                }
            )
            continue
        metrics = sorted({m for p in common for m in aligned[0].get(p, {})})
        for metric in metrics:
            a = [_number(aligned[0].get(p, {}).get(metric)) for p in common]
            b = [_number(aligned[j].get(p, {}).get(metric)) for p in common]
            pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
            if len(pairs) < MIN_PAIRED:
                continue
            d = [y - x for x, y in pairs]
            row: dict[str, Any] = {
                "arms": [arms[0].label, arms[j].label],
                "metric": metric,
                "n": len(pairs),
                "mean_difference": sum(d) / len(d),
            }
            if any(v != 0.0 for v in d):
                t = ttest_rel([y for _, y in pairs], [x for x, _ in pairs])
                w = wilcoxon(d, method="exact")
                row |= {
                    "t": _number(float(t.statistic)),
                    "p_t": _number(float(t.pvalue)),
                    "W": _number(float(w.statistic)),
                    "p_wilcoxon": _number(float(w.pvalue)),
                }
            out.append(row)
    return out


def compare_runs(paths: Sequence[Path]) -> RunComparison:
    """The runs at ``paths`` (:func:`gather_runs`) side by side: their arms, the charts beside the
    paper, the aligned summary metrics and the paired tests."""
    runs = gather_runs(paths)
    scenario = _scenario(runs[0].scenario)
    arms: list[Arm] = []
    participants: list[list[str]] = []
    for run in runs:
        controllers = run_controllers(run, scenario)
        who = run_participants(run, scenario)
        run_arms = [Arm(run, c) for c in controllers]
        _charts(scenario, run, run_arms, who)
        arms += run_arms
        participants += [who] * len(run_arms)
    if not arms:
        raise RunNotFoundError(paths[0], "no controller's results in it")
    names = [a.controller for a in arms]
    for arm in arms:
        number = runs.index(arm.run) + 1
        unique = names.count(arm.controller) == 1
        arm.label = arm.controller if unique else f"{arm.controller} #{number}"
    aligned = [_aligned(a.run, a.controller, run_controllers(a.run, scenario)) for a in arms]
    result = RunComparison(runs[0].scenario, runs, arms)
    result.paper_rows = paper_rows(arms)
    result.metric_rows = metric_rows(arms, aligned)
    result.paired = paired_tests(arms, aligned, participants)
    return result
