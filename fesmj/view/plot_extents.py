"""What each plot of a recording draws, in coarse pieces, for the layout written when it closes:
every error plot's y range (:func:`error_range`) and every legend's corner where the curves are not
(:meth:`PlotExtents.corner`).

Rerun's time series plots (egui_plot) label the y axis at multiples of a power of ten only, and
leave labels out where they would be closer than about 25 px. An error of about +-8 deg in a
170 px panel then gets one label, "0" (labels at every 1 deg would be 10 px apart, at every 10 deg
only 0 is inside). :func:`error_range` chooses ends that put two to eight labels inside. Rerun 0.41
places a legend only in a corner of its plot (``PlotLegend.corner``); the corner chosen is the
one the curves cross least.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

PIECE_ROWS = 50
"""Rows of a plot (an envelope's 100 rows per simulated second: half a second) per piece kept."""
CORNERS = ("RightBottom", "RightTop", "LeftTop", "LeftBottom")
"""Rerun 0.41's legend corners (``rerun.blueprint.components.Corner2D``)."""
LEGEND_WIDTH = 0.3
"""Share of a plot's width a legend covers (about 400 px of a 1300 px wide plot)."""
LEGEND_ROW = 0.08
"""Share of a plot's height one legend entry covers (about 18 px of a 230 px tall plot)."""


def error_range(low: float, high: float) -> tuple[float, float]:
    """A y range for an error plot whose values lie in ``[low, high]``: zero (the target) included,
    each end 5 % beyond the data rounded outwards to a fifth of the label step, the step the
    smallest power of ten at which the range spans at most 7 steps, and at least to the first
    label beside zero on the larger side (so 2 to 8 labels are drawn); an end that would fall on
    a label is moved a fifth of a step out so the label shows (-8..3 deg gives -12..4, labelled
    -10 and 0; 0..0.3 gives 0..0.32, labelled every 0.1; 0..115 gives 0..140)."""
    top = max(abs(low), abs(high), 0.0)
    if not math.isfinite(top) or top <= 0.0:
        return (-1.0, 1.0)
    lo, hi = min(0.0, low * 1.05), max(0.0, high * 1.05)
    step = 10.0 ** (math.floor(math.log10(top)) - 1)
    while (hi - lo) / step > 7.0:
        step *= 10.0
    if max(-lo, hi) < step:  # the step outgrew the data: the larger end to the first label
        lo, hi = (min(lo, -step), hi) if -lo >= hi else (lo, max(hi, step))

    def outwards(x: float) -> float:
        if x <= 0.0:
            return 0.0
        fifths = math.ceil(x / step * 5.0 - 1e-9)
        if fifths % 5 == 0:  # on a label: a fifth of a step beyond it
            fifths += 1
        return round(fifths * step / 5.0, 12)

    return (-outwards(-lo) + 0.0, outwards(hi))  # + 0.0: no negative zero


class PlotExtents:
    """Per plot group, the time span and each series' lowest and highest value of every
    :data:`PIECE_ROWS` rows sent (NaNs left out), computed with a few numpy reductions per send."""

    def __init__(self) -> None:
        self._pieces: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = {}

    def add(self, group: str, times: np.ndarray, values: np.ndarray) -> None:
        """Rows ``values`` (``(rows, series)``, display units) at ``times`` of plot ``group``."""
        self.add_groups(times, values, {group: slice(None)})

    def add_groups(self, times: np.ndarray, values: np.ndarray, groups: Mapping[str, Any]) -> None:
        """Rows ``values`` (``(rows, columns)``, display units) at ``times`` of several plots at
        once: ``groups`` maps each plot to its columns (an index array or a slice). One pass of
        reductions over all the columns, then each plot's share."""
        rows = len(times)
        if rows == 0:
            return
        count = -(-rows // PIECE_ROWS)
        flat = np.full((count * PIECE_ROWS, values.shape[1]), np.nan)
        flat[:rows] = values
        pieces = flat.reshape(count, PIECE_ROWS, -1)
        finite = np.isfinite(pieces)
        low = np.where(finite, pieces, np.inf).min(axis=1)
        high = np.where(finite, pieces, -np.inf).max(axis=1)
        starts = times[::PIECE_ROWS]
        ends = times[np.minimum(np.arange(1, count + 1) * PIECE_ROWS, rows) - 1]
        for group, cols in groups.items():
            self._pieces.setdefault(group, []).append((starts, ends, low[:, cols], high[:, cols]))

    def _joined(self, group: str):
        """``(starts, ends, lows, highs)`` of all the pieces of ``group``, or None."""
        parts = self._pieces.get(group)
        if not parts:
            return None
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))

    def extent(self, group: str) -> tuple[float, float] | None:
        """Lowest and highest value of ``group`` (None: nothing finite sent)."""
        joined = self._joined(group)
        if joined is None:
            return None
        low, high = float(joined[2].min()), float(joined[3].max())
        return (low, high) if math.isfinite(low) and math.isfinite(high) else None

    def corner(self, group: str, y_range: tuple[float, float] | None, preferred: str) -> str:
        """The legend corner of ``group`` that its curves cross least: the plot's time span by
        ``y_range`` (its data's, when None) cut into the legend's box at each corner
        (:data:`LEGEND_WIDTH` wide, :data:`LEGEND_ROW` per series tall), each counting the pieces
        of a series that enter it; ties go to ``preferred``, then in :data:`CORNERS` order."""
        joined, extent = self._joined(group), self.extent(group)
        if joined is None or extent is None:
            return preferred
        starts, ends, lows, highs = joined
        low, high = y_range or extent
        if not high > low:
            return preferred
        t0, t1 = float(starts[0]), float(ends[-1])
        width = LEGEND_WIDTH * (t1 - t0)
        height = min(0.9, 0.05 + LEGEND_ROW * lows.shape[1]) * (high - low)
        boxes = {
            "RightBottom": (t1 - width, t1, low, low + height),
            "RightTop": (t1 - width, t1, high - height, high),
            "LeftTop": (t0, t0 + width, high - height, high),
            "LeftBottom": (t0, t0 + width, low, low + height),
        }
        order = [preferred] + [c for c in CORNERS if c != preferred]

        def crossings(corner: str) -> int:
            x0, x1, y0, y1 = boxes[corner]
            inside = (ends >= x0) & (starts <= x1)
            return int(((lows[inside] <= y1) & (highs[inside] >= y0)).sum())

        return min(order, key=lambda c: (crossings(c), order.index(c)))
