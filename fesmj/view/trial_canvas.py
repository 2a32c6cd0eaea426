"""The figure a process draws its trial figures on (:func:`fesmj.view.figures.trial_figure`),
reused from one trial to the next: a grid of panels of the same shape keeps its matplotlib
``Figure``, its axes and their tick machinery, and only the data, labels and legends change.

Building the grid is most of a trial figure's cost that is not drawing: ``plt.subplots`` with
its axes, spines and tick objects (a ``Tick`` is two lines, two labels and a grid line, created on
first use) took 30-40 % of a 4-panel figure here. A reused grid is cleared of what a trial added
(:func:`clear`) and has its limits reset as a new axes has them (``(0, 1)``, autoscaled), so it
draws the same pixels as a new one (``tests/test_figures.py``). The figure is not registered with
pyplot (no figure manager, nothing to close): it lives in this module's cache, at most
:data:`KEPT` shapes per process, each a few MB of Agg buffer.
"""

from __future__ import annotations

import zlib
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from fesmj.engine.record import atomic, signals_held

KEPT = 3  #: grid shapes whose figure a process keeps (a scenario's trials have one or two)
DPI = 110  #: pixels per inch of the PNG figures

SPACING = ("left", "right", "bottom", "top", "wspace", "hspace")  #: of ``subplots_adjust``
#: (rows, zoom) -> (figure, axes, the spacing it had new: matplotlib's rcParams)
_GRIDS: OrderedDict[tuple, tuple[Any, np.ndarray, dict[str, float]]] = OrderedDict()


def grid(rows: int, zoom: bool) -> tuple[Any, np.ndarray]:
    """``(figure, axes)`` of ``rows`` panels (an overview and, with ``zoom``, a zoom beside it, 3:1
    wide), x shared by column and y by row, at :data:`DPI`: the one this process drew its last
    figure of that shape on, cleared (:func:`clear`), or a new one."""
    key = (rows, zoom)
    if key in _GRIDS:
        _GRIDS.move_to_end(key)
        fig, axes, spacing = _GRIDS[key]
        for ax in axes.flat:
            clear(ax)
        if fig.get_suptitle():
            fig.suptitle("")
        fig.subplots_adjust(**spacing)  # where a new grid's layout is measured from (its ticks)
        return fig, axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.5 if zoom else 11, 2.3 * rows + 0.6), dpi=DPI)
    FigureCanvasAgg(fig)
    spacing = {name: getattr(fig.subplotpars, name) for name in SPACING}
    axes = fig.subplots(
        rows,
        2 if zoom else 1,
        sharex="col",
        sharey="row",
        squeeze=False,
        gridspec_kw={"width_ratios": [3, 1]} if zoom else None,
    )
    _GRIDS[key] = fig, axes, spacing
    while len(_GRIDS) > KEPT:
        _GRIDS.popitem(last=False)
    return fig, axes


def clear(ax) -> None:
    """Remove from ``ax`` what a trial figure adds (lines, bands, spans, mark labels, the legend,
    the axis labels) and give it a new axes' limits, ``(0, 1)`` autoscaled from the data added
    next; the ticks, spines and their styles stay."""
    for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
        artist.remove()
    legend = ax.get_legend()
    if legend is not None:
        legend.remove()
    ax.set_xlabel("")
    ax.set_ylabel("")
    ax.dataLim.set_points(np.array([[np.inf, np.inf], [-np.inf, -np.inf]]))
    ax.ignore_existing_data_limits = True
    ax.set_xlim(0.0, 1.0, auto=True)
    ax.set_ylim(0.0, 1.0, auto=True)


def write_png(fig, path: Path) -> Path:
    """Draw ``fig`` and write its pixels to ``path`` as PNG, atomically: RGB when every pixel is
    opaque (a trial figure's face is white; a quarter fewer bytes to filter and deflate than
    RGBA, the same pixels), deflated by runs (zlib's ``Z_RLE``: a figure's pixels are long runs of
    one colour; a third faster than the default for a file 10-25 % larger), with its resolution
    and matplotlib's name as ``savefig`` writes them. Signals are held meanwhile (as
    :func:`fesmj.view.figures.save_png`)."""
    import matplotlib
    from PIL import Image, PngImagePlugin

    path.parent.mkdir(parents=True, exist_ok=True)
    info = PngImagePlugin.PngInfo()
    info.add_text(
        "Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    )
    with signals_held():
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        image = Image.fromarray(rgba)
        if rgba[..., 3].min() == 255:
            image = image.convert("RGB")
        with atomic(path) as f:
            image.save(f, format="png", dpi=(DPI, DPI), pnginfo=info, compress_type=zlib.Z_RLE)
    return path
