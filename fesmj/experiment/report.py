"""What a scenario reports and writes: the :class:`Report` its ``report`` function returns (the
printed tables, the ``summary`` rows, the :class:`Comparison` charts beside the paper), the
:class:`ScenarioResult` a run returns, plain-text tables (:func:`print_table`), and the output
folder with its ``metrics.json`` and ``tables.txt`` (:func:`writable_folder`,
:func:`write_outputs`)."""

from __future__ import annotations

import math
import textwrap
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.engine.record import strict_json, write_atomic
from fesmj.errors import ParameterError


@dataclass
class Comparison:
    """One chart of a simulated table beside the published one (drawn by :mod:`fesmj.view.figures`).

    ``rows`` are ``(label, simulated, paper value or None, paper SD or None)``; ``metric`` is the
    quantity's metric key with its unit (``srt_s``; the axis says "successful run time (s)").
    ``statistic`` says what the values are, ``"mean"`` or ``"median"`` (whose rows give no SD), so
    the chart's legend says so.
    ``censored`` names the rows whose simulated value is only a lower bound (a time cut off by
    the trial's end counted in it): their bars are hatched and marked ``+``."""

    title: str
    metric: str
    rows: list[tuple[str, float, float | None, float | None]]
    statistic: str = "mean"
    censored: tuple[str, ...] = ()


def lower_bound(values: Sequence[float], censored: Sequence[bool], statistic: str) -> bool:
    """Whether the ``statistic`` ("mean" or "median") of ``values`` is only a lower bound, some of
    them (``censored``) being times cut off by the trial's end, whose true values are larger.

    A mean is then a lower bound as soon as one value is censored. A median of n values averages
    the sorted values at ranks (n - 1) // 2 and n // 2 (0-based; one rank when n is odd): it is a
    lower bound when a censored value can sit at one of those ranks or below (its rank, counting
    the values smaller than it, is at most n // 2), and exact when every censored value ranks above
    them, since a larger true value leaves the order below it as it is."""
    if statistic == "median":
        x = np.asarray(values, dtype=float)
        return any(
            c and int(np.sum(x < v)) <= len(x) // 2 for v, c in zip(x, censored, strict=True)
        )
    return any(censored)


@dataclass
class Report:
    """What a scenario's report gives: the printed ``tables``, the ``summary`` rows (row -> metric
    -> number, units in the names) and the ``comparisons`` charted beside the paper."""

    tables: list[str] = field(default_factory=list)
    summary: dict[str, dict[str, Any]] = field(default_factory=dict)
    comparisons: list[Comparison] = field(default_factory=list)


@dataclass
class ScenarioResult:
    """What :meth:`~fesmj.experiment.scenario.Scenario.run` returns: every trial's metrics, the
    report's ``summary``, ``tables`` and ``comparisons`` (kept so a caller such as
    :mod:`fesmj.experiment.fidelity` can read the paper's cells without re-running the report), and
    the ``.rrd`` files the run wrote and the run's ``folder``."""

    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    summary: dict[str, dict[str, Any]] = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)
    rrd_paths: list[Path] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    folder: Path | None = None  #: the run's folder, OUT/<scenario>/<run-id>/


def writable_folder(folder: Path) -> Path:
    """``folder``, created if need be; a :class:`ParameterError` on ``out`` if it cannot be
    written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{uuid.uuid4().hex}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ParameterError(
            "out",
            str(folder.parent),
            f"a folder fesmj can create and write "
            f"({exc.strerror or exc}: {exc.filename or folder})",
        ) from None
    return folder


TABLE_WIDTH = 100  #: characters a printed table fits in (wider ones are split, :func:`print_table`)


def print_table(
    title: str,
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    width: int = TABLE_WIDTH,
    labels: int | None = None,
) -> str:
    """Print (and return) a plain-text table; floats with 2 decimals, missing values as '-'. A
    table wider than ``width`` characters is split into blocks of columns that fit, each repeating
    the first ``labels`` columns (the row labels; by default the first column and the unnamed ones
    after it), the later blocks headed ``(continued)``; a longer title is wrapped."""

    def fmt(v: Any) -> str:
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "-"
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    cells = [[fmt(v) for v in row] for row in rows]
    widths = [
        max(len(h), *(len(r[i]) for r in cells if i < len(r))) if cells else len(h)
        for i, h in enumerate(header)
    ]
    if labels is None:  # the first column, and the unnamed ones after it
        labels = 1
        while labels < len(header) - 1 and not header[labels]:
            labels += 1
    lines = [
        textwrap.fill(line, width) if len(line) > width else line for line in title.split("\n")
    ]
    for n, block in enumerate(column_blocks(widths, width, labels)):
        if n:
            lines += ["", "(continued)"]
        columns = [*range(labels), *block]
        lines += [
            "  ".join(header[i].ljust(widths[i]) for i in columns),
            "  ".join("-" * widths[i] for i in columns),
        ]
        lines += [
            "  ".join(
                (r[i] if i < len(r) else "").ljust(widths[i])
                if i < labels
                else (r[i] if i < len(r) else "").rjust(widths[i])
                for i in columns
            ).rstrip()
            for r in cells
        ]
    text = "\n".join(lines)
    print(text)
    return text


def column_blocks(
    widths: Sequence[int], width: int = TABLE_WIDTH, labels: int = 1
) -> list[list[int]]:
    """The columns after the first ``labels`` (the row labels) in blocks that fit ``width``
    characters beside them, two spaces between columns; a column too wide for any block gets one
    of its own."""
    blocks: list[list[int]] = [[]]
    start = sum(widths[:labels]) + 2 * (min(labels, len(widths)) - 1)
    used = start
    for i in range(labels, len(widths)):
        if blocks[-1] and used + 2 + widths[i] > width:
            blocks.append([])
            used = start
        blocks[-1].append(i)
        used += 2 + widths[i]
    return blocks


def controller_columns(controllers: Sequence[str], participants: Sequence[str]) -> list[str]:
    """The headers of a table with one column per controller and participant (controllers
    outer): the participants' names when one controller runs, ``<CONTROLLER> <participant>``
    when several do (``--controller rise,pd``)."""
    if len(controllers) == 1:
        return list(participants)
    return [f"{c.upper()} {who}" for c in controllers for who in participants]


def write_outputs(
    folder: Path,
    scenario: str,
    summary: dict[str, dict[str, Any]],
    trials: dict[str, dict[str, Any]],
    tables: Sequence[str] = (),
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``folder/metrics.json`` (strict JSON: the scenario, its ``summary``, every trial's
    metrics and ``extra``; ``partial`` is false unless ``extra`` says otherwise) and
    ``folder/tables.txt`` (the printed tables), each atomically; return the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    content = {
        "scenario": scenario,
        "partial": False,
        **(extra or {}),
        "summary": summary,
        "trials": trials,
    }
    write_atomic(folder / "metrics.json", strict_json(content))
    write_atomic(folder / "tables.txt", "\n".join(tables) + "\n")
    return folder
