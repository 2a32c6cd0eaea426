"""Paper-style figures (PNG, matplotlib): a trial's signals over time, and a scenario's simulated
table beside the published one.

* :func:`trial_figure`: one panel per entry of a spec's ``tags["plots"]``, e.g.
  ``{"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"],
  "unit": "deg"}`` (``unit`` "deg" plots rad in degrees, "deg/s" rad/s in degrees per second;
  anything else is the axis label as it is), or by default :func:`default_plots`: desired and
  measured angles, the error, the stimulation, the fatigue, like the tracking figures of the papers.
  Legends name signals in words outside the data; the events and instants that explain a trace
  are dashed lines (:func:`trial_marks`), the levels a signal is judged against dotted ones
  (:func:`trial_levels`: a desired torque, a fatigue criterion); a trial longer than a minute gets
  a 10-s zoom beside its overview (:func:`zoom_window`); a signal denser than the figure is drawn
  as its min-max band (:func:`envelope`) where the band shows beyond its line.
* :func:`comparison_figure`: the scenario report's :class:`~fesmj.experiment.report.Comparison`
  charts, simulated values as bars beside the paper's (mean with its SD as an error bar, or
  median, as the comparison says), lower bounds hatched.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.engine.record import atomic, signals_held
from fesmj.view import trial_canvas
from fesmj.view.labels import column_labels, metric_label, metric_unit
from fesmj.view.plot_groups import display_unit, levels_of, signal_group

MAX_POINTS = 4_000  #: samples drawn as a line at most; more are drawn as min-max bands (_draw)
BUCKETS = 1_500  #: buckets of a min-max band
LINE_WIDTH = 1.0  #: points: a trial figure's signal lines
LONG_TRIAL = 60.0  #: s: a longer trial gets a zoom beside its overview
ZOOM = 10.0  #: s: the zoom's length
DPI = trial_canvas.DPI  #: pixels per inch of the PNG figures
PAD = 1.08  #: font sizes of space around and between a trial figure's panels (tight_layout's)
TITLE_BAND = 0.35  #: inches above the panels for the figure's title
SCALES = {
    "deg": 180.0 / math.pi,
    "deg/s": 180.0 / math.pi,
}  #: display unit -> factor from the SI value


def pyplot():
    """matplotlib's pyplot on the Agg backend (files only: no display needed), imported on first
    use so that a trial without figures never loads matplotlib."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(plt, fig, path: Path) -> Path:
    """Save ``fig`` to ``path`` as PNG, atomically, and close it (also when saving fails). The
    PNG is deflated by runs (zlib's ``Z_RLE``: a figure's pixels are long runs of one colour), a
    third faster than the default for a file 10-25 % larger, the same pixels.

    Signals are held while it is drawn: a signal landing inside Agg's C++ drawing comes out as
    "ValueError: Invalid bounding box" and the interruption is lost (the run went on with a failed
    trial); held, it takes effect once the figure is written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with signals_held(), atomic(path) as f:
            fig.savefig(f, format="png", dpi=DPI, pil_kwargs={"compress_type": zlib.Z_RLE})
    finally:
        plt.close(fig)
    return path


def finish(plt, fig, path: Path, title: str) -> Path:
    """Title the figure (above its panels), lay it out and :func:`save_png` it."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(
        rect=(0.0, 0.0, 1.0, 1.0 - TITLE_BAND / fig.get_figheight()) if title else None
    )
    return save_png(plt, fig, path)


def _extent(artist, renderer):
    """``artist``'s extent in pixels, None for one that draws nothing (an axis without labels)."""
    box = artist.get_tightbbox(renderer)
    return box if box is not None and box.width > 0 else None


def panel_layout(fig, axes, title: str) -> None:
    """Place a grid of panels sharing x by column and y by row (:func:`trial_figure`'s) as
    ``tight_layout`` would, :data:`PAD` font sizes around and between them, but measuring only
    what decides the margins: the y axes of the first column (tick labels and label, left; their
    overhang above and below a panel, the gaps between rows), the x axes of the last row (bottom;
    between columns), the legends of the last column (right), and the labels above the first row
    (top, with :data:`TITLE_BAND` for ``title``). ``tight_layout`` measures every axis of every
    panel, twice with a title: a trial figure took 1.2-1.3x as long
    (``benchmarks/bench_figures.py``)."""
    renderer = fig.canvas.get_renderer()
    width, height = fig.get_size_inches() * fig.dpi
    pad = PAD * fig_font_size() / 72.0 * fig.dpi
    left = right = bottom = top = 0.0
    overhang_above = overhang_below = 0.0
    for ax in axes[:, 0]:
        box = _extent(ax.yaxis, renderer)
        if box is not None:
            left = max(left, ax.bbox.x0 - box.x0)
            overhang_above = max(overhang_above, box.y1 - ax.bbox.y1)
            overhang_below = max(overhang_below, ax.bbox.y0 - box.y0)
    gap_columns = 0.0
    for col, ax in enumerate(axes[-1]):
        box = _extent(ax.xaxis, renderer)
        if box is not None:
            bottom = max(bottom, ax.bbox.y0 - box.y0)
            gap_columns += max(0.0, box.x1 - ax.bbox.x1) if col < axes.shape[1] - 1 else 0.0
            gap_columns += max(0.0, ax.bbox.x0 - box.x0) if col > 0 else 0.0
            if col == axes.shape[1] - 1:
                right = max(right, box.x1 - ax.bbox.x1)
    for ax in axes[:, -1]:
        legend = ax.get_legend()
        if legend is not None:
            right = max(right, legend.get_window_extent(renderer).x1 - ax.bbox.x1)
    for ax in axes[0]:
        for text in ax.texts:
            top = max(top, text.get_window_extent(renderer).y1 - ax.bbox.y1)
    top = max(top, overhang_above) + (TITLE_BAND * fig.dpi if title else 0.0)
    left, right, bottom, top = (max(0.0, m) + pad for m in (left, right, bottom, top))
    rows, cols = axes.shape
    gap_rows = overhang_above + overhang_below + pad
    cell_h = (height - top - bottom - gap_rows * (rows - 1)) / rows
    cell_w = (width - left - right - (gap_columns + pad) * (cols - 1)) / cols
    fig.subplots_adjust(
        left=left / width,
        right=1.0 - right / width,
        bottom=bottom / height,
        top=1.0 - top / height,
        hspace=gap_rows / cell_h,
        wspace=(gap_columns + pad) / cell_w,
    )
    if title:
        fig.suptitle(title, fontsize=10)


def fig_font_size() -> float:
    """matplotlib's default font size (points): what :data:`PAD` counts in."""
    import matplotlib

    return float(matplotlib.rcParams["font.size"])


def paper_label(statistic: str, has_sd: bool) -> str:
    """What a paper's bar is, said plainly: ``paper (median)``, ``paper (mean +/- SD)`` with its SD
    as an error bar, or ``paper`` for a value given alone."""
    if statistic == "median":
        return "paper (median)"
    return "paper (mean +/- SD)" if has_sd else "paper"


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


def _tags(record) -> Mapping[str, Any]:
    return record.meta.get("spec", {}).get("tags", {}) or {}


def measured_marks(record) -> list[tuple[float, str]]:
    """The instants a trial measured, from its ``tags["mark_metrics"]`` (``{label: [metric,
    ...]}``, the instant being the metrics' sum, e.g. ``{"tracking lost": ["onset_s", "srt_s"]}``),
    as ``(time s, label)``; one is left out when a ``<name>_censored`` metric of its own says the
    trial ended first (the instant was never reached)."""
    marks = []
    for label, names in (_tags(record).get("mark_metrics") or {}).items():
        values = [record.metrics.get(m) for m in names]
        censored = any(record.metrics.get(metric_unit(m)[0] + "_censored") for m in names)
        if not censored and all(v is not None and math.isfinite(v) for v in values):
            marks.append((float(sum(values)), str(label)))
    return marks


def trial_marks(record) -> list[tuple[float, str]]:
    """The instants that explain a trial's traces, as ``(time s, label)``: the events that fired
    (``record.events``: an added load, a disturbance), the trial's own ``tags["marks"]`` (``[[t,
    label], ...]``: a controller switched on) and what it measured (:func:`measured_marks`: a
    failure time)."""
    marks = [(float(t), str(name)) for name, t in record.events if t is not None]
    marks += [(float(t), str(label)) for t, label in _tags(record).get("marks", ())]
    marks += measured_marks(record)
    return sorted(m for m in marks if math.isfinite(m[0]))


def trial_levels(record) -> list[tuple[str, float, str]]:
    """The levels a trial's signals are judged against (:func:`fesmj.view.plot_groups.levels_of`
    of its ``tags["levels"]`` and metrics), as ``(column, value in the column's unit, label)``."""
    return levels_of(_tags(record), record.metrics)


def zoom_window(record, duration: float) -> tuple[float, float] | None:
    """The part of a long trial drawn again beside its overview: ``tags["zoom"]`` (``[t0, t1]``
    s), else for a trial longer than :data:`LONG_TRIAL` the :data:`ZOOM` seconds around the first
    measured failure (:func:`measured_marks`) or before the end; None for a short trial."""
    tags = _tags(record)
    if tags.get("zoom"):
        t0, t1 = tags["zoom"]
        return float(t0), float(t1)
    if duration <= LONG_TRIAL:
        return None
    measured = [t for t, _ in measured_marks(record)]
    end = min(measured) + 0.4 * ZOOM if measured else duration
    end = min(duration, max(end, ZOOM))
    return end - ZOOM, end


def envelope(
    t: np.ndarray, y: np.ndarray, buckets: int = BUCKETS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, minimum, mean, maximum)`` of ``y`` over ``buckets`` consecutive runs of samples of
    (nearly) equal length, every sample in one of them: what a line of ``y`` shows at a figure's
    resolution, its extremes kept."""
    starts = np.linspace(0, len(t), buckets + 1).astype(np.intp)[:-1]
    counts = np.diff(np.append(starts, len(t)))
    mean = np.add.reduceat(y, starts) / counts
    t_mid = np.add.reduceat(t, starts) / counts
    return t_mid, np.minimum.reduceat(y, starts), mean, np.maximum.reduceat(y, starts)


def _draw(ax, t: np.ndarray, y: np.ndarray, label: str, color: str) -> tuple[Any, float] | None:
    """``y`` over ``t``: a line, or for more samples than :data:`MAX_POINTS` the bucket means
    (:func:`envelope`) as a line over the band between each bucket's minimum and maximum, so that
    a signal oscillating faster than the figure resolves (a pulse-level pool's force) shows its
    envelope and its mean rather than a solid block. Returns the band and how far it reaches
    beyond its line (:func:`band_beyond_line`), None for a line alone."""
    if len(t) <= MAX_POINTS:
        ax.plot(t, y, lw=LINE_WIDTH, label=label, color=color)
        return None
    t_mid, low, mean, high = envelope(t, y)
    band = ax.fill_between(t_mid, low, high, color=color, alpha=0.25, lw=0)
    ax.plot(t_mid, mean, lw=LINE_WIDTH, label=label, color=color)
    return band, band_beyond_line(low, mean, high)


def band_beyond_line(low: np.ndarray, mean: np.ndarray, high: np.ndarray) -> float:
    """How far (in the signal's unit) a min-max band reaches beyond the line through its means at
    most: the line crosses bucket ``i``'s column between its neighbours' means, so it covers
    ``[min, max](mean[i-1], mean[i], mean[i+1])`` there (the first and last bucket, where the
    line ends, one pixel column each, are not counted). A signal smooth at the figure's resolution
    has its extremes in a bucket on that line."""
    before, inner, after = mean[:-2], mean[1:-1], mean[2:]
    top = np.maximum(np.maximum(before, inner), after)
    bottom = np.minimum(np.minimum(before, inner), after)
    beyond = np.maximum(high[1:-1] - top, bottom - low[1:-1])
    return max(float(np.max(beyond)), 0.0) if len(beyond) else 0.0


def hide_covered_bands(bands: Sequence[tuple[Any, float]]) -> None:
    """Remove the bands (:func:`_draw`) that their line covers once the panels are laid out:
    those reaching less than half the line's width beyond it (the axes' limits were set with them
    and stay)."""
    for band, beyond in bands:
        ax = band.axes
        y0, y1 = ax.get_ylim()
        pixels = beyond * ax.bbox.height / abs(y1 - y0) if y1 != y0 else 0.0
        if pixels < 0.5 * LINE_WIDTH * ax.figure.dpi / 72.0:
            band.remove()


def _spaced(marks: list[tuple[float, str]], gap: float) -> list[tuple[float, str]]:
    """The marks whose labels are written: the first of each run of marks closer than ``gap`` to
    the previous one (an impulse applied and released 0.2 s later), so labels do not overprint."""
    shown: list[tuple[float, str]] = []
    last = -math.inf
    for at, label in marks:
        if at - last >= gap:
            shown.append((at, label))
        last = at
    return shown


def _panel_unit(record, plot: Mapping[str, Any]) -> str:
    """The unit a panel shows: its own, else the one unit its columns share in the record (the
    stimulator's mA or us), "" for a dimensionless quantity."""
    unit = plot.get("unit", "")
    if not unit:
        units = record.meta.get("units", {})
        shown = {display_unit(units.get(c, ""))[0] for c in plot["columns"] if c in units}
        unit = shown.pop() if len(shown) == 1 else ""
    return {"1": "", "us": "µs"}.get(unit, unit)


def trial_figure(record, plots: Sequence[Mapping[str, Any]], path: Path, title: str = "") -> Path:
    """The panels ``plots`` (module docstring) of ``record`` over time, stacked, in one PNG: human
    legend entries (:func:`fesmj.view.labels.column_labels`) outside the data, the trial's marks
    (:func:`trial_marks`) as dashed lines, the levels (:func:`trial_levels`) as dotted ones in the
    panels of their signals, and for a long trial a zoom (:func:`zoom_window`) beside each panel's
    overview."""
    import matplotlib

    t_all = np.asarray(record.time)
    duration = float(t_all[-1]) if len(t_all) else 0.0
    zoom, marks, levels = zoom_window(record, duration), trial_marks(record), trial_levels(record)
    fig, axes = trial_canvas.grid(len(plots), zoom is not None)
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    windows = [(0.0, duration)] + ([zoom] if zoom else [])
    bands: list[tuple[Any, float]] = []
    for row, plot in enumerate(plots):
        unit = _panel_unit(record, plot)
        scale = SCALES.get(unit, 1.0)
        columns = [c for c in plot["columns"] if c in record.columns]
        labels = column_labels(columns)
        for col, (t0, t1) in enumerate(windows):
            ax = axes[row, col]
            inside = (t_all >= t0) & (t_all <= t1)
            for i, (column, label) in enumerate(zip(columns, labels, strict=True)):
                y = np.asarray(record[column])[inside] * scale
                band = _draw(ax, t_all[inside], y, label, colors[i % len(colors)])
                bands += [band] if band else []
            for at, _ in marks:
                if t0 <= at <= t1:
                    ax.axvline(at, color="0.35", lw=0.8, ls="--")
            shown = [level for level in levels if level[0] in columns]
            for j, (_column, value, label) in enumerate(shown):
                ax.axhline(value * scale, color="0.2", lw=1.0, ls=(0, (1, 1 + j)), label=label)
            ax.grid(alpha=0.3)
        name = plot.get("title", "")
        axes[row, 0].set_ylabel(f"{name} ({unit})" if unit else name)
        if zoom:
            axes[row, 0].axvspan(*zoom, color="0.85", alpha=0.5, lw=0)
        if columns:
            axes[row, -1].legend(
                loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False
            )
    for col, (t0, t1) in enumerate(windows):
        for at, label in _spaced([m for m in marks if t0 <= m[0] <= t1], 0.04 * (t1 - t0)):
            axes[0, col].annotate(
                label,
                (at, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                color="0.25",
            )
    axes[-1, 0].set_xlabel("time (s)")
    if zoom:
        axes[-1, 1].set_xlabel(f"time (s), {zoom[1] - zoom[0]:.0f} s shown")
    panel_layout(fig, axes, title)
    hide_covered_bands(bands)
    return trial_canvas.write_png(fig, path)


def comparison_figure(comparisons: Sequence[Any], path: Path, title: str = "") -> Path:
    """Every comparison as a bar chart, one panel each: simulated beside the paper's value, both
    the comparison's ``statistic`` (the legend says "mean" with the paper's SD as an error bar, or
    "median"), the axis labelled in words with its unit (:func:`fesmj.view.labels.metric_label`),
    and a censored row's simulated bar hatched and marked ``+`` (a lower bound), the legend
    outside the data."""
    plt = pyplot()
    n = len(comparisons)
    fig, axes = plt.subplots(n, 1, figsize=(10.5, 2.8 * n + 0.6), squeeze=False)
    for ax, c in zip(axes[:, 0], comparisons, strict=True):
        statistic = getattr(c, "statistic", "mean")
        censored = set(getattr(c, "censored", ()))
        labels = [r[0] for r in c.rows]
        x = np.arange(len(labels))
        sim = [np.nan if r[1] is None else float(r[1]) for r in c.rows]
        paper = [np.nan if r[2] is None else float(r[2]) for r in c.rows]
        sd = [
            np.nan if len(r) < 4 or r[3] is None else float(r[3]) for r in c.rows
        ]  # no bar where none
        bars = ax.bar(
            x - 0.2,
            sim,
            0.4,
            label="simulated" if statistic == "mean" else f"simulated ({statistic})",
            color="#4c72b0",
        )
        for bar, label in zip(bars, labels, strict=True):
            if label in censored:
                bar.set_hatch("//")
                bar.set_edgecolor("white")
                ax.annotate(
                    "+",
                    (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    ha="center",
                    va="bottom",
                    fontsize=11,
                    fontweight="bold",
                )
        label = paper_label(statistic, any(v == v for v in sd))  # (NaN: no SD)
        ax.bar(x + 0.2, paper, 0.4, yerr=sd, capsize=3, label=label, color="#dd8452")
        if censored:
            ax.bar([], [], color="#4c72b0", hatch="//", edgecolor="white", label="+: a lower bound")
        crowded = sum(len(lab) + 2 for lab in labels) > 90  # more text than fits under the axis
        ax.set_xticks(
            x,
            labels,
            rotation=30 if crowded else 0,
            ha="right" if crowded else "center",
            fontsize=8,
        )
        ax.set_ylabel(metric_label(c.metric))
        ax.set_title(c.title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return finish(plt, fig, path, title)
