"""CPU time of trial figures (``fesmj.view.figures.trial_figure``) drawn by a git revision's
``fesmj/view/figures.py`` and by this checkout's, side by side in one process (interleaved rounds,
medians of ``time.process_time``), with each PNG's size and how many pixels the two differ in.

    python benchmarks/bench_figures.py RECORD_FOLDER [...] --baseline e6f8fe6 --rounds 7

A record folder is a trial's folder of a run (``OUT/<scenario>/latest/<trial>/``). The revision's
``figures.py`` runs with this checkout's other modules (``git show REV:fesmj/view/figures.py``,
loaded as a module of its own). Each draws the folders in turn, as a run draws its trials, so a
figure drawn on a grid its process reuses (``fesmj.view.trial_canvas``) is timed as in a run.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import types
from pathlib import Path

import numpy as np
from revisions import module_at

from fesmj.engine.record import TrialRecord
from fesmj.view import figures


def revision_module(revision: str) -> types.ModuleType:
    """``fesmj/view/figures.py`` at git revision ``revision`` as a module of its own."""
    return module_at(revision, "fesmj/view/figures.py", f"figures_{revision}")


def pixels(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGBA"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--baseline", default="HEAD", help="git revision (default HEAD)")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="bench-figures-"))
    drawers = {args.baseline: revision_module(args.baseline), "this checkout": figures}
    trials = []
    for folder in args.folders:
        record = TrialRecord.load(folder)
        for name in record.columns:
            record[name]  # read once: the figure's time alone
        plots = record.meta.get("spec", {}).get("tags", {}).get("plots")
        trials.append((folder.name, record, plots or figures.default_plots(record)))
    times: dict[tuple[str, str], list[float]] = {}
    for r in range(args.rounds + 1):
        for k, (name, module) in enumerate(drawers.items()):
            for i, (trial, record, plots) in enumerate(trials):
                start = time.process_time()
                module.trial_figure(record, plots, out / f"{i}-{trial}-{k}.png", trial)
                if r:  # the first round warms matplotlib's caches
                    times.setdefault((name, trial), []).append(time.process_time() - start)
    print(f"medians of {args.rounds} rounds, CPU per figure; x = {args.baseline} / this checkout")
    for i, (trial, _, _) in enumerate(trials):
        before, after = (statistics.median(times[(n, trial)]) for n in drawers)
        paths = [out / f"{i}-{trial}-{k}.png" for k in range(len(drawers))]
        a, b = (pixels(p) for p in paths)
        if a.shape == b.shape:
            gap = np.abs(a.astype(int) - b.astype(int)).max(axis=-1)
            differ = f"{int((gap > 0).sum())} pixels differ (by up to {int(gap.max())}/255)"
        else:
            differ = f"sizes {a.shape[1]}x{a.shape[0]} and {b.shape[1]}x{b.shape[0]}"
        print(
            f"{trial:32s} {before * 1e3:6.1f} -> {after * 1e3:6.1f} ms ({before / after:.2f}x), "
            f"{paths[0].stat().st_size / 1e3:.0f} -> {paths[1].stat().st_size / 1e3:.0f} kB, "
            + differ
        )


if __name__ == "__main__":
    main()
