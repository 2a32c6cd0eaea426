"""End-to-end time of ``fesmj run SCENARIO`` in two checkouts, side by side on one machine.

Each checkout is a git worktree with its own virtual environment (``CHECKOUT/.venv``, fesmj
installed editable from it): for example a baseline at an older commit,
``git worktree add --detach ../base <commit>`` then ``python -m venv ../base/.venv &&
../base/.venv/bin/pip install -e ../base``. Rounds alternate the checkouts (baseline, candidate,
baseline, ...) so that both see the same load; each run writes into a fresh temporary ``--out``
(removed afterwards) with the same flags, and is measured by its wall time and the CPU time (user +
system) of the whole process tree (``resource.getrusage(RUSAGE_CHILDREN)``: the worker processes
are children that have ended). Printed per scenario and flag set: the median wall and CPU time of
each checkout and the baseline's over the candidate's (how many times faster); each run's line gives
the load average (1, 5, 15 min) as it ended.

    python benchmarks/bench_end_to_end.py --baseline ../base --rounds 1 --warmup \\
        --scenario leg-identification --scenario leg-fatigue-30s \\
        --flags "--executor serial" --flags "--workers 2"
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path


def run_once(checkout: Path, scenario: str, flags: list[str]) -> tuple[float, float]:
    """``(wall s, CPU s)`` of one ``fesmj run`` in ``checkout`` (its own venv, run from the
    checkout so that it imports its own fesmj)."""
    out = Path(tempfile.mkdtemp(prefix="e2e-"))
    command = [str(checkout / ".venv" / "bin" / "fesmj"), "run", scenario, "--no-progress"]
    command += [*flags, "--out", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    try:
        subprocess.run(command, cwd=checkout, check=True, capture_output=True)
    except subprocess.CalledProcessError as exc:
        raise SystemExit(f"{shlex.join(command)} failed:\n{exc.stderr.decode()[-2000:]}") from None
    finally:
        wall = time.perf_counter() - start
        shutil.rmtree(out, ignore_errors=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="checkout with its own .venv")
    ap.add_argument(
        "--candidate",
        type=Path,
        default=Path(__file__).resolve().parent.parent,
        help="checkout with its own .venv (default: this one)",
    )
    ap.add_argument("--scenario", action="append", help="(repeatable; default: both leg ones)")
    ap.add_argument(
        "--flags",
        action="append",
        help='flags of fesmj run, one set per option (repeatable; default: "--executor serial" '
        'and "--workers 2")',
    )
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument(
        "--warmup",
        action="store_true",
        help="one unmeasured run per checkout and scenario first (the compiled loop's cache is "
        "named by a hash of fesmj's code: a checkout's first run of a scenario compiles it)",
    )
    args = ap.parse_args()
    scenarios = args.scenario or ["leg-identification", "leg-fatigue-30s"]
    flag_sets = [shlex.split(f) for f in (args.flags or ["--executor serial", "--workers 2"])]
    checkouts = {"baseline": args.baseline.resolve(), "candidate": args.candidate.resolve()}
    if args.warmup:
        for path in checkouts.values():
            for scenario in scenarios:
                run_once(path, scenario, flag_sets[0])
    times: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
    for r in range(args.rounds):
        for scenario in scenarios:
            for flags in flag_sets:
                for name, path in checkouts.items():
                    wall, cpu = run_once(path, scenario, flags)
                    times.setdefault((scenario, shlex.join(flags), name), []).append((wall, cpu))
                    print(
                        f"round {r + 1}: {scenario} {shlex.join(flags)} {name}: "
                        f"{wall:.1f} s wall, {cpu:.1f} s CPU, load average "
                        + " ".join(f"{x:.1f}" for x in os.getloadavg()),
                        flush=True,
                    )
    print(f"\nmedians of {args.rounds} round(s); x = baseline / candidate")
    print(
        f"{'scenario':20s} {'flags':18s} {'base wall':>9s} {'cand wall':>9s} {'x':>5s} "
        f"{'base CPU':>9s} {'cand CPU':>9s} {'x':>5s}"
    )
    for scenario in scenarios:
        for flags in flag_sets:
            key = shlex.join(flags)
            base, cand = times[(scenario, key, "baseline")], times[(scenario, key, "candidate")]
            bw, bc = (statistics.median(x[i] for x in base) for i in (0, 1))
            cw, cc = (statistics.median(x[i] for x in cand) for i in (0, 1))
            print(
                f"{scenario:20s} {key:18s} {bw:9.1f} {cw:9.1f} {bw / cw:5.2f} "
                f"{bc:9.1f} {cc:9.1f} {bc / cc:5.2f}"
            )


if __name__ == "__main__":
    main()
