"""The min/max envelope the Rerun view plots instead of every physics step.

A plot a viewer draws never shows more than one value per pixel column: over a bucket of ``b``
consecutive samples only the smallest and the largest value can be seen. :func:`envelope` keeps
exactly these, two rows per bucket, so a stimulation pulse, a step of the command or an error spike
shorter than a bucket keeps its full height (a mean or every ``b``-th sample would shave it off or
drop it); only its time is known to one bucket. The full-rate samples stay in the trial's
``record.parquet`` (``fesmj view RECORD_FOLDER`` plots them). This is the M4 idea of Jugel et al.,
"M4: A Visualization-Oriented Time Series Data Aggregation", PVLDB 7(10), 2014, reduced to its
two extremes per bucket.
"""

from __future__ import annotations

import numba
import numpy as np

SIGNAL_RATE = 50.0
"""Hz: envelope buckets per simulated second in the view (20 ms each, 20 physics steps of 1 ms):
two rows per bucket, 100 rows per second per signal instead of 1000. At 20 ms a bucket is one
pixel of a 1500-pixel-wide plot of a 30 s trial, so a whole trial on screen looks as at full
rate; zoomed in closer than that, extremes are exact in value and placed within 20 ms."""


def bucket_rows(rate: float, timestep: float) -> int:
    """Physics steps per envelope bucket for ``rate`` Hz buckets (1: every step, full rate)."""
    return max(1, round(1.0 / (rate * timestep))) if rate > 0 else 1


def envelope(times: np.ndarray, values: np.ndarray, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """``(times, values)`` of the envelope of ``values`` (``(n, signals)``, ``n`` a multiple of
    ``rows``, sampled at ``times``) over buckets of ``rows`` samples: per bucket two rows, at the
    bucket's first and last sample time; per signal the first row holds whichever extreme (min or
    max) comes first in the bucket, the second the other, so the trace rises and falls in the order
    the signal did. ``rows`` <= 2 returns the samples unchanged. A NaN in a bucket is kept (numpy's
    ``argmin`` / ``argmax`` pick it), so a fault stays visible. One compiled pass over the
    values (numba, cached; a numpy version costs about 25 ns per value in temporaries)."""
    if rows <= 2:
        return times, values
    shown = np.empty((2 * (len(values) // rows), values.shape[1]))
    _envelope(np.ascontiguousarray(values, dtype=np.float64), rows, shown)
    edges = np.column_stack([times[::rows], times[rows - 1 :: rows]])
    return edges.reshape(-1), shown


@numba.njit(cache=True)
def _envelope(values, rows, out):
    # row by row within a bucket, all columns of a row together (the block's memory order)
    n, width = values.shape
    low, high = np.empty(width), np.empty(width)
    at_low, at_high = np.zeros(width, np.int64), np.zeros(width, np.int64)
    for b in range(n // rows):
        start = b * rows
        for j in range(width):
            low[j] = high[j] = values[start, j]
            at_low[j] = at_high[j] = 0
        for k in range(1, rows):
            for j in range(width):
                v = values[start + k, j]
                if v < low[j] or (v != v and low[j] == low[j]):  # a NaN wins, as in argmin
                    low[j], at_low[j] = v, k
                if v > high[j] or (v != v and high[j] == high[j]):
                    high[j], at_high[j] = v, k
        for j in range(width):
            if at_low[j] <= at_high[j]:
                out[2 * b, j], out[2 * b + 1, j] = low[j], high[j]
            else:
                out[2 * b, j], out[2 * b + 1, j] = high[j], low[j]
