"""CPU time of one trial figure (``fesmj.view.figures.trial_figure``), its panels placed by
matplotlib's ``tight_layout`` (as before) or by :func:`fesmj.view.figures.panel_layout`, side by
side in one process (interleaved rounds, medians of ``time.process_time``).

    python benchmarks/bench_figures.py RECORD_FOLDER [RECORD_FOLDER ...] --rounds 7

A record folder is a trial's folder of a run (``OUT/<scenario>/latest/<trial>/``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from fesmj.engine.record import TrialRecord
from fesmj.view import figures

MEASURED = figures.panel_layout


def tight(fig, axes, title: str) -> None:
    """The layout before: the title, then ``tight_layout`` in the rectangle below its band."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - figures.TITLE_BAND / fig.get_figheight()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="bench-figures-")) / "figure.png"
    for folder in args.folders:
        record = TrialRecord.load(folder)
        for name in record.columns:
            record[name]  # read once: the figure's time alone
        plots = record.meta.get("spec", {}).get("tags", {}).get("plots")
        plots = plots or figures.default_plots(record)
        times: dict[str, list[float]] = {"tight_layout": [], "panel_layout": []}
        for r in range(args.rounds + 1):
            for name, layout in (("tight_layout", tight), ("panel_layout", MEASURED)):
                figures.panel_layout = layout
                start = time.process_time()
                figures.trial_figure(record, plots, out, f"{folder.name}: a title")
                if r:  # the first round warms matplotlib's caches
                    times[name].append(time.process_time() - start)
        figures.panel_layout = MEASURED
        before, after = (statistics.median(times[n]) for n in times)
        print(
            f"{folder.name}: tight_layout {before * 1e3:.0f} ms, panel_layout {after * 1e3:.0f} ms"
            f" per figure ({before / after:.2f}x)"
        )


if __name__ == "__main__":
    main()
