"""The tricycle's short compiled calls with the crank-window pattern's flat parameters built once
(as fesmj does) against building them on every call (as before), interleaved in one process.

    python benchmarks/bench_crank_windows.py [--rounds 7] [--calls 300]

An agent or a user stepping the tricycle 10 physics steps at a time makes one compiled call per
10 steps; each call gathers every part's parameters, and the crank-window pattern's are about 1450
values (its window tables). Prints the median thread CPU time per 10-step call of each and their
ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("FESMJ_LOOP", "compiled")

from fesmj.experiment.scenario import RunOptions  # noqa: E402
from fesmj.experiment.trial import build_simulation  # noqa: E402
from fesmj.scenarios.tricycle import crank_windows  # noqa: E402
from fesmj.scenarios.tricycle.cadence import plan  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    sim = build_simulation(plan(RunOptions(duration=30.0, participants=("P4",)))[0])
    sim.step(100)  # compiled (or loaded) and past the start
    built_once = crank_windows.CrankWindows.kernel_params

    def built_every_call(self):
        self._flat = None
        return built_once(self)

    times: dict[str, list[float]] = {"built once": [], "built every call": []}
    try:
        for _ in range(args.rounds):
            for name, method in (
                ("built once", built_once),
                ("built every call", built_every_call),
            ):
                crank_windows.CrankWindows.kernel_params = method
                t0 = time.thread_time()
                for _ in range(args.calls):
                    sim.step(10)
                times[name].append((time.thread_time() - t0) / args.calls * 1e6)
    finally:
        crank_windows.CrankWindows.kernel_params = built_once
    for name, values in times.items():
        print(
            f"tricycle, 10-step calls, pattern parameters {name}: "
            f"{statistics.median(values):.1f} us"
        )
    ratio = statistics.median(times["built every call"]) / statistics.median(times["built once"])
    print(f"built once is {ratio:.2f}x faster per call")


if __name__ == "__main__":
    main()
