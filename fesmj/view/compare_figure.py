"""The chart of ``fesmj compare`` (:mod:`fesmj.experiment.compare`): runs of one scenario side by
side in the papers' style, one panel per quantity, grouped bars per row (one per arm, i.e. a run's
controller) and the paper's value beside them, labelled for what it is: ``paper (mean +/- SD)``
with its SD as an error bar, ``paper (median)`` for a median, ``paper`` for a value given alone."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.view.figures import paper_label, pyplot, save_png

MAX_PANELS = 12  #: quantities drawn at most (the rest are in compare.md and compare.json)
COLOURS = ("#4c72b0", "#55a868", "#c44e52", "#8172b2", "#937860", "#da8bc3", "#8c8c8c")
PAPER_COLOUR = "#dd8452"


def _panels(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str, list[dict[str, Any]]]]:
    """(quantity, chart title, rows) per panel, in order of first appearance."""
    panels: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        panels.setdefault((row["quantity"], row["chart"]), []).append(row)
    return [(q, t, r) for (q, t), r in panels.items()][:MAX_PANELS]


def comparison_chart(
    rows: Sequence[dict[str, Any]], arms: Sequence[str], path: Path, title: str
) -> Path | None:
    """Draw :func:`~fesmj.experiment.compare.paper_rows` ``rows`` (``arms``: the bars' labels)
    to ``path`` (PNG, written atomically); None when there is nothing to draw."""
    panels = _panels(rows)
    if not panels:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.9 * len(panels) + 0.8), squeeze=False)
    for ax, (quantity, chart, panel) in zip(axes[:, 0], panels, strict=True):
        labels = [r["row"] for r in panel]
        x = np.arange(len(labels))
        n = len(arms) + 1
        width = 0.8 / n
        for i, arm in enumerate(arms):
            values = [np.nan if r["values"][i] is None else r["values"][i] for r in panel]
            ax.bar(x + (i - (n - 1) / 2) * width, values, width, label=arm, color=COLOURS[i % 7])
        paper = [np.nan if r["paper"] is None else r["paper"] for r in panel]
        sd = [np.nan if r["paper_sd"] is None else r["paper_sd"] for r in panel]
        has_sd = any(s == s for s in sd)
        statistic = panel[0]["statistic"]
        ax.bar(
            x + (n - 1) / 2 * width,
            paper,
            width,
            yerr=sd if has_sd else None,
            capsize=3,
            label=paper_label(statistic, has_sd),
            color=PAPER_COLOUR,
        )
        crowded = sum(len(lab) + 2 for lab in labels) > 90
        ax.set_xticks(
            x,
            labels,
            rotation=30 if crowded else 0,
            ha="right" if crowded else "center",
            fontsize=8,
        )
        ax.set_ylabel(quantity, fontsize=8)
        ax.set_title(chart, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.4 / fig.get_figheight()))
    return save_png(plt, fig, path)
