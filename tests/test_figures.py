"""The figures a reader looks at: legend entries and axis labels in words with their units, the
marks that explain a trace, long trials zoomed, dense signals drawn as their envelope, medians
labelled as medians and censored values as lower bounds (fesmj/view/figures.py, labels.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fesmj.engine.record import TrialRecord
from fesmj.experiment.report import Comparison, lower_bound
from fesmj.view import figures
from fesmj.view.labels import column_labels, metric_label, metric_unit


@pytest.mark.parametrize(
    ("columns", "labels"),
    [
        (["controller/rise/q_d", "sensor/knee_angle"], ["desired (rise)", "knee angle"]),
        (["stim/ch1/delivered", "stim/ch2/delivered"], ["ch1", "ch2"]),
        (
            [
                "controller/adaptive-admittance/cadence_rpm_left",
                "controller/adaptive-admittance/cadence_rpm_right",
            ],
            ["cadence left", "cadence right"],
        ),
        (["muscle/quadriceps/d1/force", "muscle/quadriceps/o13/force"], ["d1", "o13"]),
        (["controller/pd/error"], ["error (pd)"]),
    ],
)
def test_legend_entries_say_the_signal_in_words(columns, labels):
    assert column_labels(columns) == labels


@pytest.mark.parametrize(
    ("key", "label"),
    [
        ("admitted_cadence_error_sd_rpm", "admitted cadence error SD (RPM)"),
        ("srt_s", "successful run time (s)"),
        ("rms_error_deg", "RMS error (deg)"),
        ("rmse_reduction_pct", "RMSE reduction (%)"),
        ("effectiveness_Nm_per_us", "effectiveness (N m/µs)"),
        ("fatigue_index", "fatigue index"),
        ("already in words (s)", "already in words (s)"),
    ],
)
def test_axis_labels_say_the_metric_in_words_with_its_unit(key, label):
    assert metric_label(key) == label


def test_a_metric_key_splits_into_name_and_unit():
    assert metric_unit("fatigue_time_s") == ("fatigue_time", "s")
    assert metric_unit("fatigue_index") == ("fatigue_index", "")


def test_a_mean_with_a_censored_value_is_a_lower_bound():
    assert lower_bound([10.0, 20.0], [False, True], "mean")
    assert not lower_bound([10.0, 20.0], [False, False], "mean")


@pytest.mark.parametrize(
    ("values", "censored", "bound"),
    [
        ([1.0, 2.0, 3.0], [False, False, True], False),  # above the middle value: exact
        ([1.0, 2.0, 3.0], [False, True, False], True),  # the middle value itself
        ([1.0, 2.0, 3.0, 4.0], [False, False, False, True], False),  # above both middle values
        ([1.0, 2.0, 3.0, 4.0], [False, False, True, False], True),  # one of the two averaged
        ([93.7, 290.0], [False, True], True),  # two legs: the median averages both
    ],
)
def test_a_median_is_a_lower_bound_when_a_censored_value_reaches_its_ranks(values, censored, bound):
    assert lower_bound(values, censored, "median") is bound


def _record(duration: float, tags=None, events=(), metrics=None, rate=1000.0) -> TrialRecord:
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    columns = {
        "time": t,
        "controller/rise/q_d": 0.5 + 0.3 * np.sin(2 * math.pi * t / 4.0),
        "sensor/knee_angle": 0.5 + 0.3 * np.sin(2 * math.pi * (t - 0.1) / 4.0),
        "muscle/quadriceps/d1/force": 100.0 + 50.0 * np.sign(np.sin(2 * math.pi * 16.0 * t)),
    }
    meta = {
        "units": {"controller/rise/q_d": "rad", "sensor/knee_angle": "rad"},
        "spec": {"tags": tags or {}},
    }
    return TrialRecord(columns, list(events), meta, metrics or {})


def test_marks_gather_events_the_scenarios_instants_and_measured_failures():
    record = _record(
        5.0,
        tags={"marks": [[2.0, "FES on"]], "mark_metrics": {"tracking lost": ["onset_s", "srt_s"]}},
        events=[("+4.5 kg on the weight bar", 1.5)],
        metrics={"onset_s": 1.0, "srt_s": 3.0, "srt_censored": 0.0},
    )
    assert figures.trial_marks(record) == [
        (1.5, "+4.5 kg on the weight bar"),
        (2.0, "FES on"),
        (4.0, "tracking lost"),
    ]


def test_a_censored_failure_time_is_not_marked_as_if_measured():
    record = _record(
        5.0,
        tags={"mark_metrics": {"tracking lost": ["onset_s", "srt_s"]}},
        metrics={"onset_s": 1.0, "srt_s": 4.0, "srt_censored": 1.0},
    )
    assert figures.trial_marks(record) == []


def test_levels_known_before_or_measured_by_the_trial_are_drawn_in_their_signals_panel(
    tmp_path, monkeypatch
):
    """A desired torque (a number) and paper 004's fatigue criterion (80 % of the first
    contraction's torque, a metric) become dotted lines of the panel that shows the load cell; a
    missing metric leaves its level out."""
    tags = {
        "levels": {
            "desired torque": ["sensor/load_cell", 20.0],
            "80% of the first contraction": ["sensor/load_cell", "first_torque_Nm", 0.8],
            "never measured": ["sensor/load_cell", "missing_Nm", 0.5],
        }
    }
    base = _record(2.0, tags=tags, metrics={"first_torque_Nm": 15.0})
    columns = {**base.columns, "sensor/load_cell": np.linspace(0.0, 16.0, len(base.time))}
    record = TrialRecord(columns, [], base.meta, base.metrics)
    assert figures.trial_levels(record) == [
        ("sensor/load_cell", 20.0, "desired torque"),
        ("sensor/load_cell", 0.8 * 15.0, "80% of the first contraction"),
    ]
    drawn = {}
    write_png = figures.trial_canvas.write_png

    def keep(fig, path):
        drawn.update({line.get_label(): line.get_ydata()[0] for line in fig.axes[0].lines})
        return write_png(fig, path)

    monkeypatch.setattr(figures.trial_canvas, "write_png", keep)
    plots = [{"title": "knee torque", "columns": ["sensor/load_cell"], "unit": "N m"}]
    figures.trial_figure(record, plots, tmp_path / "figure.png")
    assert drawn["desired torque"] == 20.0 and drawn["80% of the first contraction"] == 12.0
    assert "never measured" not in drawn


def test_long_trials_zoom_on_the_failure_or_the_end_short_ones_do_not():
    assert figures.zoom_window(_record(2.0), 2.0) is None
    assert figures.zoom_window(_record(2.0), 120.0) == (110.0, 120.0)
    failing = _record(
        2.0,
        tags={"mark_metrics": {"lost": ["onset_s", "srt_s"]}},
        metrics={"onset_s": 10.0, "srt_s": 50.0},
    )
    t0, t1 = figures.zoom_window(failing, 120.0)
    assert t1 - t0 == figures.ZOOM and t0 < 60.0 < t1
    assert figures.zoom_window(_record(2.0, tags={"zoom": [3, 5]}), 120.0) == (3.0, 5.0)


def test_the_envelope_keeps_every_sample_and_the_extremes():
    t = np.arange(10_007) / 1000.0
    y = np.sin(2 * math.pi * 40.0 * t) + t
    t_mid, low, mean, high = figures.envelope(t, y, buckets=100)
    assert len(t_mid) == 100
    assert low.min() == y.min() and high.max() == y.max()
    assert np.all(low <= mean) and np.all(mean <= high)
    assert np.isclose(
        np.average(mean, weights=np.diff(np.linspace(0, len(t), 101).astype(int))), y.mean()
    )


def test_figures_are_written_for_a_long_trial_and_a_censored_median(tmp_path):
    record = _record(
        70.0, tags={"marks": [[20.0, "FES on"]]}, events=[("disturbance", 30.0)], rate=200.0
    )
    plots = [
        {"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"]},
        {"title": "pool force", "columns": ["muscle/quadriceps/d1/force"], "unit": "N"},
    ]
    path = figures.trial_figure(record, plots, tmp_path / "figure.png", "a long trial")
    assert path.stat().st_size > 10_000
    chart = Comparison(
        "successful run time",
        "srt_s",
        [("C64", 70.0, 30.0, None), ("A16", 290.0, 80.0, None)],
        statistic="median",
        censored=("A16",),
    )
    assert figures.comparison_figure([chart], tmp_path / "comparison.png").stat().st_size > 10_000


def test_labels_of_marks_closer_than_the_gap_are_written_once():
    marks = [(10.0, "impulse 1"), (10.2, "impulse 1 released"), (20.0, "impulse 2")]
    assert figures._spaced(marks, 1.0) == [(10.0, "impulse 1"), (20.0, "impulse 2")]


def test_a_signal_while_a_figure_is_drawn_takes_effect_once_it_is_written(tmp_path, monkeypatch):
    """Ctrl-C inside matplotlib's Agg drawing came out as "ValueError: Invalid bounding box" (the
    C++ code lost the KeyboardInterrupt) and the run went on; signals are held while the PNG is
    drawn and written, so the KeyboardInterrupt comes after, with the figure whole."""
    import os
    import signal

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    draw = FigureCanvasAgg.draw

    def interrupted_draw(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # lands in the middle of drawing
        return draw(self, *args, **kwargs)

    monkeypatch.setattr(FigureCanvasAgg, "draw", interrupted_draw)
    path = tmp_path / "figure.png"
    plots = [{"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"]}]
    with pytest.raises(KeyboardInterrupt):
        figures.trial_figure(_record(2.0), plots, path)
    assert path.read_bytes().startswith(b"\x89PNG") and path.stat().st_size > 10_000


def shown_ticks(ax) -> list:
    """The tick labels ``ax`` draws (those inside its view; matplotlib keeps one beyond it)."""
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    return [t for t in ax.get_xticklabels() if x0 <= t.get_position()[0] <= x1] + [
        t for t in ax.get_yticklabels() if y0 <= t.get_position()[1] <= y1
    ]


@pytest.mark.parametrize("duration", [5.0, 70.0])  # one column; an overview and its zoom
def test_a_trial_figure_keeps_every_label_inside_it_and_off_the_panels(
    duration, tmp_path, monkeypatch
):
    """The measured layout (figures.panel_layout, in place of tight_layout): tick labels, axis
    labels, legends, mark labels and the title inside the figure; no text over another panel;
    the figure drawn at the PNG's resolution."""
    drawn = {}

    def keep(fig, path):
        fig.canvas.draw()
        drawn["fig"] = fig
        return path

    monkeypatch.setattr(figures.trial_canvas, "write_png", keep)
    record = _record(duration, tags={"marks": [[2.0, "FES on"]]}, rate=100.0)
    plots = [
        {"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"]},
        {"title": "pool force (a long axis label)", "columns": ["muscle/quadriceps/d1/force"]},
    ]
    figures.trial_figure(record, plots, tmp_path / "figure.png", "a trial: its title")
    fig = drawn["fig"]
    assert fig.dpi == figures.DPI
    renderer = fig.canvas.get_renderer()
    whole = fig.bbox
    panels = [(ax, ax.bbox) for ax in fig.axes]
    texts = [fig._suptitle] + [
        t
        for ax in fig.axes
        for t in (
            shown_ticks(ax)
            + [ax.xaxis.label, ax.yaxis.label]
            + ax.texts
            + ([ax.get_legend()] if ax.get_legend() else [])
        )
        if t.get_visible() and (not hasattr(t, "get_text") or t.get_text())
    ]
    assert len(texts) > 20
    for text in texts:
        box = text.get_window_extent(renderer)
        assert whole.x0 <= box.x0 and box.x1 <= whole.x1, text
        assert whole.y0 <= box.y0 and box.y1 <= whole.y1, text
        others = [p for ax, p in panels if ax is not getattr(text, "axes", None)]
        assert not any(box.overlaps(p) for p in others), text
    for i, (_, a) in enumerate(panels):
        assert not any(a.overlaps(b) for _, b in panels[i + 1 :])


def pixels(path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGBA"))


@pytest.mark.parametrize("duration", [5.0, 70.0])  # one column; an overview and its zoom
def test_a_figure_drawn_on_a_reused_grid_has_the_pixels_of_one_drawn_on_a_new_grid(
    duration, tmp_path
):
    """A process keeps its trial figures' grid (fesmj.view.trial_canvas): what one trial drew
    (another scale, marks, levels, a title, a legend per panel, data in a panel that the next
    trial leaves empty) leaves nothing behind in the next
    trial's figure, the limits and tick spacing are measured afresh, and the PNG is opaque RGB."""
    from fesmj.view import trial_canvas

    plots = [
        {"title": "knee angle", "columns": ["controller/rise/q_d", "sensor/knee_angle"]},
        {"title": "pool force", "columns": ["muscle/quadriceps/d1/force"], "unit": "N"},
        {"title": "motor", "columns": ["motor/hip/command"]},  # not in the trial drawn next
    ]
    before = _record(
        duration,
        tags={"marks": [[1.0, "FES on"]], "levels": {"x": ["muscle/quadriceps/d1/force", 4e3]}},
        events=[("disturbance", 3.0)],
        rate=200.0,
    )
    before.columns["muscle/quadriceps/d1/force"] *= 30.0
    before.columns["motor/hip/command"] = 5.0 + before.time
    record = _record(duration, rate=100.0)
    trial_canvas._GRIDS.clear()
    fresh = figures.trial_figure(record, plots, tmp_path / "fresh.png")
    trial_canvas._GRIDS.clear()
    figures.trial_figure(before, plots, tmp_path / "before.png", "another trial: its title")
    reused = figures.trial_figure(record, plots, tmp_path / "reused.png")
    assert len(trial_canvas._GRIDS) == 1  # the same grid drew both
    assert not np.array_equal(pixels(tmp_path / "before.png"), pixels(fresh))
    assert np.array_equal(pixels(reused), pixels(fresh))
    from PIL import Image

    assert Image.open(fresh).mode == "RGB"


def test_a_band_its_line_covers_is_not_drawn_one_beyond_it_is(tmp_path, monkeypatch):
    """A smooth signal sampled finer than the figure (the knee angle at 1 kHz) is its line alone
    once laid out; a pulse train's band (a force switching every sample) stays: it shows the
    extremes the line of means does not reach."""
    drawn = {}

    def keep(fig, path):
        drawn["collections"] = [len(ax.collections) for ax in fig.axes]
        return path

    monkeypatch.setattr(figures.trial_canvas, "write_png", keep)
    plots = [
        {"title": "knee angle", "columns": ["sensor/knee_angle"]},
        {"title": "pool force", "columns": ["muscle/quadriceps/d1/force"], "unit": "N"},
    ]
    record = _record(20.0)
    record.columns["muscle/quadriceps/d1/force"] = 100.0 + 50.0 * (-1.0) ** np.arange(20_001)
    figures.trial_figure(record, plots, tmp_path / "figure.png")
    assert drawn["collections"] == [0, 1]
    mean = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert figures.band_beyond_line(mean - 0.9, mean, mean + 0.9) == 0.0  # within its neighbours'
    high = mean + np.array([0.0, 1.5, 0.0, 0.0, 9.0])  # bucket 1 reaches 2.5, its line to 2
    assert figures.band_beyond_line(mean, mean, high) == 0.5  # (the last bucket is not counted)
