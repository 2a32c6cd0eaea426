"""Peak memory of a trial against its length: the record streamed to Parquet (how scenarios run)
against the record kept in memory and saved at the end.

Each case runs in its own process (``os.wait4`` gives that child's peak RSS): paper 001's PD trial
on subject1-rl for 60 s and for 30 minutes, streamed (``Runner``: record parts on disk as the trial
runs, merged into ``record.parquet``, no CSV past 60 s), and 30 minutes kept in memory
(``run_trial`` then ``TrialRecord.save``). The streamed 30-minute trial should peak within 150 MB
of the 60 s one.

    python benchmarks/bench_memory.py [--long SECONDS]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

CASE = """
import sys
from pathlib import Path
from fesmj.experiment.runner import Runner
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment import registry
from fesmj.experiment.trial import run_trial
duration, mode, folder = float(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
spec = registry.table("scenario")["leg-fatigue-2min"].jobs(
    RunOptions(controller="pd", participants=("subject1-rl",), duration=duration)
)[0]
if mode == "streamed":
    Runner(folder, "bench", "none", None, 1, False, figures=False)(spec)
else:
    run_trial(spec).record.save(folder / spec.name)
"""


def peak_rss_mib(duration: float, mode: str) -> tuple[float, float]:
    """(peak RSS in MiB, wall time in s) of one case in a fresh process."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-c", CASE, str(duration), mode, folder])
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        if status != 0:
            raise SystemExit(f"case {mode} {duration:g} s failed with status {status}")
    return usage.ru_maxrss / 1024.0, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--long", type=float, default=1800.0, help="length of the long trial (s), default 30 min"
    )
    args = ap.parse_args()
    rows = [("streamed", 60.0), ("streamed", args.long), ("in memory", args.long)]
    results = {}
    for mode, duration in rows:
        results[(mode, duration)] = peak_rss_mib(
            duration, "streamed" if mode == "streamed" else "memory"
        )
        rss, wall = results[(mode, duration)]
        print(
            f"{mode:10s} {duration:7.0f} s trial: peak RSS {rss:7.1f} MiB ({wall:5.1f} s)",
            flush=True,
        )
    short, long_ = results[("streamed", 60.0)][0], results[("streamed", args.long)][0]
    memory = results[("in memory", args.long)][0]
    print(f"streamed {args.long:g} s minus streamed 60 s: {long_ - short:+.1f} MiB")
    print(f"in memory / streamed at {args.long:g} s: {memory / long_:.2f}x")


if __name__ == "__main__":
    main()
