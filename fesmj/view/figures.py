"""Paper-style figures (PNG, matplotlib): a trial's signals over time, and a scenario's simulated
table beside the published one.

* :func:`trial_figure`: one panel per entry of a spec's ``tags["plots"]``, e.g.
  ``{"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"],
  "unit": "deg"}`` (``unit`` "deg" plots rad in degrees, "deg/s" rad/s in degrees per second;
  anything else is the axis label as it is), or by default :func:`default_plots`: desired and
  measured angles, the error, the stimulation, the fatigue, like the tracking figures of the papers.
* :func:`comparison_figure`: the scenario report's :class:`~fesmj.experiment.report.Comparison`
  charts, simulated values as bars beside the paper's mean with its SD as an error bar.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.engine.record import atomic
from fesmj.view.plot_groups import display_unit, signal_group

MAX_POINTS = 20_000  #: samples drawn per line at most (a longer record is drawn every n-th sample)
SCALES = {
    "deg": 180.0 / math.pi,
    "deg/s": 180.0 / math.pi,
}  #: display unit -> factor from the SI value


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    return plt


def _finish(plt, fig, path: Path, title: str) -> Path:
    """Title the figure (above its panels), save it atomically as PNG and close it."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.35 / fig.get_figheight()) if title else None)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic(path) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return path


def default_plots(record) -> list[dict[str, Any]]:
    """The panels of a paper's tracking figure found in ``record`` (its ``meta["units"]`` and
    ``meta["plot_groups"]``, :mod:`fesmj.view.plot_groups`): the tracking group (q_d and the angle
    it follows, deg; or what a controller puts there, such as cadences), the errors, the delivered
    stimulation (the stimulator's units), the muscles' fatigue when it changes, motor commands."""
    columns, units, groups = (
        list(record.columns),
        record.meta.get("units", {}),
        record.meta.get("plot_groups", {}),
    )
    group = {c: signal_group(c, groups, units.get(c, "")) for c in columns}

    def panel(title: str, cols: list[str]) -> dict[str, Any]:
        shown = {display_unit(units.get(c, ""))[0] for c in cols}
        return {"title": title, "columns": cols, "unit": shown.pop() if len(shown) == 1 else ""}

    tracking = [c for c in columns if group[c] == "tracking"]
    errors = [c for c in columns if group[c] == "error"]
    stim = [c for c in columns if c.startswith("stim/") and c.endswith("/delivered")]
    fatigue = [
        c
        for c in columns
        if c.startswith("muscle/")
        and c.endswith("/fatigue")
        and np.ptp(np.asarray(record[c])) > 1e-6
    ]
    motors = [c for c in columns if c.startswith("motor/")]
    return [
        panel(title, cols)
        for title, cols in (
            ("tracking", tracking),
            ("error", errors),
            ("stimulation", stim),
            ("fatigue", fatigue),
            ("motor command", motors),
        )
        if cols
    ]


def trial_figure(record, plots: Sequence[Mapping[str, Any]], path: Path, title: str = "") -> Path:
    """The panels ``plots`` (module docstring) of ``record`` over time, stacked, in one PNG (at most
    :data:`MAX_POINTS` samples per line)."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        len(plots), 1, figsize=(9, 2.3 * len(plots) + 0.6), sharex=True, squeeze=False
    )
    step = max(1, record.n_rows() // MAX_POINTS)
    t = np.asarray(record.time)[::step]
    for ax, plot in zip(axes[:, 0], plots, strict=True):
        unit = plot.get("unit", "")
        scale = SCALES.get(unit, 1.0)
        for column in plot["columns"]:
            if column in record.columns:
                ax.plot(
                    t,
                    np.asarray(record[column])[::step] * scale,
                    lw=1.0,
                    label=column.split("/", 1)[-1],
                )
        ax.set_ylabel(f"{plot.get('title', '')} ({unit})" if unit else plot.get("title", ""))
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.6)
    axes[-1, 0].set_xlabel("time (s)")
    return _finish(plt, fig, path, title)


def comparison_figure(comparisons: Sequence[Any], path: Path, title: str = "") -> Path:
    """Every comparison as a bar chart: simulated beside the paper's mean +/- SD (one panel
    each)."""
    plt = _pyplot()
    n = len(comparisons)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.8 * n + 0.6), squeeze=False)
    for ax, c in zip(axes[:, 0], comparisons, strict=True):
        labels = [r[0] for r in c.rows]
        x = np.arange(len(labels))
        sim = [np.nan if r[1] is None else float(r[1]) for r in c.rows]
        paper = [np.nan if r[2] is None else float(r[2]) for r in c.rows]
        sd = [
            np.nan if len(r) < 4 or r[3] is None else float(r[3]) for r in c.rows
        ]  # no bar where none
        ax.bar(x - 0.2, sim, 0.4, label="simulated", color="#4c72b0")
        ax.bar(x + 0.2, paper, 0.4, yerr=sd, capsize=3, label="paper (mean, SD)", color="#dd8452")
        crowded = sum(len(lab) + 2 for lab in labels) > 90  # more text than fits under the axis
        ax.set_xticks(
            x,
            labels,
            rotation=30 if crowded else 0,
            ha="right" if crowded else "center",
            fontsize=8,
        )
        ax.set_ylabel(c.metric)
        ax.set_title(c.title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    return _finish(plt, fig, path, title)
