"""What a user's controller without a kernel costs ``fesmj evaluate``: one ``leg-tracking`` trial
(30 s, subject3-rl) with RISE and PD (compiled loop) and with the README's BangBang
(``examples/controllers/bang_bang.py``, Python loop), built as ``fesmj evaluate`` builds them,
run side by side in this process in interleaved rounds; medians per trial and the ratio to RISE.

    python benchmarks/bench_evaluate.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from fesmj.experiment import registry
from fesmj.experiment.evaluate import _swap_spec
from fesmj.experiment.evaluate_load import load_controller
from fesmj.experiment.evaluate_protocols import protocols
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import run_trial

EXAMPLE = Path(__file__).resolve().parents[1] / "examples/controllers/bang_bang.py"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    rounds = ap.parse_args().rounds
    user = load_controller(f"{EXAMPLE}:BangBang")
    scenario = registry.resolve("scenario", "leg-tracking")
    protocol = protocols("leg", ("leg-tracking",))[0]
    specs = {}
    for c in ("rise", "pd", user.name):
        spec = scenario.plan(RunOptions(controller=c, participants=("subject3-rl",)))[0]
        specs[c] = _swap_spec(spec, protocol, user) if c == user.name else spec
    for spec in specs.values():
        run_trial(spec)  # the compiled loop loaded (or compiled) once, before timing
    times: dict[str, list[float]] = {c: [] for c in specs}
    for _ in range(rounds):
        for c, spec in specs.items():
            start = time.perf_counter()
            run_trial(spec)
            times[c].append(time.perf_counter() - start)
    rise = statistics.median(times["rise"])
    for c, values in times.items():
        median = statistics.median(values)
        ratio = median / rise
        print(f"{c:>10}: {median:.3f} s per 30-s trial (median of {rounds}), {ratio:.2f}x RISE")


if __name__ == "__main__":
    main()
