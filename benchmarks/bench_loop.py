"""Step-loop cost on the three rigs, the physics limit and both fesmj loops side by side in one
process.

    python benchmarks/bench_loop.py [--seconds 5] [--rounds 3] [--cpu] [--compile-cost] [--trials]
    python benchmarks/bench_loop.py --short-calls [--rounds 3]
    python benchmarks/bench_loop.py --breakdown [--seconds 5]

Per rig (leg extension machine with RISE, arm orthosis with PD-DC, split-crank tricycle with the
adaptive admittance stack; each trial built as its scenario builds it), median over interleaved
rounds, so machine noise hits all rows alike:
  bare mj_step (python)      a Python loop of ``mujoco.mj_step`` on the same compiled model
  bare mj_step (numba)       a numba loop of MuJoCo's C ``mj_step``: the true physics limit ("bare")
  python loop                fesmj's Python step loop (fesmj/engine/python_loop.py), with the record
  compiled loop              fesmj's compiled loop (fesmj/engine/compiled.py), with the record
  compiled block alone       the time of that run spent inside the block function (the rest is
                             the loop's per-chunk Python and the record's bookkeeping)
  ... + .rrd                 the same saving an .rrd as ``--rerun save`` does: the signals' min/max
                             envelope at 50 Hz buckets, the 3D scene at 60 Hz, with the sink's
                             per-trial set-up (stream, static scene) and closing (layout, flush):
                             what a user waits for (the set-up is also reported on its own line)
  ... + full-rate .rrd       the same with every signal at every step and the scene at 30 Hz: what
                             the sink streamed before the envelope (and what a full-rate recording
                             costs)
Per rig it prints the recording overhead over the compiled loop and the .rrd bytes per simulated
second of both recordings.
``--trials`` also times whole trials end to end (``run_trial``: build, run, metrics): a 30 s leg
trial and the two-minute fatigue-compensation leg trial of ``leg-fatigue-2min``. ``--compile-cost``
(alone) times fresh processes' first leg trial from launch to stepping, with an empty cache (the
first compile of the block function) and then loading it from the cache. ``--short-calls`` times
only a user's loop of ``sim.step(k)`` calls (k = 1, 4, 16) with the compiled loop forced, with
``auto`` and with the Python loop. Per rig the summary gives the compiled loop's and its block's
ratios to the bare loop as medians of each round's ratio, and the rest (the loop's Python per chunk
and the record's bookkeeping) in us per chunk. The last two lines are ``full loop vs bare: X.XXx``
(compiled loop, leg, RISE, against the numba bare loop) and ``recording overhead: +Y.Y %`` (the
same with .rrd).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from fesmj.engine import compiled, numba_calls
from fesmj.experiment.executors import loop_environment
from fesmj.experiment.scenario import RunOptions
from fesmj.experiment.trial import build_simulation, run_trial
from fesmj.view.rerun_sink import RerunSink

RIGS = {
    "leg (RISE)": ("leg-tracking", None),
    "arm (PD-DC)": ("arm-tracking", "pd-dc"),
    "tricycle (adaptive)": ("tricycle-cadence", None),
}


def spec_of(scenario: str, controller: str | None, duration: float):
    """The first trial of ``scenario`` (a registered name) with ``controller``, ``duration`` s."""
    from fesmj.experiment.registry import resolve

    return resolve("scenario", scenario).plan(RunOptions(duration=duration, controller=controller))[
        0
    ]


#: the clock of the loop rows: wall time, or with --cpu this thread's CPU time (a shared machine's
#: other processes then cost nothing; the .rrd rows then miss Rerun's own threads' work)
CLOCK = {"clock": time.perf_counter}


def clock() -> float:
    return CLOCK["clock"]()


def bare_python(sim, n: int) -> float:
    m, d = sim.model, mujoco.MjData(sim.model)
    t0 = clock()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return clock() - t0


_NUMBA_LOOP = []


def numba_step_loop():
    """``loop(m, d, n)``: ``n`` calls of MuJoCo's C ``mj_step`` on the models at addresses ``m``,
    ``d`` from numba, the physics limit the benchmarks compare against (compiled once)."""
    if not _NUMBA_LOOP:
        import numba

        step = numba_calls.mujoco_calls()[2]

        @numba.njit
        def loop(m, d, n):
            for _ in range(n):
                step(m, d)

        _NUMBA_LOOP.append(loop)
    return _NUMBA_LOOP[0]


def bare_numba(sim, n: int) -> float:
    loop = numba_step_loop()
    m, d = sim.model, mujoco.MjData(sim.model)
    loop(m._address, d._address, 1)
    t0 = clock()
    loop(m._address, d._address, n)
    return clock() - t0


SETUP: dict[str, list[float]] = {}


RRD_BYTES: dict[tuple[str, str], float] = {}
LONG_TIMES = 4  #: the recording is timed on trials of --seconds and of 4 times as long
LONG = f"({LONG_TIMES}x longer)"
FULL_RATE = {"signal_rate": 0.0, "pose_rate": 30.0}  #: the sink's settings before the envelope


def full(
    sim, n: int, rrd: Path | None = None, rig: str = "", sink_options: dict | None = None
) -> float:
    """The loop over ``n`` steps, with the record; with ``rrd`` also streaming to that file. With
    everything a user waits for: the sink's set-up (stream, static scene: once per trial, whatever
    its length; also timed alone in ``SETUP``), the streaming and the sink's closing (layout,
    flush, rename)."""
    sim.reset()
    t0 = clock()
    if rrd is not None:
        sink = RerunSink("save", rrd, **(sink_options or {}))
        sim.add_sink(sink)
        SETUP.setdefault(rig, []).append(clock() - t0)
    sim.run(n * sim.timestep)
    sim.close_sinks()
    elapsed = clock() - t0
    if rrd is not None:
        kind = "full-rate" if sink_options else "view"
        RRD_BYTES[rig, kind] = rrd.stat().st_size / (n * sim.timestep)
    return elapsed


def block_alone(sim, n: int) -> float:
    """The time spent inside the compiled block function during :func:`full` (the rest of the
    compiled loop's time is its per-chunk Python and the record's bookkeeping)."""
    loop = sim._compiled
    block, spent = loop.block, [0.0]

    def timed(*args):
        t0 = clock()
        out = block(*args)
        spent[0] += clock() - t0
        return out

    loop.block = timed
    try:
        full(sim, n)
    finally:
        loop.block = block
    return spent[0]


def rig_cases(name: str, seconds: float, tmp: Path) -> dict:
    module, controller = RIGS[name]
    spec = spec_of(module, controller, seconds)
    python, fast = build_simulation(spec), build_simulation(spec)
    compiled.set_loop(python, "python")
    compiled.set_loop(fast, "compiled")
    fast.run(fast.timestep)  # compile or load before timing
    long = build_simulation(dataclasses.replace(spec, duration=LONG_TIMES * seconds))
    compiled.set_loop(long, "compiled")
    long.run(long.timestep)
    n = round(seconds / fast.timestep)
    rrd = tmp / f"{module}.rrd"
    return {
        "bare mj_step (python)": lambda: bare_python(fast, n),
        "bare mj_step (numba)": lambda: bare_numba(fast, n),
        "python loop": lambda: full(python, n),
        "compiled loop": lambda: full(fast, n),
        "compiled block alone": lambda: block_alone(fast, n),
        "python loop + .rrd": lambda: full(python, n, rrd, name),
        "compiled loop + .rrd": lambda: full(fast, n, rrd, name),
        "compiled + full-rate .rrd": lambda: full(fast, n, rrd, name, FULL_RATE),
        f"compiled loop {LONG}": lambda: full(long, LONG_TIMES * n),
        f"compiled loop + .rrd {LONG}": lambda: full(long, LONG_TIMES * n, rrd, name),
    }, n


def recording_overheads(r: str, med: dict) -> None:
    """Print rig ``r``'s recording overhead over the compiled loop (medians ``med``): for a trial of
    --seconds, as it splits into a cost per simulated second (the slope between the trial and one
    4 times as long: the rows sent) and a fixed cost per trial (what is left: Rerun's encoding of
    each entity's chunk, the file's flush and close), and the .rrd bytes per simulated second;
    beside it the full-rate recording (every step) of the same trial."""
    plain, rec = med[r, "compiled loop"], med[r, "compiled loop + .rrd"]
    plain_long, rec_long = med[r, f"compiled loop {LONG}"], med[r, f"compiled loop + .rrd {LONG}"]
    per_second = ((rec_long - plain_long) - (rec - plain)) / (plain_long - plain)
    fixed = (rec - plain) - per_second * plain
    print(
        f"{r}: recording overhead {100 * (rec / plain - 1):+.1f} % "
        f"({100 * (rec_long / plain_long - 1):+.1f} % on a {LONG_TIMES}x longer trial: "
        f"{100 * per_second:+.1f} % of the loop's time plus {1e3 * fixed:.0f} ms per trial), "
        f"{RRD_BYTES[r, 'view'] / 1e3:.0f} kB per simulated s; full-rate recording "
        f"{100 * (med[r, 'compiled + full-rate .rrd'] / plain - 1):+.1f} %, "
        f"{RRD_BYTES[r, 'full-rate'] / 1e3:.0f} kB per simulated s"
    )


def short_calls(rounds: int, steps: int = 2000) -> None:
    """``sim.step(k)`` called over and over (a user's own loop), us per physics step, for
    k = 1, 4, 16: the compiled loop forced (each call pays its set-up: the parts' arrays in and
    out, the buffers), ``auto`` (calls shorter than ``compiled.SHORT_RUN`` take the Python loop)
    and the Python loop."""
    print(f"short step calls, us per physics step (median of {rounds} rounds of {steps} steps)")
    for name, (module, controller) in RIGS.items():
        spec = spec_of(module, controller, steps / 1000 + 1)
        sims = {loop: build_simulation(spec) for loop in ("compiled", "auto", "python")}
        for loop, sim in sims.items():
            compiled.set_loop(sim, loop)
            sim.step(compiled.SHORT_RUN)  # compile or load before timing
        row = {}
        for k in (1, 4, 16):
            times = {loop: [] for loop in sims}
            for _ in range(rounds):
                for loop, sim in sims.items():
                    sim.reset()
                    t0 = clock()
                    for _ in range(steps // k):
                        sim.step(k)
                    times[loop].append((clock() - t0) / (steps // k * k))
            row[k] = {loop: statistics.median(v) * 1e6 for loop, v in times.items()}
        print(
            f"  {name:20s} "
            + "  ".join(
                f"step({k}): compiled {r['compiled']:.1f}, auto {r['auto']:.1f} "
                f"({r['compiled'] / r['auto']:.2f}x faster), "
                f"python {r['python']:.1f}"
                for k, r in row.items()
            )
        )


def trials() -> None:
    """Whole trials end to end (the structures are compiled already: a warm cache)."""
    leg = spec_of("leg-tracking", None, 30.0)
    fc = spec_of("leg-fatigue-2min", "fc", 120.0)
    for label, spec in (("30 s leg trial (RISE)", leg), ("2-min leg trial (FC)", fc)):
        for loop in ("python", "compiled"):
            with loop_environment(loop):
                run_trial(dataclasses.replace(spec, duration=1.0))
                t0 = time.perf_counter()
                run_trial(spec)
                print(f"{label}, {loop} loop: {time.perf_counter() - t0:.3f} s end to end")


def breakdown(rounds: int, seconds: float) -> None:
    """Where a compiled trial's time goes (thread CPU time, median of ``rounds`` runs of
    ``seconds`` s per rig): the block function, and outside it each piece of the loop's Python and
    of the record's bookkeeping, every method timed by a wrapper (the wrappers' own cost lands in
    "the rest")."""
    import numpy as np

    from fesmj.engine import checkpoint

    for name, (module, controller) in RIGS.items():
        sim = build_simulation(spec_of(module, controller, seconds))
        compiled.set_loop(sim, "compiled")
        sim.run(0.01)
        loop, spent = sim._compiled, {}
        pieces = {
            "block function": (loop, "block"),
            "reference evaluation": (loop, "_references"),
            "chunk checks and hand-over (flush)": (compiled, "flush"),
            "  of it: finite check": (np, "isfinite"),
            "  of it: MuJoCo warning counters": (checkpoint, "warning_counts"),
            "state written back to the parts": (loop.layout, "store_state"),
            "TrialRecord at the end (record)": (sim, "record"),
            "  of it: metadata": (sim, "metadata"),
            "reference range check (advisories)": (sim.stack, "advisories"),
        }
        originals = {key: getattr(obj, attr) for key, (obj, attr) in pieces.items()}
        for key, (obj, attr) in pieces.items():
            setattr(obj, attr, _timed(originals[key], spent, key))
        totals: dict[str, list[float]] = {}
        try:
            for _ in range(rounds):
                sim.reset()
                spent.clear()
                t0 = time.thread_time()
                sim.run(seconds)
                totals.setdefault("trial", []).append(time.thread_time() - t0)
                for key in pieces:
                    totals.setdefault(key, []).append(spent.get(key, 0.0))
        finally:
            for key, (obj, attr) in pieces.items():
                setattr(obj, attr, originals[key])
        med = {k: 1e3 * statistics.median(v) for k, v in totals.items()}
        print(
            f"{name}, {seconds:g} s trial, thread CPU time (median of {rounds}): "
            f"{med['trial']:.2f} ms"
        )
        for key in pieces:
            print(f"  {key:40s} {med[key]:7.2f} ms")
        rest = med["trial"] - sum(med[k] for k in pieces if not k.startswith(" "))
        print(f"  {'the rest (the loop between its blocks)':40s} {rest:7.2f} ms")


def _timed(fn, spent: dict, key: str):
    def timed(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[key] = spent.get(key, 0.0) + time.thread_time() - t0

    return timed


COMPILE = """
import sys, time
t0 = time.perf_counter()
from fesmj.experiment.scenario import RunOptions
from fesmj.scenarios.leg.tracking import plan
from fesmj.experiment.trial import build_simulation
t1 = time.perf_counter()
sim = build_simulation(plan(RunOptions(duration=1.0))[0])
t2 = time.perf_counter()
sim.run(0.004)                       # the first steps compile the block function, or load it
t3 = time.perf_counter()
stepping = time.time() - float(sys.argv[1])
sim.run(1.0)
print(f"{stepping:.3f} {t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.3f} {time.perf_counter() - t3:.3f}")
"""


FLOOR = """
import sys, time
import mujoco
import numba

@numba.njit(cache=True)
def one_more(x):
    return x + 1.0

one_more(1.0)
print(f"{time.time() - float(sys.argv[1]):.3f}")
"""


def library_floor(rounds: int, env: dict) -> None:
    """What any fresh process that steps compiled code pays before fesmj's own work: the
    interpreter, ``import mujoco``, ``import numba`` and the first call of a trivial cached numba
    function (numba's CPU target start-up and a cache load), the median of ``rounds`` processes
    after one that fills the cache."""
    with tempfile.TemporaryDirectory() as folder:
        script = Path(folder) / "floor.py"  # a file: numba caches only functions that have one
        script.write_text(FLOOR)
        times = []
        for i in range(rounds + 1):
            out = subprocess.run(
                [sys.executable, str(script), repr(time.time())],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            if i:
                times.append(float(out.stdout.split()[-1]))
        print(
            f"floor of any fresh process (interpreter, import mujoco and numba, a trivial cached "
            f"numba function's first call): {statistics.median(times):.2f} s after launch"
        )


def compile_cost(rounds: int) -> None:
    """A fresh process's first trial of the leg's RISE structure: from its launch to its first
    steps done (the interpreter, fesmj's and MuJoCo's imports, the build, numba's import and the
    block's compile or load), with empty caches (a cold compile) and then with the cache it left
    (median of ``rounds`` processes); then the libraries' own floor (:func:`library_floor`)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": cache,
            "FESMJ_COMPILED_CACHE": cache,
            "FESMJ_LOOP": "compiled",
        }
        for label, n in (("cold cache (first compile)", 1), ("warm cache (load)", rounds)):
            runs = []
            for _ in range(n):
                out = subprocess.run(
                    [sys.executable, "-c", COMPILE, repr(time.time())],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                runs.append([float(v) for v in out.stdout.split()])
            stepping, imports, build, first, run = (
                statistics.median(c) for c in zip(*runs, strict=True)
            )
            print(
                f"leg RISE trial in a fresh process, {label}: stepping {stepping:.2f} s after "
                f"launch (imports {imports:.2f} s, build {build:.2f} s, first steps {first:.2f} s: "
                f"numba's start-up and the compile or load), then 1 s of trial in {run:.3f} s"
            )
        library_floor(rounds, env)


CHUNK = 250  #: the scenarios' recorded block (Simulation's default chunk)


def paired(times: dict, r: str, case: str) -> float:
    """Rig ``r``'s ``case`` over the bare numba loop: the median of each round's ratio (a round
    times both within seconds, so a busy machine slows both alike)."""
    bare = times[r, "bare mj_step (numba)"]
    return statistics.median(a / b for a, b in zip(times[r, case], bare, strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per measurement")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--cpu",
        action="store_true",
        help="time the loops in this thread's CPU time (stable on a busy machine; the .rrd rows "
        "then leave out Rerun's own threads)",
    )
    ap.add_argument(
        "--compile-cost",
        action="store_true",
        help="only time a fresh process's first trial: a cold compile, then loads (fresh caches)",
    )
    ap.add_argument(
        "--trials",
        action="store_true",
        help="time a 30 s leg trial and the 2-min FC trial end to end",
    )
    ap.add_argument(
        "--short-calls", action="store_true", help="only time repeated sim.step(1 | 4 | 16) calls"
    )
    ap.add_argument(
        "--breakdown",
        action="store_true",
        help="only print where a compiled trial's CPU time goes (block, references, chunks, ...)",
    )
    args = ap.parse_args()
    if args.cpu:
        CLOCK["clock"] = time.thread_time
    if args.short_calls:
        return short_calls(args.rounds)
    if args.breakdown:
        return breakdown(max(args.rounds, 7), args.seconds)
    if args.compile_cost:
        return compile_cost(args.rounds)
    tmp = Path(tempfile.mkdtemp())
    built = {name: rig_cases(name, args.seconds, tmp) for name in RIGS}
    times = {(r, c): [] for r, (cases, _) in built.items() for c in cases}
    for _ in range(args.rounds):
        for r, (cases, _) in built.items():
            for c, fn in cases.items():
                times[r, c].append(fn())
    med = {k: statistics.median(v) for k, v in times.items()}
    print(
        f"{'thread CPU time' if args.cpu else 'wall time'}, "
        f"median of {args.rounds} interleaved rounds, "
        f"{args.seconds:g} s of simulated time per row, 1 ms steps"
    )
    print(f"{'rig':20s} {'case':34s} {'us/step':>8s} {'x bare':>7s}")
    for r, (cases, n) in built.items():
        base = med[r, "bare mj_step (numba)"]
        for c in cases:
            k = LONG_TIMES if c.endswith(LONG) else 1
            print(f"{r:20s} {c:34s} {med[r, c] / (k * n) * 1e6:8.2f} {med[r, c] / (k * base):7.2f}")
    for r, (_, n) in built.items():
        rest = statistics.median(
            a - b
            for a, b in zip(
                times[r, "compiled loop"], times[r, "compiled block alone"], strict=True
            )
        )
        print(
            f"{r}: compiled loop {paired(times, r, 'compiled loop'):.2f}x bare (its block "
            f"function alone {paired(times, r, 'compiled block alone'):.2f}x; the rest, the "
            f"loop's Python and the record's, {1e6 * rest / (n / CHUNK):.0f} us per {CHUNK}-step "
            "chunk), recording "
            f"{100 * (med[r, 'compiled loop + .rrd'] / med[r, 'compiled loop'] - 1):+.1f} %; "
            "python loop "
            f"{med[r, 'python loop'] / med[r, 'bare mj_step (numba)']:.2f}x bare"
        )
    for r in built:
        recording_overheads(r, med)
    print(
        "rerun sink set-up per trial (stream and static scene, included in the rows above): "
        + ", ".join(f"{r} {1e3 * statistics.median(SETUP[r]):.0f} ms" for r in built)
    )
    if args.trials:
        trials()
    leg = "leg (RISE)"
    print(f"full loop vs bare: {paired(times, leg, 'compiled loop'):.2f}x")
    print(
        "recording overhead: "
        f"{100 * (med[leg, 'compiled loop + .rrd'] / med[leg, 'compiled loop'] - 1):+.1f} %"
    )


if __name__ == "__main__":
    main()
