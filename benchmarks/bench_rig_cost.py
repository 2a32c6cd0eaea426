"""Wall seconds per simulated second of each rig, one trial at a time on one core (the compiled
loop, its block already compiled and cached, records saved, no figures, no Rerun): the per-rig
costs behind ``fesmj run SCENARIO --help``'s time estimate (``fesmj.experiment.estimate.RIG_COST``).

    .venv/bin/python benchmarks/bench_rig_cost.py [--seconds 10] [--rounds 3]

Each rig runs the first trial of a scenario on it, shortened to ``--seconds``, once to warm up
(compile or load the block) and then ``--rounds`` times; the median is printed per rig.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from fesmj.experiment import registry
from fesmj.experiment.options import RunOptions

CASES = {  # rig -> (scenario, options): one trial on each rig
    "leg_extension": ("leg-tracking", {}),
    "arm_orthosis": ("arm-tracking", {"controller": "pd-dc", "participants": ("S1",)}),
    "split_crank_tricycle": ("tricycle-cadence", {"participants": ("P1",)}),
}


def cost(scenario: str, fields: dict, seconds: float, rounds: int) -> float:
    sc = registry.table("scenario")[scenario]
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds + 1):
            options = RunOptions(
                duration=seconds,
                out=Path(tmp) / str(k),
                rerun="none",
                progress=False,
                figures=False,
                executor="serial",
                **fields,
            )
            job = sc.jobs(options)[0]
            spec = job.specs[0] if hasattr(job, "specs") else job
            from fesmj.experiment.trial import run_trial

            start = time.perf_counter()
            run_trial(spec)
            if k:
                times.append((time.perf_counter() - start) / spec.duration)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    for rig, (scenario, fields) in CASES.items():
        print(f"{rig}: {cost(scenario, fields, args.seconds, args.rounds):.3f} s per simulated s")


if __name__ == "__main__":
    main()
