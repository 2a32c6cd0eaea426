"""What ``--rerun save`` costs a user, this tree's sink against another commit's, side by side in
one process.

    python benchmarks/bench_recording.py [--baseline REF] [--seconds 10 40] [--rounds 7]

Per rig (the trials of benchmarks/bench_loop.py) and trial length, interleaved rounds of, for
each sink (the order alternating between rounds): the compiled loop with its record alone, then
at once the same trial saving an ``.rrd`` with that sink, the sink of ``REF`` (``git archive REF
fesmj/view``, imported under another name: the same engine, only the view differs) or this
tree's. Each recording is divided by the loop just before it, and the ratios' median printed (on
a shared machine the load moves between rounds more than the recording costs). A recording's
time counts everything a user waits for: the sink's set-up (stream, static scene), the streaming
and the closing (layout, flush, rename). Printed: each sink's overhead over the loop alone, its
set-up alone, and the ``.rrd`` bytes per simulated second. Without git or ``REF`` only this
tree's sink is timed.
"""

from __future__ import annotations

import argparse
import importlib
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from bench_loop import RIGS, spec_of

from fesmj.engine import compiled
from fesmj.experiment.trial import build_simulation
from fesmj.view import rerun_sink


def baseline_sink(ref: str, into: Path):
    """``REF``'s ``RerunSink``: its ``fesmj/view`` extracted into ``into`` as package
    ``baseline_view`` (its imports of ``fesmj.view`` rewritten), or None without git."""
    root = Path(__file__).resolve().parents[1]
    try:
        tar = subprocess.run(
            ["git", "-C", str(root), "archive", ref, "fesmj/view"],
            check=True,
            capture_output=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"no baseline ({ref}): {exc}", file=sys.stderr)
        return None
    package = into / "baseline_view"
    with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
        for member in archive.getmembers():
            if member.isfile() and member.name.endswith(".py"):
                text = archive.extractfile(member).read().decode()
                text = text.replace("from fesmj.view.", "from baseline_view.")
                text = text.replace("from fesmj.view import", "from baseline_view import")
                package.mkdir(parents=True, exist_ok=True)
                (package / Path(member.name).name).write_text(text)
    sys.path.insert(0, str(into))
    return importlib.import_module("baseline_view.rerun_sink").RerunSink


def timed(sim, n: int, sink_class=None, rrd: Path | None = None) -> tuple[float, float]:
    """Wall time of a trial of ``n`` steps with its record (and a sink of ``sink_class`` saving
    ``rrd``, its set-up included) and of that set-up alone."""
    sim.reset()
    t0 = time.perf_counter()
    if sink_class is not None:
        sim.add_sink(sink_class("save", rrd))
    setup = time.perf_counter() - t0
    sim.run(n * sim.timestep)
    sim.close_sinks()
    return time.perf_counter() - t0, setup


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--baseline", default="main", help="git commit or branch of the other sink")
    ap.add_argument("--seconds", type=float, nargs="+", default=[10.0, 40.0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    sinks = {"this tree": rerun_sink.RerunSink}
    base = baseline_sink(args.baseline, tmp)
    if base is not None:
        sinks = {f"baseline {args.baseline}": base, **sinks}
    cases = {}
    for rig, (scenario, controller) in RIGS.items():
        for seconds in args.seconds:
            sim = build_simulation(spec_of(scenario, controller, seconds))
            compiled.set_loop(sim, "compiled")
            sim.run(sim.timestep)  # compile or load before timing
            for sink in sinks.values():  # and the sinks' own first-use costs (numba, imports)
                timed(sim, 10, sink, tmp / "warm.rrd")
            cases[rig, seconds] = (sim, round(seconds / sim.timestep))
    times: dict = {}
    sizes: dict = {}
    for round_ in range(args.rounds):
        order = list(sinks.items())[:: 1 if round_ % 2 == 0 else -1]  # neither always goes first
        for (rig, seconds), (sim, n) in cases.items():
            for name, sink in order:
                rrd = tmp / f"{name.replace(' ', '_')}.rrd"
                loop = timed(sim, n)[0]  # the loop alone just before: each ratio is a pair
                total, setup = timed(sim, n, sink, rrd)
                times.setdefault((rig, seconds, name), []).append((total / loop, setup, loop))
                sizes[rig, seconds, name] = rrd.stat().st_size / seconds
    print(
        f"median of {args.rounds} interleaved rounds, each recording against the loop alone run "
        "just before it; set-up included in every recording"
    )
    for rig, seconds in cases:
        loop = statistics.median(r[2] for name in sinks for r in times[rig, seconds, name])
        line = [f"{rig:20s} {seconds:4g} s: loop {1e3 * loop:7.1f} ms"]
        for name in sinks:
            rows = times[rig, seconds, name]
            ratio = statistics.median(r[0] for r in rows)
            setup = statistics.median(r[1] for r in rows)
            line.append(
                f"{name}: {100 * (ratio - 1):+6.1f} % (set-up {1e3 * setup:.1f} ms, "
                f"{sizes[rig, seconds, name] / 1e3:.0f} kB per simulated s)"
            )
        print(" | ".join(line))


if __name__ == "__main__":
    main()
